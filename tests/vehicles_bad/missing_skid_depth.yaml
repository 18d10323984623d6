# no vehicle constant has a default in the ground station
name: Robbe Eolo Pro
mass_kg: 1.3
collective:
  zero_thrust: 0.2
  thrust_per_unit_n: 35.06
drag:
  u_n_s2_m2: 0.012
  v_n_s2_m2: 0.036
  heave_damping_n_s_m: 0.78
rotor:
  governed_rpm: 2600
  radius_m: 0.435
  hub_height_m: 0.096
tail_length_m: 0.55
attitude_response:
  gain_per_s: 12.5
  rate_lag_s: 0.05
  pitch_rate_max_rad_s: 4.5
  delay_s: 0.04
  thrust_delay_s: 0.12
  drag_per_s: 0.1
  rate_ff_gain: 1.57
autopilot_params:
  GUID_TIMEOUT: 0.5
autopilot_bits:
  GUID_OPTIONS: 8
autopilot_checks: {}
