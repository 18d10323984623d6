name: vector_element
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [0.0, up, -1.5]
