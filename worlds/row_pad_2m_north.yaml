# Issue 10's table: the pad 2 m farther north than missions/slope60.yaml's survey says
# ([4.5, 0, -1.2], 60 deg), all else nominal:
#   gcs run --mission missions/slope60.yaml --world worlds/row_pad_2m_north.yaml --lockstep
name: row_pad_2m_north
start_ned_m: [0.0, 0.0, 0.0]
start_yaw_deg: 0
pad:
  center_ned_m: [6.5, 0.0, -1.2]
  pitch_deg: 60
