# The paper's aborted run, on purpose: an open-loop flare (fixed x_switch, fixed pitch step,
# altitude held) aimed at where the mission says the pad is, while the real pad stands
# 0.8 m further away (worlds/abort_demo.yaml: fly it with --world worlds/abort_demo.yaml).
# The landing is missed; the abort must recover inside the corridor.
name: abort_demo
vehicle: ../vehicles/eolo-pro.yaml   # the helicopter flown (docs/missions.md)
start_ned_m: [0.0, 0.0, 0.0]
hover:
  position_ned_m: [2.0, 0.0, -2.64]
  yaw_deg: 0
  hold_s: 3
pad:
  center_ned_m: [4.5, 0.0, -1.2]
  pitch_deg: 60
corridor:
  x_min_m: -0.5
  x_max_m: 5.5
  half_width_start_m: 0.5
  half_width_end_m: 1.5
  ceiling_m: 3.0
approach:
  speed_m_s: 3.0
  x_switch_m: 3.6
flare:
  mode: open_loop
  pitch_time_constant_s: 0.05
  max_duration_s: 0.8
abort:
  recover_position_ned_m: [2.5, 0.0, -1.5]
