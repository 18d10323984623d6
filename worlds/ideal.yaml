# The first round's idealised helicopter: no servo dynamics, no Bell-Hillier bar state, no
# ground or pad effect, an instant tail, still air and the nominal lab mocap. No pad and no
# start: the mission's survey and start (`gcs run --mission M --world worlds/ideal.yaml`).
#
# Not a lab, and since issue 11 not the vehicle the ground station's vehicle file describes:
# that file's attitude response is identified on the truer default helicopter
# (docs/control.md, "The vehicle's response, identified"), so on this one the flare lands hard.
# The fault, log and dashboard tests fly the default world again.
name: ideal
airframe:
  servo_delay_s: 0.0
  servo_wn_rad_s: 0.0
  tail_servo_delay_s: 0.0
  tail_servo_time_constant_s: 0.0
  flybar_time_constant_s: 0.0
  flybar_mixing: 0.0
  ground_effect_gain: 0.0
autopilot:
  params:
    # the first round's pitch gain, tuned for this helicopter without servo lag
    ATC_ANG_PIT_P: 3.0
