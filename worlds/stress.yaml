# The stress set: a lab at the edge of what the figures allow, drawn per seed. No pad and no
# start (the mission's survey and start plus the drawn errors), as worlds/lab.yaml:
#   gcs run --mission missions/slope60.yaml --world worlds/stress.yaml --lockstep --seed 3
# docs/worlds.md, "Randomised worlds", gives each figure against the lab's.
name: stress
mocap:
  rate_hz: 100
  pos_sigma_m: 0.002          # the Vicon dynamic-error bound as a 1-sigma
  att_sigma_deg: 0.5
  pos_bias_m: 0.003
  latency_s: 0.015
  latency_jitter_s: 0.005
  dropout_prob: 0.03
  burst_rate_per_s: 0.05
  burst_duration_s: [0.05, 0.3]
  freeze_rate_per_s: 0.05
wind:
  mean_ned_m_s: [0.0, 0.0, 0.0]   # drawn below
  turbulence_sigma_m_s: 0.15
  turbulence_time_constant_s: 1.0
  gust_m_s: 1.0
  gust_rate_per_s: 0.05
  gust_duration_s: 1.0
randomise:
  airframe.mass_kg: {rel_uniform: 0.10}
  airframe.inertia_kg_m2: {rel_uniform: 0.20}
  pad.position_error_m: {sigma: [0.005, 0.005, 0.005]}
  pad.pitch_error_deg: {sigma: 1.0}
  start.position_error_m: {sigma: [0.05, 0.05, 0.0]}
  start.yaw_error_deg: {sigma: 5.0}
  airframe.servo_delay_s: {uniform: [0.03, 0.06]}
  airframe.cg_offset_frd_m: {uniform: [[-0.015, 0.015], [-0.01, 0.01], [0.0, 0.0]]}
  wind.mean_ned_m_s: {uniform: [[-0.3, 0.3], [-0.3, 0.3], [0.0, 0.0]]}
