# The mission is fine; the vehicle file it names is not (the error names the vehicle file).
name: mission_naming_bad_vehicle
vehicle: out_of_range_high.yaml
hover:
  position_ned_m: [0.0, 0.0, -1.5]
