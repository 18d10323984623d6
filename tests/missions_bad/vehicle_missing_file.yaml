name: vehicle_missing_file
vehicle: ../../vehicles/no-such-helicopter.yaml
hover:
  position_ned_m: [0.0, 0.0, -1.5]
