# The old format: a `sim` section with the simulated world's truth. Now a world file's job.
name: world_key_sim
vehicle: ../../vehicles/eolo-pro.yaml
hover:
  position_ned_m: [0.0, 0.0, -1.5]
sim:
  pad_offset_m: [0.8, 0.0, 0.0]
