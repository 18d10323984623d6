name: unknown_nested
hover:
  position_ned_m: [0.0, 0.0, -1.5]
  hold_seconds: 3
