# Landing on a 1.2 m Velcro pad pitched 25 deg, closed-loop flare.
name: slope25
vehicle: ../vehicles/eolo-pro.yaml   # the helicopter flown (docs/missions.md)
start_ned_m: [0.0, 0.0, 0.0]
hover:
  position_ned_m: [2.0, 0.0, -2.35]   # on the approach line through the touchdown point
  yaw_deg: 0
  hold_s: 3
pad:
  center_ned_m: [4.5, 0.0, -0.8]
  pitch_deg: 25
corridor:
  x_min_m: -0.5
  x_max_m: 5.5
  half_width_start_m: 0.5
  half_width_end_m: 1.5
  ceiling_m: 3.0
approach:
  speed_m_s: 2.0
  glide_deg: 30
flare:
  mode: closed_loop
  pitch_time_constant_s: 0.05
abort:
  recover_position_ned_m: [2.5, 0.0, -1.5]
