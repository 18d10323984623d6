name: duplicate_nested
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [0.0, 0.0, -1.5]
  hold_s: 3
  yaw_deg: 0
  hold_s: 30
