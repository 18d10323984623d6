"""Frames, rotations and quaternion order: written once, here.

Conventions (used by both the ground station and the SITL):

* World frame: local NED (x north, y east, z down), metres.
* Body frame: FRD (x forward, y right, z down).
* Attitude: ``R_ned_from_frd`` maps body vectors into NED, i.e. ``v_ned = R @ v_frd``.
* Quaternions on the wire and in this project's types are **(w, x, y, z)**, the
  MAVLink order, rotating NED into FRD in MAVLink's wording, which is the same
  rotation as ``R_ned_from_frd`` above. SciPy stores (x, y, z, w); every
  conversion goes through :func:`rotation_from_q_wxyz` / :func:`q_wxyz_from_rotation`.
* Euler angles are ZYX (yaw psi, pitch theta, roll phi), radians.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

GRAVITY_M_S2 = 9.80665


def rotation_from_q_wxyz(q_wxyz) -> Rotation:
    """SciPy rotation from a (w, x, y, z) quaternion (normalised by SciPy)."""
    return Rotation.from_quat(np.asarray(q_wxyz, dtype=float), scalar_first=True)


def q_wxyz_from_rotation(rot: Rotation) -> np.ndarray:
    """(w, x, y, z) quaternion with w >= 0 (canonical hemisphere)."""
    q = rot.as_quat(canonical=True, scalar_first=True)
    return np.asarray(q, dtype=float)


def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Rotation:
    """R_ned_from_frd from ZYX Euler angles (yaw, then pitch, then roll)."""
    return Rotation.from_euler("ZYX", [yaw_rad, pitch_rad, roll_rad])


def euler_from_rotation(rot: Rotation) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians, ZYX convention."""
    yaw, pitch, roll = rot.as_euler("ZYX")
    return float(roll), float(pitch), float(yaw)


def so3_log(rot: Rotation) -> np.ndarray:
    """Vee of the matrix logarithm, ``vee(log R)``: rotation vector (axis * angle), rad.

    For ``R_err = R_cmd^T R`` this is the paper's ``[eps_x, eps_y, eps_z]``, expressed
    in the body frame of ``R``'s commanded attitude; it has norm in ``[0, pi]``.
    """
    return np.asarray(rot.as_rotvec(), dtype=float)


def attitude_error_frd(rot_cmd: Rotation, rot: Rotation) -> np.ndarray:
    """``vee(log(R_cmd^T R))``: how far the body is rotated *past* the command, rad, FRD."""
    return so3_log(rot_cmd.inv() * rot)


def heading_from_ned(vec_ne, yaw_rad: float) -> np.ndarray:
    """Rotate a horizontal NED vector (north, east) into the heading frame (forward, right).

    ``[u, v] = [[cos psi, sin psi], [-sin psi, cos psi]] [v_x, v_y]`` — the paper's
    inertial-to-heading rotation, which is correct as printed.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    n, e = float(vec_ne[0]), float(vec_ne[1])
    return np.array([c * n + s * e, -s * n + c * e])


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle into [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


# --------------------------------------------------------------------------------------
# Matrix and quaternion fast paths for the SITL's 1 kHz loop and its 100 Hz mocap, where a SciPy
# Rotation costs ~20-100 us per call. Tested against SciPy (tests/test_frames.py); use SciPy
# everywhere else.

def dcm_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """R_ned_from_frd (3x3) from ZYX Euler angles; equals rotation_from_euler(...).as_matrix()."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def q_wxyz_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """(w, x, y, z) of R_ned_from_frd from ZYX Euler angles, w >= 0; equals
    q_wxyz_from_rotation(rotation_from_euler(...))."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
         cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
    return np.array(q if q[0] >= 0.0 else tuple(-v for v in q))


def dcm_from_q_wxyz(q_wxyz) -> np.ndarray:
    """R_ned_from_frd (3x3) of a unit (w, x, y, z) quaternion; equals
    rotation_from_q_wxyz(q).as_matrix()."""
    w, x, y, z = (float(v) for v in q_wxyz)
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ])


