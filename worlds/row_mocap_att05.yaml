# Issue 10's table: mocap attitude noise sigma 0.5 deg (the lab default is 0.1), all else nominal.
# No pad and no start: the mission's survey and start are the truth, so
#   gcs run --mission missions/slope60.yaml --world worlds/row_mocap_att05.yaml --lockstep
# is slope60 with noisier attitudes (docs/worlds.md, "Shipped worlds").
name: row_mocap_att05
mocap:
  att_sigma_deg: 0.5
