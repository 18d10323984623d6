# Issue 10's table: mocap position noise sigma 2 mm (the lab default is 0.5 mm), all else nominal.
# No pad and no start: the mission's survey and start are the truth, so
#   gcs run --mission missions/slope60.yaml --world worlds/row_mocap_pos2mm.yaml --lockstep
# is slope60 with noisier positions (docs/worlds.md, "Shipped worlds").
name: row_mocap_pos2mm
mocap:
  pos_sigma_m: 0.002
