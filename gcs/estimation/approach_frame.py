"""The approach frame: the lab's NED turned about its down axis by the pad's heading. Pure.

A pad may face any way; the landing problem does not care which: gravity is along down, and
nothing in the sequencer, the guidance, the cascade or the flare planner depends on where
north is. So the ground station's core works in one frame whose x axis points along the
approach (the heading of a vehicle sitting on the pad, the mission's ``pad.yaw_deg``), y to
its right and z down: a north-east-down frame in every respect but that its "north" is the
approach. The core's ``_ned`` identifiers are in it; for a pad heading 0 (the paper's: the
approach flies north) it *is* the lab's NED.

Only the ground station's edges cross between the frames (docs/architecture.md, "The approach
frame"): the mission file's lab positions when the configuration is built
(gcs.app.config, gcs.mission.missionfile's checks), each mocap pose as it arrives, and the
attitude target and the poses forwarded to the autopilot as they leave (gcs.app.runner); the
post-flight judge turns the SITL's true track in (gcs.app.judge). The frame is fixed for a
flight from the mission's surveyed heading; the measured pad's heading must agree with it
within the survey tolerance (gcs.mission.checks.measured_pad_problem).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import heading_from_ned, q_mul_wxyz, wrap_pi


@dataclass(frozen=True, slots=True)
class ApproachFrame:
    """The approach frame of heading ``yaw_rad`` (the approach's direction, from north,
    positive towards east): ``p_app = Rz(yaw)^T p_ned``."""
    yaw_rad: float = 0.0

    @property
    def identity(self) -> bool:
        return self.yaw_rad == 0.0

    def vec_in(self, v_ned) -> np.ndarray:
        """A lab NED vector (a position about the origin, a velocity) in the approach frame: its
        horizontal part in the heading frame of the approach (contract.frames.heading_from_ned)."""
        if self.identity:
            return np.asarray(v_ned, dtype=float)
        return np.array((*heading_from_ned(v_ned, self.yaw_rad), float(v_ned[2])))

    def vec_out(self, v_app) -> np.ndarray:
        """An approach-frame vector back in the lab's NED."""
        if self.identity:
            return np.asarray(v_app, dtype=float)
        return np.array((*heading_from_ned(v_app, -self.yaw_rad), float(v_app[2])))

    def q_in(self, q_wxyz_ned) -> np.ndarray:
        """An attitude R_ned_from_frd as R_app_from_frd: Rz(-yaw) R, (w, x, y, z)."""
        if self.identity:
            return np.asarray(q_wxyz_ned, dtype=float)
        h = -0.5 * self.yaw_rad
        return q_mul_wxyz((math.cos(h), 0.0, 0.0, math.sin(h)), q_wxyz_ned)

    def q_out(self, q_wxyz_app) -> np.ndarray:
        """An approach-frame attitude back as R_ned_from_frd: Rz(yaw) R, (w, x, y, z)."""
        if self.identity:
            return np.asarray(q_wxyz_app, dtype=float)
        h = 0.5 * self.yaw_rad
        return q_mul_wxyz((math.cos(h), 0.0, 0.0, math.sin(h)), q_wxyz_app)

    def yaw_in(self, yaw_ned_rad: float) -> float:
        return wrap_pi(yaw_ned_rad - self.yaw_rad)

    def yaw_out(self, yaw_app_rad: float) -> float:
        return wrap_pi(yaw_app_rad + self.yaw_rad)

    def sample_in(self, s):
        """A mocap pose (gcs.estimation.estimator.PoseSample, lab NED) in the approach frame.
        Garbage stays garbage: a pose the estimator would refuse is passed on unturned."""
        if self.identity:
            return s
        try:
            return replace(s, pos_ned_m=self.vec_in(s.pos_ned_m), q_wxyz=self.q_in(s.q_wxyz))
        except (TypeError, ValueError):
            return s

    def estimate_out(self, est):
        """A state estimate (gcs.estimation.estimator.Estimate) back in the lab's NED: what is
        forwarded to the autopilot's estimator (its sample history is not carried)."""
        if self.identity or est is None:
            return est
        r, p, y = est.euler
        if est.q_wxyz is not None:      # the attitude turned as its quaternion; the SciPy rotation when asked
            turned = {"rotation": None, "q_wxyz": self.q_out(est.q_wxyz)}
        else:
            turned = {"rotation": Rotation.from_euler("z", self.yaw_rad) * est.rot, "q_wxyz": None}
        return replace(est, pos_ned_m=self.vec_out(est.pos_ned_m), vel_ned_m_s=self.vec_out(est.vel_ned_m_s),
                       history=(), euler_rad=(r, p, self.yaw_out(y)), dcm_ned_from_frd=None, **turned)
