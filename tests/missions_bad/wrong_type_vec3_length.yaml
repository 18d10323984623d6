name: short_vector
hover:
  position_ned_m: [0.0, -1.5]
