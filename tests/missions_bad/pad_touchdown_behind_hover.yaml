# The pad centre 0.1 m ahead of the hover point, its touchdown point (0.14 m back along the 60 deg normal) behind it.
name: bad
vehicle: ../../vehicles/eolo-pro.yaml
start_ned_m: [0.0, 0.0, 0.0]
hover:
  position_ned_m: [2.0, 0.0, -2.64]
  hold_s: 3
pad:
  center_ned_m: [2.1, 0.0, -1.2]
  pitch_deg: 60
corridor:
  x_min_m: -0.5
  x_max_m: 5.5
  half_width_start_m: 0.5
  half_width_end_m: 1.5
  ceiling_m: 3.0

