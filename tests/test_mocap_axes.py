"""contract/mocap_axes.py and gcs.io.mocap.LabConfig: each mocap system's axes into NED/FRD,
with fixed vectors per system (a body 1 m along the lab's forward axis, a body turned in the
lab), the lab's origin and heading, and the SITL's inverse."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_euler
from contract.mocap_axes import AXES, from_ned, lab_frame, to_ned
from gcs.io.mocap import LabConfig

S = math.sqrt(0.5)
IDENTITY = [1.0, 0.0, 0.0, 0.0]


def _q_lab(axis_lab, angle_rad):
    """(w, x, y, z) of a rotation about a lab axis."""
    return Rotation.from_rotvec(np.asarray(axis_lab, float) * angle_rad).as_quat(scalar_first=True)


def _same_q(a, b):
    return np.allclose(a, b, atol=1e-12) or np.allclose(a, -np.asarray(b), atol=1e-12)


# (system, mission axes, lab vector 1 m along the system's north-pointing axis, that system's up axis)
SYSTEMS = [
    ("vicon", "auto", [1, 0, 0], [0, 0, 1]),
    ("qualisys", "auto", [1, 0, 0], [0, 0, 1]),
    ("vrpn", "auto", [1, 0, 0], [0, 0, 1]),
    ("optitrack", "auto", [1, 0, 0], [0, 1, 0]),       # Motive's Y-up default
    ("optitrack", "z_up", [1, 0, 0], [0, 0, 1]),       # Motive streaming Z-up
]


@pytest.mark.parametrize("kind,axes,north_lab,up_lab", SYSTEMS)
def test_a_body_along_the_lab_forward_axis_at_heading_90(kind, axes, north_lab, up_lab):
    """Lab turned 90 deg clockwise (its forward axis points east), origin at (1, 2, 0) NED: a
    body 1 m along that axis, level and at zero rotation, is 1 m east of the origin, heading east."""
    lab = LabConfig(axes=axes, origin_ned_m=(1.0, 2.0, 0.0), heading_offset_deg=90.0).frame(kind)
    pos, q = to_ned(lab, north_lab, IDENTITY)
    assert np.allclose(pos, [1.0, 3.0, 0.0], atol=1e-12)
    assert _same_q(q, [S, 0.0, 0.0, S])                          # yaw +90 deg (east), level


@pytest.mark.parametrize("kind,axes,north_lab,up_lab", SYSTEMS)
def test_up_in_the_lab_is_up_and_a_turn_about_up_is_a_turn_to_the_left(kind, axes, north_lab, up_lab):
    lab = LabConfig(axes=axes).frame(kind)
    pos, _ = to_ned(lab, up_lab, IDENTITY)
    assert np.allclose(pos, [0.0, 0.0, -1.0], atol=1e-12)        # 1 m up: NED z = -1
    # +90 deg about the lab's up axis: counter-clockwise seen from above, the nose to the west
    _, q = to_ned(lab, [0, 0, 0], _q_lab(up_lab, math.pi / 2))
    assert _same_q(q, [S, 0.0, 0.0, -S])                         # yaw -90 deg


def test_a_nose_up_pitch_in_a_z_up_lab():
    """Qualisys/Vicon body axes are FLU: nose up is a negative rotation about the body's y (left)."""
    lab = lab_frame("z_up")
    _, q = to_ned(lab, [0, 0, 0], _q_lab([0, 1, 0], -math.radians(60)))
    assert _same_q(q, q_wxyz_from_euler(0.0, math.radians(60), 0.0))


def test_enu_faces_east_at_zero_rotation_and_ned_is_the_identity():
    _, q = to_ned(lab_frame("enu"), [0, 0, 0], IDENTITY)
    assert _same_q(q, [S, 0.0, 0.0, S])                          # ROS ENU: yaw 0 is east
    pos, _ = to_ned(lab_frame("enu"), [0, 1, 0], IDENTITY)
    assert np.allclose(pos, [1.0, 0.0, 0.0])                     # y north
    q0 = q_wxyz_from_euler(0.1, -0.2, 0.3)
    pos, q = to_ned(lab_frame("ned"), [1, 2, 3], q0)
    assert np.allclose(pos, [1, 2, 3]) and _same_q(q, q0)


def test_unknown_axes_are_refused():
    with pytest.raises(ValueError, match="unknown mocap axes"):
        lab_frame("x_up")


@given(st.sampled_from(sorted(AXES)), st.floats(-180, 180), st.tuples(*[st.floats(-5, 5)] * 3),
       st.tuples(*[st.floats(-3, 3)] * 3), st.tuples(*[st.floats(-math.pi, math.pi)] * 3))
def test_from_ned_inverts_to_ned(axes, heading_deg, origin, pos_ned, euler):
    """What the SITL serves (from_ned) is what the ground station reads back (to_ned)."""
    lab = lab_frame(axes, origin, heading_deg)
    q = q_wxyz_from_euler(*euler)
    p_lab, q_lab = from_ned(lab, pos_ned, q)
    pos, q2 = to_ned(lab, p_lab, q_lab)
    assert np.allclose(pos, pos_ned, atol=1e-9)
    assert _same_q(q2, q) or np.allclose(q2, q, atol=1e-9) or np.allclose(q2, -q, atol=1e-9)
