"""sitl/autopilot/attitude.py: ArduPilot's attitude input shaping (input_quaternion ->
input_shaping_angle -> sqrt_controller) and the inner law on the shaped target; the emulator's
wiring of the ATC_* parameters."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial.transform import Rotation

from contract.frames import dcm_from_euler, q_wxyz_from_rotation, so3_log_matrix
from contract.shaping import sqrt_controller
from sitl.autopilot.attitude import AttitudeGains, Shaping, Target, _exp_so3, _log_vee, attitude_law, shape, track
from sitl.autopilot.emulator import DEFAULT_PARAMS, GUIDED_NOGPS, LOOP_PERIOD_S, PARAM_TYPES, Autopilot

DT = 0.001
LEVEL = dcm_from_euler(0.0, 0.0, 0.0)


def pitch_step(step_rad: float, s: Shaping, seconds: float):
    """Shaped target's pitch and pitch rate after a pitch step from level, every 1 ms."""
    tgt, cmd = Target(LEVEL), dcm_from_euler(0.0, step_rad, 0.0)
    pitch, rate = [], []
    for _ in range(int(round(seconds / DT))):
        tgt = shape(tgt, cmd, s, DT)
        pitch.append(float(so3_log_matrix(tgt.dcm)[1]))
        rate.append(tgt.omega_rad_s[1])
    return np.array(pitch), np.array(rate)


# ---------------------------------------------------------------- sqrt_controller
def test_sqrt_controller_is_linear_near_zero_and_sqrt_beyond():
    p, a = 1 / 0.15, 19.2
    lin = a / p ** 2
    assert sqrt_controller(0.5 * lin, p, a, 0.0) == pytest.approx(0.5 * lin * p)
    assert sqrt_controller(3 * lin, p, a, 0.0) == pytest.approx(math.sqrt(2 * a * (3 * lin - lin / 2)))
    assert sqrt_controller(-3 * lin, p, a, 0.0) == pytest.approx(-math.sqrt(2 * a * (3 * lin - lin / 2)))
    # continuous at the switch, and never more than the error per step
    assert sqrt_controller(lin * (1 + 1e-9), p, a, 0.0) == pytest.approx(sqrt_controller(lin, p, a, 0.0), rel=1e-6)
    assert sqrt_controller(1e-4, 1000.0, 0.0, DT) == pytest.approx(1e-4 / DT)


def test_exp_matches_scipy():
    for w in ([0.1, -0.2, 0.3], [1e-9, 0, 0], [0.0, 2.5, 0.0]):
        np.testing.assert_allclose(np.array(_exp_so3(*w)), Rotation.from_rotvec(w).as_matrix(), atol=1e-12)


@settings(max_examples=100)
@given(st.lists(st.floats(-3.1, 3.1), min_size=3, max_size=3))
def test_plain_float_log_matches_the_contracts(v):
    r = Rotation.from_rotvec(v).as_matrix()
    np.testing.assert_allclose(_log_vee(r.tolist()), so3_log_matrix(r), atol=1e-9)


# ---------------------------------------------------------------- step responses
@pytest.mark.parametrize("tc", [0.1, 0.15, 0.2])
def test_small_step_time_constant_is_input_tc(tc):
    """A 2 deg step stays in the sqrt controller's linear region: first order, time constant TC
    (plus the few ms the acceleration limit takes to reach the initial rate)."""
    step = math.radians(2.0)
    pitch, _ = pitch_step(step, Shaping(input_tc_s=tc), 1.0)
    t63 = (np.argmax(pitch >= step * (1 - math.exp(-1))) + 1) * DT
    assert t63 == pytest.approx(tc, rel=0.1)
    assert pitch[-1] == pytest.approx(step, abs=step * 0.01)
    assert pitch.max() <= step * (1 + 1e-6)          # no overshoot


