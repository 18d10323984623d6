"""Mocap poses -> state estimate (position, velocity, attitude, body rates; NED/FRD, SI). Pure.

Velocity and angular rate are finite differences over the samples' own capture timestamps,
smoothed by a first-order filter (``tau_s``): quick, for the control cascade, and noisy (at
2 mm or 0.3 deg of mocap noise, 0.2 m/s and 1 rad/s while the vehicle is still). The decisions
that ask "is it still?" (bond, landed, down) read instead the windowed least-squares fit of
gcs.estimation.motion over the accepted samples the estimate keeps (``history``, the last
``history_s``). A sample that is not newer than the last one (repeated or out-of-order
timestamp) or implies a physically impossible jump is rejected and counted, never fed to the
controller.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import (GRAVITY_M_S2, dcm_from_q_wxyz, euler_from_q_wxyz, euler_from_rotation, q_mul_wxyz, q_wxyz_from_rotation, q_wxyz_from_rotvec,
                            rotation_from_q_wxyz, rotvec_between_q)


@dataclass(frozen=True, slots=True)
class PoseSample:
    """One rigid-body pose from a mocap source. ``t_s`` is the capture time in the source's clock."""
    body: str
    t_s: float
    pos_ned_m: np.ndarray
    q_wxyz: np.ndarray
    t_rx_s: float = 0.0     # when the ground station received it, in the ground station's clock


@dataclass(frozen=True, slots=True)
class Estimate:
    t_s: float                  # capture time of the latest accepted sample
    t_rx_s: float               # ground-station time it arrived
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    # R_ned_from_frd (``rot``); None: made from ``q_wxyz`` when first asked (estimate_step: a
    # SciPy rotation's construction was half the estimator's cost, and most ticks never ask)
    rotation: Rotation | None
    omega_frd_rad_s: np.ndarray
    n_samples: int = 1
    rejected: int = 0
    # the accepted samples of the last EstimatorConfig.history_s, oldest first: ((t_s, pos_ned_m,
    # q_wxyz), ...), in the capture clock; restarted after a gap (gcs.estimation.motion fits them)
    history: tuple = ()
    # (roll, pitch, yaw) of ``rot`` when computed with it (estimate_step: from the quaternion, in
    # floats); None: taken from ``rot`` when asked. Whoever replaces ``rot`` must reset it.
    euler_rad: tuple[float, float, float] | None = None
    # ``rot`` as its 3x3 matrix when computed with it (estimate_step: from the quaternion, in
    # floats, as ``rot.as_matrix()`` to the last bit or two); None: from ``rot`` when asked.
    # Shared by every reader of the tick, not to be written (not flagged read-only: numba
    # compiles a read-only array as another type, which the kernels' warm-ups would then have
    # to cover too). Whoever replaces ``rotation`` must reset it, ``euler_rad`` and ``q_wxyz``.
    dcm_ned_from_frd: np.ndarray | None = None
    q_wxyz: np.ndarray | None = None         # the unit quaternion ``rot`` is made from, if any

    @property
    def rot(self) -> Rotation:
        """R_ned_from_frd as a SciPy rotation (made once, when first asked)."""
        r = self.rotation
        if r is None:
            r = rotation_from_q_wxyz(self.q_wxyz)
            object.__setattr__(self, "rotation", r)      # a memo: the estimate does not change
        return r

    @property
    def euler(self) -> tuple[float, float, float]:
        return self.euler_rad if self.euler_rad is not None else euler_from_rotation(self.rot)

    @property
    def dcm(self) -> np.ndarray:
        """R_ned_from_frd, 3x3."""
        return self.dcm_ned_from_frd if self.dcm_ned_from_frd is not None else self.rot.as_matrix()

    def age_s(self, now_s: float) -> float:
        return now_s - self.t_rx_s


