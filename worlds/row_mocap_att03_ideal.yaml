# Issue 10's table, the mocap-noise row on the idealised helicopter of worlds/ideal.yaml: its
# flare still lands, so the row shows what the table found, the ground station's bond
# recognition under attitude noise sigma 0.3 deg (docs/worlds.md, "The noise rows").
#   gcs run --mission missions/slope60.yaml --world worlds/row_mocap_att03_ideal.yaml --lockstep --max-sim-time 60
name: row_mocap_att03_ideal
airframe:
  servo_delay_s: 0.0
  servo_wn_rad_s: 0.0
  tail_servo_delay_s: 0.0
  tail_servo_time_constant_s: 0.0
  flybar_time_constant_s: 0.0
  flybar_mixing: 0.0
  ground_effect_gain: 0.0
mocap:
  att_sigma_deg: 0.3
autopilot:
  params:
    ATC_ANG_PIT_P: 3.0   # the first round's pitch gain (worlds/ideal.yaml)
