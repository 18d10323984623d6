# The old format: the vehicle's constants inline. Now they live in a vehicle file.
name: vehicle_inline
vehicle:
  mass_kg: 1.3
hover:
  position_ned_m: [0.0, 0.0, -1.5]
