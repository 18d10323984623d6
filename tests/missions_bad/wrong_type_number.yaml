name: wrong_type
hover:
  position_ned_m: [0.0, 0.0, -1.5]
  hold_s: "ten seconds"
