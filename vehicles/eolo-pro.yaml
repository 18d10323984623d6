# Robbe Eolo Pro, as the ground station knows it: the nominal helicopter of the paper.
# Sources and reasoning for every number: docs/model.md ("The vehicle file").
# The SITL's default airframe (sitl/physics/airframe.py) has the same values; a world file
# can make the simulated helicopter differ from this description.
name: Robbe Eolo Pro
mass_kg: 1.3                  # paper: all-up weight 1300 g
skid_depth_m: 0.16            # CG to the skid plane (skids 0.16 m below the CG)
skid_half_length_m: 0.15      # CG to the skid ends, ahead and behind (0.30 m skids)
collective:
  zero_thrust: 0.2            # collective at 0 deg blade pitch: -3..12 deg over 0..1
  thrust_per_unit_n: 35.06    # T_max / (1 - zero_thrust), T_max = 2.2 m g = 28.05 N
drag:
  u_n_s2_m2: 0.012            # 0.5 rho Cd A, forward flat plate 0.02 m^2
  v_n_s2_m2: 0.036            # lateral flat plate 0.06 m^2
  heave_damping_n_s_m: 0.78   # -Z_w m = 0.6 /s x 1.3 kg
rotor:
  governed_rpm: 2600          # 450-class electric head speed
  radius_m: 0.435             # paper: 870 mm rotor
  hub_height_m: 0.096         # rotor plane above the CG
tail_length_m: 0.55           # CG to the tail end, along -x (paper: 725 mm long)
attitude_response:            # what the flare planner assumes of the pitch response
  # Identified from flight logs: tools/identify_attitude.py --tail 0.8 --stride 3 over 20 lab
  # slope60 flights (seeds 5000-5019, flown with the previous file), windows of 0.4 s started in
  # the last 0.8 s before the first pad contact: pitch rms 2.8 deg against 5.8 deg for the
  # previous 37 / 0.117 / 4.2 / 0.04 s with a unit feedforward. docs/model.md, "The vehicle file".
  gain_per_s: 8.9             # onboard loop seen from outside: rate demand per rad of error
  rate_lag_s: 0.005           # servos, bar and flapping between rate demand and body rate (the fit's floor)
  pitch_rate_max_rad_s: 4.05  # rotor + bar rate authority
  rate_ff_gain: 1.57          # body-rate demand per rad/s of the shaped target's rate
  delay_s: 0.10               # command sent -> measured response: link, servo, bar, mocap and estimator lag
  thrust_delay_s: 0.12        # thrust command -> thrust, against the velocity estimate (its lag included)
  drag_per_s: 0.1             # linear drag in the flare prediction
autopilot_params:
  # A vehicle that stops hearing the ground station mid-approach must level within half a
  # second, not hold a nose-down approach attitude for ArduPilot's default 3 s.
  GUID_TIMEOUT: 0.5
  # After GUID_TIMEOUT ArduPilot only levels and holds altitude, and GUIDED_NOGPS holds no
  # position: a vehicle that has lost the ground station would drift at height until its
  # battery ran out. The GCS failsafe (off by default) lands it FS_GCS_TIMEOUT after the last
  # ground-station heartbeat: 5 = Land (every action ends in Land without a position fix).
  FS_GCS_ENABLE: 5
  # ArduPilot shapes every attitude command with ATC_INPUT_TC (default 0.15 s): its last
  # 25 deg of a 70 deg pitch-up then take about 0.45 s, and on the 60 and 75 deg pads the
  # vehicle reaches the plate 8 to 10 deg short of aligned. 0.05 s is ArduPilot's "Very
  # Crisp" setting; the flare planner models the value it sets (docs/control.md).
  ATC_INPUT_TC: 0.05
autopilot_bits:
  # Bit 3 of GUID_OPTIONS: SET_ATTITUDE_TARGET thrust is a collective demand (ArduPilot's
  # default 0 reads it as a climb rate). The ground station reads GUID_OPTIONS, sets this
  # bit, keeps the others and reads it back.
  GUID_OPTIONS: 8
autopilot_checks:
  # Read before arming, never written: the operator owns these. The ground station waits out
  # the autopilot's own rotor run-up estimate before it asks for a take-off (ArduPilot holds a
  # landed heli on the ground until it completes, and reports it on no message).
  H_RSC_RAMP_TIME:
    min: 0
    max: 30
    why: "the run-up estimate lasts at least the ramp time + 1 s"
  H_RSC_RUNUP_TIME:
    min: 1
    max: 60
    why: "the take-off waits for the autopilot's run-up estimate; over 60 s is past the spool timeout"
  DISARM_DELAY:
    # ArduCopter engages the interlock 2 s after arming; a landed heli with the interlock off
    # auto-disarms after DISARM_DELAY, so a shorter delay could disarm it before the run-up.
    min: 5
    max: 127
    also: [0]
    why: "auto-disarm must not fire between arming and the interlock engaging (0 = off)"
  MAV_GCS_SYSID:
    min: 255
    max: 255
    why: "the GCS failsafe (FS_GCS_ENABLE) watches only this system id's heartbeat: the ground station's, 255"
  FS_GCS_TIMEOUT:
    min: 0.5
    max: 10
    why: "a vehicle that lost the ground station lands this long after its last heartbeat"
