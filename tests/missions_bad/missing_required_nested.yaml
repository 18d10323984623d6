name: no_hover_point
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  hold_s: 3