def coasted(est: Estimate | None, now_s: float, after_s: float, level_flight: bool = False) -> Estimate | None:
    """The estimate dead-reckoned to ``now_s`` once no pose has arrived for ``after_s``:
    position advanced by the velocity, attitude by the body rates, over the pose's age. Its
    timestamps stay the last pose's, so its age still says how long mocap has been silent
    (a lab's tracker drops out for 50 to 200 ms now and then: docs/worlds.md).

    ``level_flight``: the vehicle flies free, its thrust holding its weight (the hover and the
    approach, where the cascade holds the altitude or the glide's steady descent): the velocity
    is advanced too, by the acceleration the attitude then implies, g (e_z - z_body /
    z_body_down), horizontal (pitched 20 deg nose down: 3.6 m/s^2 forward). Nowhere else: a
    vehicle resting on the pad or the floor, held by its contact, or flaring with a thrust that
    is not the weight's, would be sent off at up to 17 m/s^2 by the same rule."""
    if est is None:
        return None
    age = est.age_s(now_s)
    if not age > after_s:
        return est
    accel = np.zeros(3)
    if level_flight:
        q = est.history[-1][2] if est.history else q_wxyz_from_rotation(est.rot)
        z_body = dcm_from_q_wxyz(q)[:, 2]
        k = GRAVITY_M_S2 / max(float(z_body[2]), 0.5)      # thrust per mass holding the weight, tilt <= 60 deg
        accel = np.array((-k * float(z_body[0]), -k * float(z_body[1]), 0.0))
    return replace(est, pos_ned_m=est.pos_ned_m + est.vel_ned_m_s * age + 0.5 * age * age * accel,
                   vel_ned_m_s=est.vel_ned_m_s + accel * age,
                   rotation=est.rot * Rotation.from_rotvec(est.omega_frd_rad_s * age), euler_rad=None,
                   dcm_ned_from_frd=None, q_wxyz=None)


RESTART_GAP_S = 0.5    # a capture gap this long restarts the estimate: rates zeroed, history cleared


@dataclass(frozen=True, slots=True)
class EstimatorConfig:
    tau_s: float = 0.025
    max_speed_m_s: float = 15.0      # faster than this between two samples is a glitch
    max_rate_rad_s: float = 20.0
    history_s: float = 0.35          # samples kept for the motion fit (its window is 0.3 s)


def estimate_step(est: Estimate | None, s: PoseSample, cfg: EstimatorConfig = EstimatorConfig()) -> Estimate:
    if not _valid(s):
        return est if est is None else replace(est, rejected=est.rejected + 1)
    q = np.asarray(s.q_wxyz, dtype=float)
    pos = np.asarray(s.pos_ned_m, dtype=float)
    q = q / math.sqrt(float(q @ q))
    if est is None:
        return Estimate(s.t_s, s.t_rx_s, pos, np.zeros(3), None, np.zeros(3), history=((s.t_s, pos, q),),
                        euler_rad=euler_from_q_wxyz(q), dcm_ned_from_frd=dcm_from_q_wxyz(q), q_wxyz=q)
    dt = s.t_s - est.t_s
    if dt <= 1e-6:
        return replace(est, rejected=est.rejected + 1)
    vel_raw = (pos - est.pos_ned_m) / dt
    # the last accepted sample's quaternion is the estimate's attitude (quaternion arithmetic:
    # two SciPy rotations per sample cost more than the rest of the estimator)
    q_prev = est.history[-1][2] if est.history else q_wxyz_from_rotation(est.rot)
    omega_raw = rotvec_between_q(q_prev, q) / dt
    if dt < RESTART_GAP_S and (math.sqrt(float(vel_raw @ vel_raw)) > cfg.max_speed_m_s
                     or math.sqrt(float(omega_raw @ omega_raw)) > cfg.max_rate_rad_s):
        return replace(est, rejected=est.rejected + 1)
    if dt >= RESTART_GAP_S:   # after a long gap the old state says nothing about rates
        vel_raw, omega_raw = np.zeros(3), np.zeros(3)
        a = 1.0
        history = ((s.t_s, pos, q),)
    else:
        a = 1.0 - math.exp(-dt / cfg.tau_s)
        old, first = est.history, 0                     # oldest first: drop from the front
        while first < len(old) and s.t_s - old[first][0] > cfg.history_s:
            first += 1
        history = old[first:] + ((s.t_s, pos, q),)
    vel = est.vel_ned_m_s + a * (vel_raw - est.vel_ned_m_s)
    omega = est.omega_frd_rad_s + a * (omega_raw - est.omega_frd_rad_s)
    return Estimate(s.t_s, s.t_rx_s, pos, vel, None, omega, est.n_samples + 1, est.rejected, history,
                    euler_from_q_wxyz(q), dcm_from_q_wxyz(q), q)


