# The world of missions/abort_demo.yaml: the pad stands 0.8 m further north than the mission's
# survey says, so the open-loop flare, aimed at the surveyed pad, misses and the abort must
# recover inside the corridor (the paper's aborted run).
#   gcs run --mission missions/abort_demo.yaml --world worlds/abort_demo.yaml
name: abort_demo
start_ned_m: [0.0, 0.0, 0.0]
start_yaw_deg: 0
pad:
  center_ned_m: [5.3, 0.0, -1.2]   # surveyed at [4.5, 0.0, -1.2]
  pitch_deg: 60
