name: syntax
hover:
  position_ned_m: [2.0, 0.0, -2.64
  hold_s: 3
