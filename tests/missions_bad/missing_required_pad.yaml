name: pad_without_pitch
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [2.0, 0.0, -2.0]
pad:
  center_ned_m: [4.5, 0.0, -1.2]
