# The world of missions/slope60.yaml as the mission's survey has it: the pad exactly where the
# mission says, the nominal Eolo Pro airframe, lab mocap. For `sitl run --world`, or
# `gcs run --mission missions/slope60.yaml --world worlds/slope60.yaml` (the same as no --world).
name: slope60
start_ned_m: [0.0, 0.0, 0.0]
start_yaw_deg: 0
pad:
  center_ned_m: [4.5, 0.0, -1.2]
  pitch_deg: 60
mocap:
  rate_hz: 100
  pos_sigma_m: 0.0005       # Vicon dynamic error < 2 mm (docs/model.md)
  att_sigma_deg: 0.1
  latency_s: 0.008
