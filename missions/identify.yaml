# Identification: take off, hover 1.8 m up, fly the excitation (collective doublets, climb and
# descent steps, pitch and roll doublets, speed legs of 2 m/s forward and back, right and left),
# land. `gcs identify LOGDIR --out VEHICLE.yaml` fits the vehicle file's constants to the log
# (docs/control.md, "Identification: gcs identify"; the keys: docs/missions.md).
name: identify
vehicle: ../vehicles/eolo-pro.yaml
start_ned_m: [0.0, 0.0, 0.0]
hover:
  position_ned_m: [0.0, 0.0, -1.8]
  yaw_deg: 0
  hold_s: 2
corridor:                      # the legs need 2 m either side of the hover point, plus the look-ahead
  x_min_m: -3.5
  x_max_m: 3.5
  half_width_start_m: 3.5
  half_width_end_m: 3.5
  ceiling_m: 3.0
excite:
  collective_step: 0.06        # about 2 N, 1.6 m/s^2 on the Eolo Pro
  collective_step_s: 0.5
  climb_m_s: 0.5
  climb_s: 1.0
  speed_m_s: 2.0
  leg_m: 2.0
  attitude_step_deg: 12
  attitude_step_s: 0.3
  settle_s: 2.0
