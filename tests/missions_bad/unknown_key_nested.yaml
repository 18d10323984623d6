name: unknown_nested
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [0.0, 0.0, -1.5]
  hold_seconds: 3
