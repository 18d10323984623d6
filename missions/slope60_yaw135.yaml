# slope60 turned: the same 60 deg pad, its heading (the approach's) 135 deg, so the approach flies
# south-east and the plate faces north-west. Every position is slope60's turned by 135 deg about
# the origin; the corridor, given along the approach, is slope60's (docs/missions.md, "A pad
# facing any way").
name: slope60_yaw135
vehicle: ../vehicles/eolo-pro.yaml
start_ned_m: [0.0, 0.0, 0.0]
hover:
  position_ned_m: [-1.4142, 1.4142, -2.64]   # 2 m along the approach from the origin
  hold_s: 3                                  # heading: the pad's (hover.yaw_deg omitted)
pad:
  center_ned_m: [-3.182, 3.182, -1.2]        # 4.5 m along the approach
  pitch_deg: 60
  yaw_deg: 135
corridor:                                    # along the approach: x ahead, y to the right
  x_min_m: -0.5
  x_max_m: 5.5
  half_width_start_m: 0.5
  half_width_end_m: 1.5
  ceiling_m: 3.0
approach:
  speed_m_s: 3.0
flare:
  mode: closed_loop
  pitch_time_constant_s: 0.05
abort:
  recover_position_ned_m: [-1.7678, 1.7678, -1.5]
