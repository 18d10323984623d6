# Take off, hover 1.5 m above the start point for 10 s, land.
name: hover
vehicle: ../vehicles/eolo-pro.yaml   # the helicopter flown (docs/missions.md)
start_ned_m: [0.0, 0.0, 0.0]
hover:
  position_ned_m: [0.0, 0.0, -1.5]
  yaw_deg: 0
  hold_s: 10
