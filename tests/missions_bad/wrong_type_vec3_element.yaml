name: vector_element
hover:
  position_ned_m: [0.0, up, -1.5]