def euler_from_q_wxyz(q_wxyz) -> tuple[float, float, float]:
    """(roll, pitch, yaw), ZYX, of a unit (w, x, y, z) quaternion; equals
    euler_from_rotation(rotation_from_q_wxyz(q)) away from pitch +-90 deg (gimbal lock)."""
    w, x, y, z = (float(v) for v in q_wxyz)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def q_wxyz_from_rotvec(rotvec) -> np.ndarray:
    """(w, x, y, z) of the rotation ``rotvec`` (axis * angle, rad), w >= 0 for angles up to pi;
    equals q_wxyz_from_rotation(Rotation.from_rotvec(rotvec))."""
    x, y, z = (float(v) for v in rotvec)
    angle = math.sqrt(x * x + y * y + z * z)
    # sin(a/2)/a, by its series near 0 (as SciPy does)
    k = 0.5 - angle * angle / 48.0 if angle < 1e-3 else math.sin(0.5 * angle) / angle
    return np.array((math.cos(0.5 * angle), k * x, k * y, k * z))


def q_mul_wxyz(a, b) -> np.ndarray:
    """Hamilton product a b of (w, x, y, z) quaternions: the rotation ``b`` then ``a`` (as
    ``Rotation a * b``), w >= 0."""
    aw, ax, ay, az = (float(v) for v in a)
    bw, bx, by, bz = (float(v) for v in b)
    q = (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
         aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)
    return np.array(q if q[0] >= 0.0 else tuple(-v for v in q))


def rotvec_between_q(a, b) -> np.ndarray:
    """The rotation vector (rad) of conj(a) b for unit (w, x, y, z) quaternions: how far ``b``
    is turned from ``a``, in ``a``'s frame; equals (Rotation a).inv() * (Rotation b) as a rotvec."""
    aw, ax, ay, az = (float(v) for v in a)
    bw, bx, by, bz = (float(v) for v in b)
    w = aw * bw + ax * bx + ay * by + az * bz
    x = aw * bx - ax * bw - ay * bz + az * by
    y = aw * by + ax * bz - ay * bw - az * bx
    z = aw * bz - ax * by + ay * bx - az * bw
    if w < 0.0:                                   # the shorter way round
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(s, w)
    k = 2.0 + angle * angle / 12.0 if angle < 1e-3 else angle / s   # angle / sin(angle/2), its series near 0
    return np.array((k * x, k * y, k * z))


def rotvecs_between_q(a, qs) -> np.ndarray:
    """:func:`rotvec_between_q` for many: ``a`` (4,), ``qs`` (N, 4) unit (w, x, y, z) -> (N, 3),
    each the rotation vector of conj(a) q_i, the short way round (vectorised; for one pair the
    float form above is some twenty times faster)."""
    qs = np.asarray(qs, dtype=float)
    w0, v0 = float(a[0]), -np.asarray(a[1:], dtype=float)
    w, v = qs[:, 0], qs[:, 1:]
    q = np.column_stack([w0 * w - v @ v0, w0 * v + w[:, None] * v0 + np.cross(np.broadcast_to(v0, v.shape), v)])
    q = np.where(q[:, :1] < 0.0, -q, q)
    s = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 0])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 2.0)
    return q[:, 1:] * scale[:, None]


def so3_log_matrix(r: np.ndarray) -> np.ndarray:
    """vee(log R) for a 3x3 rotation matrix; equals Rotation.from_matrix(r).as_rotvec()."""
    cos_angle = max(-1.0, min(1.0, 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)))
    angle = math.acos(cos_angle)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-6:
        return 0.5 * w
    if math.pi - angle < 1e-3:   # near pi the skew part vanishes: use the symmetric part
        return Rotation.from_matrix(r).as_rotvec()
    return w * (angle / (2.0 * math.sin(angle)))
