# A flat pad 2.95 m up: its centre is under the 3 m ceiling, but the CG on it (0.16 m skids) is above it.
name: bad
vehicle: ../../vehicles/eolo-pro.yaml
start_ned_m: [0.0, 0.0, 0.0]
hover:
  position_ned_m: [2.0, 0.0, -2.9]
  hold_s: 3
pad:
  center_ned_m: [4.5, 0.0, -2.95]
  pitch_deg: 0
corridor:
  x_min_m: -0.5
  x_max_m: 5.5
  half_width_start_m: 0.5
  half_width_end_m: 1.5
  ceiling_m: 3.0