def test_large_step_respects_the_acceleration_limit():
    s = Shaping()
    accel = s.accel_max_rad_s2[1]
    assert accel == pytest.approx(math.radians(1100.0))
    step = math.radians(60.0)
    pitch, rate = pitch_step(step, s, 2.0)
    acc = np.diff(np.r_[0.0, rate]) / DT
    assert np.abs(acc).max() <= accel * (1 + 1e-9)
    assert np.abs(acc).max() >= accel * 0.999         # the limit is what shapes the start
    assert pitch.max() <= step * (1 + 1e-3)
    assert pitch[-1] == pytest.approx(step, abs=math.radians(0.1))
    # slower than the small-signal law alone: the 60 deg take more than 3 TC to 95 %
    t95 = (np.argmax(pitch >= 0.95 * step) + 1) * DT
    assert 0.45 < t95 < 0.9


def test_rate_cap_when_rate_max_positive():
    cap = math.radians(90.0)
    _, rate = pitch_step(math.radians(60.0), Shaping(rate_max_rad_s=(0.0, cap, 0.0)), 2.0)
    assert rate.max() <= cap + 1e-12
    assert rate.max() == pytest.approx(cap)
    _, free = pitch_step(math.radians(60.0), Shaping(), 2.0)
    assert free.max() > 1.5 * cap                     # the cap really bit


# ---------------------------------------------------------------- FF_ENAB 0 and the inner law
@st.composite
def rotations(draw):
    v = np.array([draw(st.floats(-1, 1)) for _ in range(3)])
    n = np.linalg.norm(v)
    return Rotation.from_rotvec(v / n * draw(st.floats(0.0, 3.0)) if n > 1e-3 else np.zeros(3)).as_matrix()


@settings(max_examples=100)
@given(rotations(), rotations(), rotations())
def test_shaping_off_is_the_paper_law_exactly(r_prev, r_cmd, r):
    """ATC_RATE_FF_ENAB 0: the target jumps to the command and the law is today's, bit for bit."""
    g = AttitudeGains(3.0, 3.0, 1.5, 0.24, 0.24, 0.25)
    t = shape(Target(r_prev, (0.3, -0.2, 0.1)), r_cmd, Shaping(enabled=False), DT)
    assert t.dcm is r_cmd and t.omega_rad_s == (0.0, 0.0, 0.0)
    assert track(t, r, g) == attitude_law(r_cmd, r, g)


def test_feedforward_is_the_target_rate_in_body_axes():
    g = AttitudeGains(3.0, 3.0, 1.5, 0.2, 0.3, 0.4)
    r = dcm_from_euler(0.0, 0.0, 0.0)
    out = track(Target(r, (1.0, 2.0, -1.0)), r, g)       # on target: only the feedforward
    assert out == pytest.approx((0.2, 0.6, -0.4))
    rt = dcm_from_euler(0.0, 0.0, math.pi / 2)          # target yawed 90 deg: its x is the body's y
    out = track(Target(rt, (1.0, 0.0, 0.0)), LEVEL, AttitudeGains(0.0, 0.0, 0.0, 1.0, 1.0, 1.0))
    assert out == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)


def test_shaping_from_params_in_ardupilot_units():
    s = Shaping.from_params({**DEFAULT_PARAMS, "ATC_RATE_P_MAX": 180.0, "ATC_ACCEL_Y_MAX": 18000.0,
                             "ATC_RATE_FF_ENAB": 0.0})
    assert s.input_tc_s == pytest.approx(0.15)
    assert s.accel_max_rad_s2 == pytest.approx((math.radians(1100), math.radians(1100), math.radians(180)))
    assert s.rate_max_rad_s == pytest.approx((0.0, math.pi, 0.0))
    assert s.enabled is False
    assert Shaping.from_params(DEFAULT_PARAMS) == Shaping()        # the defaults are ArduPilot's


def test_atc_parameters_have_real_types_and_defaults():
    f32, i8 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT8
    want = {"ATC_INPUT_TC": (0.15, f32), "ATC_ACCEL_R_MAX": (110000.0, f32), "ATC_ACCEL_P_MAX": (110000.0, f32),
            "ATC_ACCEL_Y_MAX": (27000.0, f32), "ATC_RATE_R_MAX": (0.0, f32), "ATC_RATE_P_MAX": (0.0, f32),
            "ATC_RATE_Y_MAX": (0.0, f32), "ATC_RATE_FF_ENAB": (1.0, i8)}
    for name, (value, kind) in want.items():
        assert (DEFAULT_PARAMS[name], PARAM_TYPES[name]) == (value, kind), name


