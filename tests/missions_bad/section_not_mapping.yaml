name: section_scalar
hover:
  position_ned_m: [0.0, 0.0, -1.5]
gains: 3
