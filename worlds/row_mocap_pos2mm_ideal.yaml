# Issue 10's table, the mocap position-noise row (sigma 2 mm, worlds/row_mocap_pos2mm.yaml) on the
# idealised helicopter of worlds/ideal.yaml, as worlds/row_mocap_att03_ideal.yaml does for the
# attitude row: its flare still lands, so the row shows the ground station's bond recognition
# and landed tests under position noise.
#   gcs run --mission missions/slope60.yaml --world worlds/row_mocap_pos2mm_ideal.yaml --lockstep --max-sim-time 90
name: row_mocap_pos2mm_ideal
airframe:
  servo_delay_s: 0.0
  servo_wn_rad_s: 0.0
  tail_servo_delay_s: 0.0
  tail_servo_time_constant_s: 0.0
  flybar_time_constant_s: 0.0
  flybar_mixing: 0.0
  ground_effect_gain: 0.0
mocap:
  pos_sigma_m: 0.002
