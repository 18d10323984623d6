name: ""
hover:
  position_ned_m: [0.0, 0.0, -1.5]
