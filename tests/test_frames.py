"""contract/frames.py: quaternion order, Euler convention, the 1 kHz matrix fast paths against SciPy."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from contract.frames import (attitude_error_frd, dcm_from_euler, dcm_from_q_wxyz, euler_from_q_wxyz, euler_from_rotation, heading_from_ned,
                        q_mul_wxyz, q_wxyz_from_euler, q_wxyz_from_rotation, q_wxyz_from_rotvec,
                        rotation_from_euler, rotvec_between_q, rotvecs_between_q, rotation_from_q_wxyz, so3_log, so3_log_matrix, wrap_pi)

angle = st.floats(-math.pi, math.pi, allow_nan=False)
# pitch strictly inside (-90, 90) deg so that ZYX Euler angles are unique
pitch_inside = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3)


@st.composite
def unit_vectors(draw):
    v = np.array([draw(st.floats(-1, 1)) for _ in range(3)])
    if np.linalg.norm(v) < 1e-3:
        v = np.array([0.0, 0.0, 1.0])
    return v / np.linalg.norm(v)


# Rotation angles with the awkward ends of [0, pi] sampled on purpose.
rotation_angle = st.one_of(
    st.floats(0.0, math.pi),
    st.sampled_from([0.0, 1e-12, 1e-9, 1e-7, 1e-6, 1.0001e-6, 1e-5, 1e-3]),
    st.sampled_from([math.pi - d for d in (1e-1, 1e-2, 1.001e-3, 1e-3, 0.999e-3, 1e-4, 1e-6, 1e-9)] + [math.pi]),
)


@st.composite
def rotations(draw):
    return Rotation.from_rotvec(draw(unit_vectors()) * draw(rotation_angle))


# ---------------------------------------------------------------- quaternion order
def test_quaternion_is_scalar_first():
    a = 0.7
    q = [math.cos(a / 2), math.sin(a / 2), 0.0, 0.0]           # (w, x, y, z): rotation about x
    r = rotation_from_q_wxyz(q)
    np.testing.assert_allclose(r.as_matrix(), Rotation.from_euler("x", a).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(q_wxyz_from_rotation(Rotation.from_euler("z", a)),
                               [math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)], atol=1e-12)


@settings(max_examples=200)
@given(rotations())
def test_q_wxyz_matches_scipy_xyzw_reordered(r):
    q = q_wxyz_from_rotation(r)
    xyzw = r.as_quat(canonical=True)
    np.testing.assert_allclose(q, [xyzw[3], xyzw[0], xyzw[1], xyzw[2]], atol=1e-12)
    assert q[0] >= 0.0
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12


@settings(max_examples=200)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 1e-2))
def test_quaternion_round_trip(v):
    q = np.asarray(v) / np.linalg.norm(v)
    q_back = q_wxyz_from_rotation(rotation_from_q_wxyz(q))
    # q and -q are the same rotation; the canonical one has w >= 0
    sign = 1.0 if q_back @ q >= 0 else -1.0
    np.testing.assert_allclose(sign * q_back, q, atol=1e-9)
    np.testing.assert_allclose(rotation_from_q_wxyz(q_back).as_matrix(), rotation_from_q_wxyz(q).as_matrix(),
                               atol=1e-9)


def test_quaternion_is_ned_from_frd():
    """A 90 deg yaw quaternion maps the body forward axis onto east (R_ned_from_frd)."""
    q = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    np.testing.assert_allclose(rotation_from_q_wxyz(q).apply([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-12)


# ---------------------------------------------------------------- Euler
@settings(max_examples=200)
@given(angle, pitch_inside, angle)
def test_euler_round_trip(roll, pitch, yaw):
    r2, p2, y2 = euler_from_rotation(rotation_from_euler(roll, pitch, yaw))
    assert abs(wrap_pi(r2 - roll)) < 1e-7
    assert abs(p2 - pitch) < 1e-7
    assert abs(wrap_pi(y2 - yaw)) < 1e-7


def test_euler_signs_are_nose_up_right_wing_down_nose_right():
    # positive pitch: the nose (body x) points up, i.e. negative NED z
    assert rotation_from_euler(0.0, 0.3, 0.0).apply([1, 0, 0])[2] < 0
    # positive roll: the right wing (body y) points down, positive NED z
    assert rotation_from_euler(0.3, 0.0, 0.0).apply([0, 1, 0])[2] > 0
    # positive yaw: the nose swings from north to east
    assert rotation_from_euler(0.0, 0.0, 0.3).apply([1, 0, 0])[1] > 0


# ---------------------------------------------------------------- matrix fast paths
@settings(max_examples=300)
@given(angle, st.floats(-math.pi / 2, math.pi / 2), angle)
def test_dcm_from_euler_equals_scipy(roll, pitch, yaw):
    np.testing.assert_allclose(dcm_from_euler(roll, pitch, yaw),
                               rotation_from_euler(roll, pitch, yaw).as_matrix(), atol=1e-12)


@settings(max_examples=300)
@given(angle, st.floats(-math.pi / 2, math.pi / 2), angle)
def test_q_wxyz_from_euler_equals_scipy(roll, pitch, yaw):
    got = q_wxyz_from_euler(roll, pitch, yaw)
    assert got[0] >= 0.0
    assert_same_rotation(got, q_wxyz_from_rotation(rotation_from_euler(roll, pitch, yaw)))


@settings(max_examples=300)
@given(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) < math.pi - 1e-6))
def test_q_wxyz_from_rotvec_equals_scipy(v):
    np.testing.assert_allclose(q_wxyz_from_rotvec(v), q_wxyz_from_rotation(Rotation.from_rotvec(v)), atol=1e-12)


@pytest.mark.parametrize("v", [(0.0, 0.0, 0.0), (1e-9, 0.0, 0.0), (0.0, 5e-4, 0.0), (2e-3, -1e-3, 1e-3)])
def test_q_wxyz_from_rotvec_near_zero(v):
    np.testing.assert_allclose(q_wxyz_from_rotvec(v), q_wxyz_from_rotation(Rotation.from_rotvec(v)), atol=1e-15)


@settings(max_examples=300)
@given(rotations(), rotations())
def test_q_mul_wxyz_equals_scipy_composition(a, b):
    got = q_mul_wxyz(q_wxyz_from_rotation(a), q_wxyz_from_rotation(b))
    assert got[0] >= 0.0
    assert_same_rotation(got, q_wxyz_from_rotation(a * b))


@settings(max_examples=300)
@given(rotations(), rotations())
def test_rotvec_between_q_equals_scipy(a, b):
    want = (a.inv() * b).as_rotvec()
    if math.pi - np.linalg.norm(want) > 1e-6:       # at pi, v and -v are one rotation
        np.testing.assert_allclose(rotvec_between_q(q_wxyz_from_rotation(a), q_wxyz_from_rotation(b)), want, atol=1e-9)


@settings(max_examples=100)
@given(rotations(), st.lists(rotations(), min_size=1, max_size=5))
def test_rotvecs_between_q_is_the_batch_of_the_float_form(a, bs):
    qa = q_wxyz_from_rotation(a)
    qs = np.array([q_wxyz_from_rotation(b) for b in bs])
    want = np.array([rotvec_between_q(qa, q) for q in qs])
    for got, w in zip(rotvecs_between_q(qa, qs), want):
        if math.pi - np.linalg.norm(w) > 1e-6:          # at pi, v and -v are one rotation
            np.testing.assert_allclose(got, w, atol=1e-9)


@pytest.mark.parametrize("ang", [0.0, 1e-12, 1e-8, 5e-4, 2e-3, 0.3])
def test_rotvec_between_q_small_angles(ang):
    a = Rotation.from_rotvec([0.3, -0.2, 0.1])
    b = a * Rotation.from_rotvec([ang, 0.0, 0.0])
    np.testing.assert_allclose(rotvec_between_q(q_wxyz_from_rotation(a), q_wxyz_from_rotation(b)), [ang, 0.0, 0.0],
                               atol=1e-14)


@settings(max_examples=300)
@given(rotations())
def test_dcm_from_q_wxyz_equals_scipy(r):
    np.testing.assert_allclose(dcm_from_q_wxyz(q_wxyz_from_rotation(r)), r.as_matrix(), atol=1e-12)


@settings(max_examples=300)
@given(angle, st.floats(-1.5, 1.5), angle)
def test_euler_from_q_wxyz_equals_scipy(roll, pitch, yaw):
    r = rotation_from_euler(roll, pitch, yaw)
    got, want = np.array(euler_from_q_wxyz(q_wxyz_from_rotation(r))), np.array(euler_from_rotation(r))
    np.testing.assert_allclose(np.angle(np.exp(1j * (got - want))), 0.0, atol=1e-9)   # +-pi are one angle


def assert_same_rotation(q1, q2, atol=1e-12):
    """q and -q are one rotation: at w = 0 the hemisphere is a rounding's choice."""
    assert min(np.abs(q1 - q2).max(), np.abs(q1 + q2).max()) <= atol, (q1, q2)