# ---------------------------------------------------------------- emulator wiring
MAV = mavlink.MAVLink(None, srcSystem=255)


def wire(msg):
    return MAV.decode(bytearray(msg.pack(MAV)))


def flying_autopilot() -> Autopilot:
    ap = Autopilot(mavlink.MAVLink(None, srcSystem=1), hover_collective=0.56, governed_rpm=2600.0,
                   ekf_ready_s=0.0)
    ap.handle(wire(MAV.set_mode_encode(1, 1, GUIDED_NOGPS)), 0.0)
    ap.armed, ap.landed, ap.interlock_high, ap.armed_at_s = True, False, True, -10.0   # in the air, rotor running
    return ap


def command(ap, t_s, pitch_rad, ms):
    q = q_wxyz_from_rotation(Rotation.from_matrix(dcm_from_euler(0.0, pitch_rad, 0.0)))
    ap.handle(wire(MAV.set_attitude_target_encode(ms, 1, 1, 0b111, [float(v) for v in q], 0, 0, 0, 0.56)), t_s)


def fly(ap, t0, seconds, dcm=LEVEL):
    out = None
    for i in range(int(round(seconds / DT))):
        out = ap.controls(t0 + i * DT, dcm, (0.0, 0.0, 0.0), np.zeros(3), on_ground=False)
    return out


def test_emulator_flies_the_shaped_target_and_reports_it():
    ap = flying_autopilot()
    command(ap, 0.0, math.radians(60.0), 1)
    fly(ap, 0.0, 0.05)
    pitch_t = so3_log_matrix(ap.last_rot_cmd)[1]
    assert 0.0 < pitch_t < math.radians(5.0)            # 50 ms in: only a few degrees of the 60
    c = ap.last_controls
    assert c.pitch_cyclic == pytest.approx(track(ap.att_target, LEVEL, ap.gains)[1])
    command(ap, 1.0, math.radians(60.0), 2)
    fly(ap, 0.05, 1.5)
    assert so3_log_matrix(ap.last_rot_cmd)[1] == pytest.approx(math.radians(60.0), abs=math.radians(0.5))


def test_emulator_with_ff_enab_0_is_the_paper_law():
    ap = flying_autopilot()
    ap.handle(wire(MAV.param_set_encode(1, 1, b"ATC_RATE_FF_ENAB", 0.0, mavlink.MAV_PARAM_TYPE_INT8)), 0.0)
    assert ap.shaping.enabled is False
    command(ap, 0.0, math.radians(60.0), 1)
    body = dcm_from_euler(0.05, 0.1, 0.0)
    c = fly(ap, 0.0, 0.01, body)
    np.testing.assert_allclose(ap.last_rot_cmd, dcm_from_euler(0.0, math.radians(60.0), 0.0), atol=1e-6)
    assert (c.roll_cyclic, c.pitch_cyclic, c.rudder) == attitude_law(ap.setpoint.dcm_cmd, body, ap.gains)


def test_relaxed_on_the_ground_the_target_is_the_attitude():
    ap = flying_autopilot()
    command(ap, 0.0, math.radians(30.0), 1)
    fly(ap, 0.0, 0.2)
    assert ap.att_target.omega_rad_s[1] > 0.5
    sitting = dcm_from_euler(0.0, math.radians(60.0), 0.0)   # on the pad, collective at idle
    ap.params["GUID_OPTIONS"] = 8.0                         # thrust is collective
    command(ap, 0.2, math.radians(30.0), 2)
    ap.setpoint = type(ap.setpoint)(0.2, ap.setpoint.dcm_cmd, 0.0, ap.setpoint.q_wxyz, use_thrust=True)   # collective 0
    c = ap.controls(0.2, sitting, (0.0, math.radians(60.0), 0.0), np.zeros(3), on_ground=True)
    assert (c.roll_cyclic, c.pitch_cyclic, c.rudder) == (0.0, 0.0, 0.0)
    # reset to the attitude with zero rate, then one step of shaping towards the command
    assert so3_log_matrix(ap.att_target.dcm)[1] == pytest.approx(math.radians(60.0), abs=1e-9)
    assert abs(ap.att_target.omega_rad_s[1]) <= Shaping().accel_max_rad_s2[1] * LOOP_PERIOD_S + 1e-12
