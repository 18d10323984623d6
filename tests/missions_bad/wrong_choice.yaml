name: flare_mode
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [0.0, 0.0, -1.5]
flare:
  mode: half_open