@settings(max_examples=300)
@given(rotations())
def test_so3_log_matrix_equals_scipy_rotvec(r):
    m = r.as_matrix()
    got = so3_log_matrix(m)
    want = Rotation.from_matrix(m).as_rotvec()
    ang = np.linalg.norm(want)
    assert np.linalg.norm(got) <= math.pi + 1e-9
    if math.pi - ang > 1e-6:
        np.testing.assert_allclose(got, want, atol=1e-8)
        np.testing.assert_allclose(got, so3_log(Rotation.from_matrix(m)), atol=1e-8)
    else:
        # at pi, v and -v are the same rotation: compare as rotations
        np.testing.assert_allclose(Rotation.from_rotvec(got).as_matrix(), m, atol=1e-8)


@pytest.mark.parametrize("ang", [0.0, 1e-10, 1e-7, 1e-6, 2e-6, 1e-4, 0.5, 2.0, math.pi - 2e-3, math.pi - 1e-3,
                                 math.pi - 5e-4, math.pi - 1e-8])
def test_so3_log_matrix_branch_edges(ang):
    """Each branch of so3_log_matrix (small angle, generic, near pi) and their boundaries."""
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    m = Rotation.from_rotvec(axis * ang).as_matrix()
    got = so3_log_matrix(m)
    assert abs(np.linalg.norm(got) - ang) < 1e-8
    if ang > 1e-9:
        np.testing.assert_allclose(got / np.linalg.norm(got), axis, atol=1e-6)


