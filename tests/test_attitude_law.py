"""sitl/autopilot/emulator.py: the onboard attitude law (sign-corrected paper law) and the GUIDED_NOGPS
setpoint validation rules."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial.transform import Rotation

from contract.frames import dcm_from_euler, q_wxyz_from_rotation, so3_log_matrix
from sitl.autopilot.attitude import AttitudeGains, attitude_law
from sitl.autopilot.emulator import GUIDED_NOGPS, STABILIZE, Autopilot
from sitl.physics.rotor import RotorControls, RotorState, rotor_step
from sitl.physics.airframe import HeliParams

K = AttitudeGains()
LEVEL = dcm_from_euler(0.0, 0.0, 0.0)


# ---------------------------------------------------------------- signs
def test_zero_error_zero_output():
    r = dcm_from_euler(0.2, -0.3, 1.0)
    assert attitude_law(r, r, K) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("axis, name", [(0, "roll"), (1, "pitch"), (2, "yaw")])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_body_past_the_command_gives_cyclic_against_it(axis, name, sign):
    """Pitched up past the command -> negative (nose-down) pitch cyclic, and so on per axis."""
    angles = [0.0, 0.0, 0.0]            # roll, pitch, yaw
    angles[axis] = sign * 0.1
    out = attitude_law(LEVEL, dcm_from_euler(*angles), K)
    gain = (K.k_roll, K.k_pitch, K.k_yaw)[axis]
    assert out[axis] == pytest.approx(-gain * sign * 0.1, rel=1e-9)
    for other in {0, 1, 2} - {axis}:
        assert out[other] == pytest.approx(0.0, abs=1e-12)


def test_command_pitched_up_from_level_gives_nose_up_cyclic():
    roll_c, pitch_c, rud = attitude_law(dcm_from_euler(0.0, math.radians(60), 0.0), LEVEL, K)
    assert pitch_c > 0.0
    assert pitch_c == 1.0               # 60 deg * 3 /rad saturates


def test_outputs_are_clipped_to_unit_range():
    out = attitude_law(LEVEL, dcm_from_euler(2.0, 1.2, -3.0), K)
    assert all(-1.0 <= v <= 1.0 for v in out)
    assert max(abs(v) for v in out) == 1.0


@st.composite
def rotations(draw):
    v = np.array([draw(st.floats(-1, 1)) for _ in range(3)])
    assume(np.linalg.norm(v) > 1e-3)
    return Rotation.from_rotvec(v / np.linalg.norm(v) * draw(st.floats(0.0, math.pi)))


@settings(max_examples=200)
@given(rotations(), rotations())
def test_negative_feedback_reduces_the_attitude_error(r_cmd, r):
    """Treating the law's outputs as body rates (any positive per-axis scale), the error angle
    |vee(log(R_cmd^T R))| decreases: the law always pushes towards the command."""
    dcm_cmd, dcm = r_cmd.as_matrix(), r.as_matrix()
    eps = so3_log_matrix(dcm_cmd.T @ dcm)
    ang = np.linalg.norm(eps)
    assume(1e-3 < ang < math.pi - 1e-2)
    delta = np.array(attitude_law(dcm_cmd, dcm, K))
    assert float(eps @ delta) < 0.0
    for scale in (np.array([1.0, 1.0, 1.0]), np.array([2.0, 0.5, 4.0])):
        dt = 1e-3
        dcm_next = dcm @ Rotation.from_rotvec(scale * delta * dt).as_matrix()   # body-frame rates
        assert np.linalg.norm(so3_log_matrix(dcm_cmd.T @ dcm_next)) < ang


def test_kinematic_closed_loop_converges():
    """Body rate proportional to the cyclic (what the rotor and bar do at low frequency): the
    attitude converges to the command from a large initial error."""
    dcm_cmd = dcm_from_euler(0.1, math.radians(60.0), 0.0)
    dcm = dcm_from_euler(-0.3, -0.2, 0.8)
    dt = 0.001
    for _ in range(5000):
        rate = 4.0 * np.array(attitude_law(dcm_cmd, dcm, K))   # rad/s per unit cyclic
        dcm = dcm @ Rotation.from_rotvec(rate * dt).as_matrix()
    assert np.linalg.norm(so3_log_matrix(dcm_cmd.T @ dcm)) < 1e-3


def test_law_and_rotor_agree_on_the_pitch_sign():
    """Body pitched up past the command -> the law's cyclic -> a nose-down rotor moment."""
    p = HeliParams()
    cyc = attitude_law(LEVEL, dcm_from_euler(0.0, 0.2, 0.0), K)
    s = RotorState(spool=1.0)
    u = RotorControls(collective=p.hover_collective, roll_cyclic=cyc[0], pitch_cyclic=cyc[1], rudder=cyc[2])
    for _ in range(300):
        s, w = rotor_step(s, u, np.zeros(3), np.zeros(3), True, p, 0.001)
    assert w.moment_frd_nm[1] < 0.0


