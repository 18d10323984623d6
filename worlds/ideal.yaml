# The first round's idealised helicopter: no servo dynamics, no Bell-Hillier bar state, no
# ground or pad effect, an instant tail, still air and the nominal lab mocap. No pad and no
# start: the mission's survey and start (`gcs run --mission M --world worlds/ideal.yaml`).
#
# Not a lab. The failsafe and fault tests fly it, because they test what the ground station does
# when a fault strikes, and the truer default helicopter (docs/model.md, "Actuators") makes
# today's flare miss or crash on slope45-75 before any fault matters (docs/performance.md,
# "Campaigns"). The robust-landing issue moves them back to the default world.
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
