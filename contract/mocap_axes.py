"""Each mocap system's lab axes, and the one conversion between a lab frame and NED/FRD.

Both ends agree on it: the ground station converts what a lab system (or the SITL serving one
of its protocols) reports into the project's frames (``to_ned``), and the SITL turns its NED
truth into the lab's axes before serving it (``from_ned``).

A lab frame is an axis convention (``AXES``), an origin and a heading:

* ``origin_ned_m``: where the lab's origin is, in the mission's NED, m;
* ``heading_rad``: how far the lab's axes are turned, clockwise seen from above, from their
  convention's nominal alignment below (``z_up``, ``y_up``, ``ned``: x north; ``enu``: x east).

A rigid body's axes follow its system's convention: the body frame the system reports a
rotation of (``BODY``), defined on the airframe as the lab's axes are on the floor.

Conventions (``AXES``: the lab's x, y, z axes as columns, in NED at heading 0; ``BODY``: the
body's x, y, z axes as columns, in FRD):

====== ====================================== ======================== =========================
name   lab axes at heading 0                  body axes                systems
====== ====================================== ======================== =========================
z_up   x north, y west, z up                  x forward, y left, z up  Vicon, Qualisys, OptiTrack
                                              (FLU)                    streaming Z-up, VRPN
y_up   x north, y up, z east                  x forward, y up, z right OptiTrack (Motive's Y-up
                                                                       default)
enu    x east, y north, z up                  x forward, y left, z up  ROS-style ENU bridges
ned    x north, y east, z down                FRD                      MAVLink bridges
====== ====================================== ======================== =========================
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import q_mul_wxyz, q_wxyz_from_rotation, rotation_from_q_wxyz

# columns: the lab's x, y, z axes in NED (lab forward = north)
AXES: dict[str, np.ndarray] = {
    "z_up": np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]),
    "y_up": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "enu": np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    "ned": np.eye(3),
}
_FLU = np.diag([1.0, -1.0, -1.0])
BODY: dict[str, np.ndarray] = {"z_up": _FLU, "y_up": AXES["y_up"], "enu": _FLU, "ned": np.eye(3)}

# the axes each system streams in by default (``axes: auto`` in a mission's ``mocap_lab``)
SYSTEM_AXES: dict[str, str] = {
    "vicon": "z_up",
    "qualisys": "z_up",
    "optitrack": "y_up",
    "vrpn": "z_up",
    "mock": "z_up",
    "mavlink-udp": "ned",
}


def _q_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


@dataclass(frozen=True, slots=True)
class LabFrame:
    axes: str = "z_up"
    origin_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    heading_rad: float = 0.0
    # derived once (quaternion arithmetic per pose: a SciPy rotation costs ~0.1 ms a call)
    m_ned_from_lab: np.ndarray = field(init=False, repr=False, compare=False)
    q_ned_from_lab: np.ndarray = field(init=False, repr=False, compare=False)
    q_body_from_frd: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.axes not in AXES:
            raise ValueError(f"unknown mocap axes {self.axes!r} (one of {', '.join(AXES)})")
        r = Rotation.from_euler("z", self.heading_rad) * Rotation.from_matrix(AXES[self.axes])
        object.__setattr__(self, "m_ned_from_lab", r.as_matrix())
        object.__setattr__(self, "q_ned_from_lab", q_wxyz_from_rotation(r))
        object.__setattr__(self, "q_body_from_frd", q_wxyz_from_rotation(Rotation.from_matrix(BODY[self.axes]).inv()))

    @property
    def r_ned_from_lab(self) -> Rotation:
        """The lab's axes in NED: the heading about NED's z (down: clockwise seen from above)
        after the convention's fixed axis change."""
        return rotation_from_q_wxyz(self.q_ned_from_lab)


def lab_frame(axes: str, origin_ned_m=(0.0, 0.0, 0.0), heading_deg: float = 0.0) -> LabFrame:
    return LabFrame(axes, np.asarray(origin_ned_m, dtype=float), math.radians(heading_deg))


def to_ned(lab: LabFrame, pos_lab_m, q_lab_wxyz) -> tuple[np.ndarray, np.ndarray]:
    """A pose as the lab reports it (position in the lab's axes, m; the body's attitude,
    R_lab_from_body as a (w, x, y, z) quaternion) -> (pos_ned_m, q_wxyz R_ned_from_frd, w >= 0):
    R_ned_from_frd = R_ned_from_lab R_lab_from_body R_body_from_frd."""
    pos = lab.origin_ned_m + lab.m_ned_from_lab @ np.asarray(pos_lab_m, dtype=float)
    q = q_mul_wxyz(q_mul_wxyz(lab.q_ned_from_lab, np.asarray(q_lab_wxyz, dtype=float)), lab.q_body_from_frd)
    q = q / math.sqrt(float(q @ q))
    return pos, (q if q[0] >= 0.0 else -q)


def from_ned(lab: LabFrame, pos_ned_m, q_wxyz) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of ``to_ned``: NED truth -> (position in the lab's axes, m; R_lab_from_body
    as a (w, x, y, z) quaternion)."""
    pos = lab.m_ned_from_lab.T @ (np.asarray(pos_ned_m, dtype=float) - lab.origin_ned_m)
    q = q_mul_wxyz(q_mul_wxyz(_q_conj(lab.q_ned_from_lab), np.asarray(q_wxyz, dtype=float)),
                   _q_conj(lab.q_body_from_frd))
    return pos, q