# ---------------------------------------------------------------- SET_ATTITUDE_TARGET validation
MAV = mavlink.MAVLink(None, srcSystem=1)
Q_OK = q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.3, 0.2, -0.1]))


def wire(msg):
    """Pack and decode, as the SITL receives it (float32 on the wire)."""
    return MAV.decode(bytearray(msg.pack(MAV)))


def target(q=Q_OK, mask=0b111, thrust=0.5, system=1):
    return wire(MAV.set_attitude_target_encode(0, system, 1, mask, [float(v) for v in q], 0.0, 0.0, 0.0, thrust))


def autopilot(mode=GUIDED_NOGPS) -> Autopilot:
    ap = Autopilot(mavlink.MAVLink(None, srcSystem=1), hover_collective=0.56,
                   governed_rpm=2600.0)
    ap.handle(wire(MAV.set_mode_encode(1, 1, mode)), 0.0)
    assert ap.mode == mode
    return ap


@pytest.mark.parametrize("mask", [0b111, 0])
@pytest.mark.parametrize("thrust", [0.0, 0.5, 1.0])
def test_valid_setpoint_is_accepted(mask, thrust):
    ap = autopilot()
    ap.handle(target(mask=mask, thrust=thrust), 1.0)
    assert ap.accepted_setpoints == 1 and ap.rejected_setpoints == 0
    assert ap.setpoint.t_s == 1.0
    assert ap.setpoint.thrust == pytest.approx(thrust)
    np.testing.assert_allclose(ap.setpoint.dcm_cmd, Rotation.from_euler("ZYX", [0.3, 0.2, -0.1]).as_matrix(),
                               atol=1e-6)


@pytest.mark.parametrize("why, kw", [
    ("attitude ignored", {"mask": 0b111 | 128}),
    ("thrust ignored", {"mask": 0b111 | 64}),
    ("rate bits not all-or-nothing", {"mask": 0b001}),
    ("rate bits not all-or-nothing", {"mask": 0b110}),
    ("quaternion not unit", {"q": Q_OK * 1.002}),
    ("quaternion zero", {"q": np.zeros(4)}),
    ("quaternion not finite", {"q": np.array([math.nan, 0.0, 0.0, 0.0])}),
    ("thrust not finite", {"thrust": math.nan}),
    ("thrust above 1", {"thrust": 1.01}),
    ("thrust below 0", {"thrust": -0.01}),
])
def test_invalid_setpoint_is_rejected(why, kw):
    ap = autopilot()
    ap.handle(target(**kw), 1.0)
    assert ap.rejected_setpoints == 1, why
    assert ap.accepted_setpoints == 0 and ap.setpoint is None


def test_quaternion_norm_tolerance():
    ap = autopilot()
    ap.handle(target(q=Q_OK * 1.0005), 1.0)
    assert ap.accepted_setpoints == 1


def test_rejected_setpoint_keeps_the_previous_one():
    ap = autopilot()
    ap.handle(target(thrust=0.4), 1.0)
    ap.handle(target(thrust=2.0), 1.1)
    assert ap.setpoint.thrust == pytest.approx(0.4) and ap.setpoint.t_s == 1.0


def test_valid_setpoint_outside_guided_is_ignored_not_rejected():
    ap = autopilot(STABILIZE)
    ap.handle(target(), 1.0)
    assert ap.setpoint is None
    assert ap.accepted_setpoints == 0 and ap.rejected_setpoints == 0


def test_setpoint_for_another_system_is_ignored():
    ap = autopilot()
    ap.handle(target(system=7), 1.0)
    assert ap.setpoint is None and ap.rejected_setpoints == 0
