name: heavy
vehicle:
  mass_kg: 50
hover:
  position_ned_m: [0.0, 0.0, -1.5]