@dataclass(frozen=True, slots=True)
class PadEstimate:
    """Running mean of the pad's measured pose (the pad does not move). Its attitude is a unit
    (w, x, y, z) quaternion, R_ned_from_frd of a vehicle sitting on the pad heading along it;
    the per-tick views (``dcm``, ``normal_ned``, ``pitch_rad``) are float arithmetic on it."""
    center_ned_m: np.ndarray
    q_wxyz: np.ndarray
    n: int
    t_rx_s: float
    rejected: int = 0        # samples refused: not finite, not a unit quaternion, or an outlier
    outliers_in_a_row: int = 0
    moves: int = 0           # times a consistent new pose replaced the mean (the pad was moved)

    @property
    def rot(self) -> Rotation:
        return rotation_from_q_wxyz(self.q_wxyz)

    # the per-tick views, made once with the estimate (a pad estimate is read several times a tick)
    dcm: np.ndarray = field(init=False, repr=False, compare=False)          # R_ned_from_frd, 3x3, not to be written
    pitch_rad: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "dcm", dcm_from_q_wxyz(self.q_wxyz))
        object.__setattr__(self, "pitch_rad", euler_from_q_wxyz(self.q_wxyz)[1])

    @property
    def heading_rad(self) -> float:
        """The pad's heading (the approach's: the way a vehicle sitting on it faces), from north.
        Not the Euler yaw, which is undefined for a vertical pad: the heading of the body x axis
        plus the body z axis, whose horizontal part has length cos(pitch) + sin(pitch) >= 1
        for pitch 0..90 deg."""
        r = self.dcm
        return math.atan2(float(r[1, 0] + r[1, 2]), float(r[0, 0] + r[0, 2]))

    @property
    def normal_ned(self) -> np.ndarray:
        """Outward surface normal: minus the body z axis of a vehicle sitting on it."""
        return -self.dcm[:, 2]


@dataclass(frozen=True, slots=True)
class PadConfig:
    window: int = 200                # samples averaged
    outlier_m: float = 0.05          # farther than this from the mean (once it has settle_n samples) ...
    outlier_rad: float = math.radians(3.0)   # ... or turned more than this: an outlier
    settle_n: int = 10
    moved_after: int = 20            # this many outliers in a row, agreeing with each other: the pad moved


def _valid(s: PoseSample) -> bool:
    """Three finite position coordinates and four finite quaternion components of norm 1 +- 0.01."""
    try:
        qw, qx, qy, qz = (float(v) for v in s.q_wxyz)
        px, py, pz = (float(v) for v in s.pos_ned_m)
    except (TypeError, ValueError):
        return False
    finite = math.isfinite
    return (finite(px) and finite(py) and finite(pz) and finite(qw) and finite(qx) and finite(qy) and finite(qz)
            and abs(math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz) - 1.0) <= 0.01)


def pad_step(pad: PadEstimate | None, s: PoseSample, cfg: PadConfig = PadConfig()) -> PadEstimate | None:
    """Fold one pad sample into the running mean. Like helicopter poses, a sample that is not
    finite, not a unit quaternion, or far from the settled mean (a mocap glitch, a swapped
    marker) is refused and counted, never averaged in; a pad that really moved shows as a run
    of outliers that agree with each other, and the mean restarts from them."""
    if not _valid(s):
        return pad if pad is None else replace(pad, rejected=pad.rejected + 1)
    pos = np.asarray(s.pos_ned_m, dtype=float)
    q = np.asarray(s.q_wxyz, dtype=float)
    q = q / math.sqrt(float(q @ q))
    if pad is None:
        return PadEstimate(pos, q, 1, s.t_rx_s)
    d = pos - pad.center_ned_m
    off_m = math.sqrt(float(d @ d))
    q_mean = pad.q_wxyz
    turn = rotvec_between_q(q_mean, q)          # the sample's attitude from the mean's
    off_rad = math.sqrt(float(turn @ turn))
    if pad.n >= cfg.settle_n and (off_m > cfg.outlier_m or off_rad > cfg.outlier_rad):
        if pad.outliers_in_a_row + 1 >= cfg.moved_after:
            return PadEstimate(pos, q, 1, s.t_rx_s, pad.rejected, 0, pad.moves + 1)
        return replace(pad, rejected=pad.rejected + 1, outliers_in_a_row=pad.outliers_in_a_row + 1)
    n = min(pad.n + 1, cfg.window)
    w = 1.0 / n
    center = pad.center_ned_m + w * d
    q_new = q_mul_wxyz(q_mean, q_wxyz_from_rotvec(w * turn))
    return PadEstimate(center, q_new / math.sqrt(float(q_new @ q_new)), n, s.t_rx_s, pad.rejected, 0, pad.moves)
