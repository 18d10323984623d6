name: section_scalar
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [0.0, 0.0, -1.5]
gains: 3
