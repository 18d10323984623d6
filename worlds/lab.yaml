# The default realistic lab: what a careful indoor motion-capture lab gives, drawn per seed.
# It has no pad and no start: the true pad is the mission's survey plus the drawn pad error, the
# true start the mission's start plus the drawn start error, so it flies with every mission:
#   gcs run --mission missions/slope60.yaml --world worlds/lab.yaml --lockstep --seed 3
# Each figure and its source: docs/worlds.md, "Randomised worlds".
name: lab
mocap:
  rate_hz: 100
  pos_sigma_m: 0.0005         # redrawn below
  att_sigma_deg: 0.1
  pos_bias_m: 0.001           # per rigid body, direction drawn per run
  latency_s: 0.010
  latency_jitter_s: 0.002
  dropout_prob: 0.01
  burst_rate_per_s: 0.01      # an occasional burst: one per 100 s on average
  burst_duration_s: [0.05, 0.2]
  freeze_rate_per_s: 0.01
wind:
  mean_ned_m_s: [0.0, 0.0, 0.0]   # drawn below
  turbulence_sigma_m_s: 0.05
  turbulence_time_constant_s: 2.0
  gust_m_s: 0.5
  gust_rate_per_s: 0.02
  gust_duration_s: 1.0
randomise:
  airframe.mass_kg: {rel_uniform: 0.05}
  airframe.inertia_kg_m2: {rel_uniform: 0.10}
  mocap.pos_sigma_m: {uniform: [0.0003, 0.0008]}
  pad.position_error_m: {sigma: [0.002, 0.002, 0.002]}
  pad.pitch_error_deg: {sigma: 0.3}
  start.position_error_m: {sigma: [0.02, 0.02, 0.0]}
  start.yaw_error_deg: {sigma: 2.0}
  airframe.servo_delay_s: {uniform: [0.02, 0.05]}
  airframe.cg_offset_frd_m: {uniform: [[-0.01, 0.01], [-0.005, 0.005], [0.0, 0.0]]}
  wind.mean_ned_m_s: {uniform: [[-0.1, 0.1], [-0.1, 0.1], [0.0, 0.0]]}
