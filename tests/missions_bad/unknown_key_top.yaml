name: unknown_top
hover:
  position_ned_m: [0.0, 0.0, -1.5]
colour: red
