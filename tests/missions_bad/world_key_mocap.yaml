name: world_key_mocap
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [0.0, 0.0, -1.5]
mocap:
  pos_sigma_m: 0.002
