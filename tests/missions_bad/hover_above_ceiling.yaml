# The hover point 3.2 m up, above the 3 m ceiling.
name: bad
vehicle: ../../vehicles/eolo-pro.yaml
start_ned_m: [0.0, 0.0, 0.0]
hover:
  position_ned_m: [2.0, 0.0, -3.2]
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

