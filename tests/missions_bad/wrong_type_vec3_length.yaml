name: short_vector
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [0.0, -1.5]
