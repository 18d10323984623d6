# Issue 10's table: one mocap dropout burst of 150 ms (the table's 90 to 200 ms) during the
# approach, 7.9 s after lift-off; all else nominal. No pad and no start: the mission's survey and
# start are the truth, so
#   gcs run --mission missions/slope60.yaml --world worlds/row_mocap_burst.yaml --lockstep
# is slope60 with that burst. Other lengths are a command line away, without this file:
#   gcs run --mission missions/slope60.yaml --lockstep --inject mocap_dropout@liftoff+7.9s:0.09s
name: row_mocap_burst
faults:
  - mocap_dropout@liftoff+7.9s:0.15s
