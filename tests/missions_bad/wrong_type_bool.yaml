name: wrong_type_bool
vehicle:
  mass_kg: true
hover:
  position_ned_m: [0.0, 0.0, -1.5]
