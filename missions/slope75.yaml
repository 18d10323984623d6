# Landing on a 1.2 m Velcro pad pitched 75 deg, closed-loop flare.
name: slope75
vehicle: ../vehicles/eolo-pro.yaml   # the helicopter flown (docs/missions.md)
start_ned_m: [0.0, 0.0, 0.0]
hover:
  # on the approach line through the touchdown point, 3.3 m out: the vehicle reaches a steady
  # 3 m/s before the flare (from 2.5 m out it switched still pitched 28 deg nose down)
  position_ned_m: [1.0, 0.0, -2.24]
  yaw_deg: 0
  hold_s: 3
pad:
  center_ned_m: [4.5, 0.0, -1.3]
  pitch_deg: 75
corridor:
  x_min_m: -0.5
  x_max_m: 5.5
  half_width_start_m: 0.5
  half_width_end_m: 1.5
  ceiling_m: 3.0
approach:
  speed_m_s: 3.0
  glide_deg: 15
flare:
  mode: closed_loop
  pitch_time_constant_s: 0.15  # a softer pitch-up, less rotation left at contact (docs/performance.md, the seventh session)
  probe_step_deg: 15           # the response probe before the approach reads the vehicle's delay (docs/control.md)
abort:
  recover_position_ned_m: [2.5, 0.0, -1.5]