# ---------------------------------------------------------------- attitude error
@settings(max_examples=200)
@given(rotations())
def test_attitude_error_zero_for_equal_rotations(r):
    np.testing.assert_allclose(attitude_error_frd(r, r), np.zeros(3), atol=1e-9)


@settings(max_examples=200)
@given(rotations(), rotations())
def test_attitude_error_norm_is_angle_between(r_cmd, r):
    m = r_cmd.as_matrix().T @ r.as_matrix()
    between = math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(m) - 1.0))))
    assert abs(np.linalg.norm(attitude_error_frd(r_cmd, r)) - between) < 1e-6


@settings(max_examples=200)
@given(rotations(), unit_vectors(), st.floats(0.0, 3.0))
def test_attitude_error_is_the_body_rotation_past_the_command(r_cmd, axis, ang):
    """R = R_cmd exp([e]x) (rotated by e in the commanded body frame) gives error e."""
    e = axis * ang
    r = r_cmd * Rotation.from_rotvec(e)
    np.testing.assert_allclose(attitude_error_frd(r_cmd, r), e, atol=1e-8)


def test_attitude_error_pitched_up_past_command_is_positive_y():
    err = attitude_error_frd(rotation_from_euler(0, 0.1, 0), rotation_from_euler(0, 0.3, 0))
    np.testing.assert_allclose(err, [0.0, 0.2, 0.0], atol=1e-12)


# ---------------------------------------------------------------- heading frame
@pytest.mark.parametrize("vec_ne, yaw_deg, want", [
    ((1.0, 0.0), 0.0, (1.0, 0.0)),
    ((1.0, 0.0), 90.0, (0.0, -1.0)),    # facing east, north is to the left
    ((0.0, 1.0), 90.0, (1.0, 0.0)),     # facing east, east is forward
    ((0.0, 1.0), 0.0, (0.0, 1.0)),
    ((1.0, 0.0), 180.0, (-1.0, 0.0)),
    ((1.0, 0.0), -90.0, (0.0, 1.0)),
    ((1.0, 1.0), 45.0, (math.sqrt(2.0), 0.0)),
])
def test_heading_from_ned(vec_ne, yaw_deg, want):
    np.testing.assert_allclose(heading_from_ned(vec_ne, math.radians(yaw_deg)), want, atol=1e-12)


@settings(max_examples=200)
@given(st.floats(-10, 10), st.floats(-10, 10), angle)
def test_heading_from_ned_equals_inverse_yaw_rotation(n, e, yaw):
    """The heading frame is the body frame without roll and pitch: R_z(yaw)^T applied to (n, e)."""
    want = rotation_from_euler(0.0, 0.0, yaw).inv().apply([n, e, 0.0])[:2]
    np.testing.assert_allclose(heading_from_ned((n, e), yaw), want, atol=1e-9)


@given(st.floats(-100, 100))
def test_wrap_pi_range_and_equivalence(a):
    w = wrap_pi(a)
    assert -math.pi <= w < math.pi
    assert abs(math.sin(w) - math.sin(a)) < 1e-9 and abs(math.cos(w) - math.cos(a)) < 1e-9
