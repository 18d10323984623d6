# Issue 10's table: a tip-path-plane lag of 0.10 s instead of the default 0.068 s. The steady
# lag is the blade flap lag plus the bar's share, tau_f + K tau_s (docs/model.md, "Flapping"):
# 0.082 + 0.086 x 0.21 = 0.100 s. The table's other figure, 0.07 s, is the default world's.
#   gcs run --mission missions/slope60.yaml --world worlds/row_tpp_lag_010.yaml --lockstep
name: row_tpp_lag_010
airframe:
  flap_time_constant_s: 0.082
