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

from contract.frames import q_wxyz_from_rotation, rotation_from_q_wxyz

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


@dataclass(frozen=True, slots=True)
class LabFrame:
    axes: str = "z_up"
    origin_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    heading_rad: float = 0.0

    def __post_init__(self):
        if self.axes not in AXES:
            raise ValueError(f"unknown mocap axes {self.axes!r} (one of {', '.join(AXES)})")

    @property
    def r_ned_from_lab(self) -> Rotation:
        """The lab's axes in NED: the heading about NED's z (down: clockwise seen from above)
        after the convention's fixed axis change."""
        return Rotation.from_euler("z", self.heading_rad) * Rotation.from_matrix(AXES[self.axes])

    @property
    def r_labbody_from_frd(self) -> Rotation:
        """The body's axes of the convention, from FRD."""
        return Rotation.from_matrix(BODY[self.axes]).inv()


def lab_frame(axes: str, origin_ned_m=(0.0, 0.0, 0.0), heading_deg: float = 0.0) -> LabFrame:
    return LabFrame(axes, np.asarray(origin_ned_m, dtype=float), math.radians(heading_deg))


def to_ned(lab: LabFrame, pos_lab_m, q_lab_wxyz) -> tuple[np.ndarray, np.ndarray]:
    """A pose as the lab reports it (position in the lab's axes, m; the body's attitude,
    R_lab_from_body as a (w, x, y, z) quaternion) -> (pos_ned_m, q_wxyz R_ned_from_frd)."""
    r = lab.r_ned_from_lab
    pos = lab.origin_ned_m + r.apply(np.asarray(pos_lab_m, dtype=float))
    rot = r * rotation_from_q_wxyz(q_lab_wxyz) * lab.r_labbody_from_frd
    return pos, q_wxyz_from_rotation(rot)


def from_ned(lab: LabFrame, pos_ned_m, q_wxyz) -> tuple[np.ndarray, Rotation]:
    """The inverse of ``to_ned``: NED truth -> (position in the lab's axes, m; R_lab_from_body)."""
    r_lab_from_ned = lab.r_ned_from_lab.inv()
    pos = r_lab_from_ned.apply(np.asarray(pos_ned_m, dtype=float) - lab.origin_ned_m)
    rot = r_lab_from_ned * rotation_from_q_wxyz(q_wxyz) * lab.r_labbody_from_frd.inv()
    return pos, rot
