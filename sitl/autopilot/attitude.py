"""The emulated autopilot's attitude controller: ArduPilot's input shaping and the inner law.

ArduPilot does not fly the commanded attitude directly. ``AC_AttitudeControl::input_quaternion``
(libraries/AC_AttitudeControl/AC_AttitudeControl.cpp, mid-2025 form, the one modelled here) keeps
an *attitude target* R_t and its angular velocity w_t and, every control step,

1. ``update_attitude_target``: R_t <- R_t Exp(w_t dt);
2. takes the error e = vee(log(R_t^T R_cmd)) (the target-frame axis-angle of
   ``_attitude_target.inverse() * attitude_desired_quat``);
3. per axis, ``input_shaping_angle(e, ATC_INPUT_TC, ATC_ACCEL_x_MAX, w_t, 0, ATC_RATE_x_MAX, dt)``:
   w_des = sqrt_controller(e, 1/TC, a, dt) (libraries/AP_Math/control.cpp), clipped to the rate
   limit when it is positive, then w_t <- clip(w_des, w_t - a dt, w_t + a dt)
   (``input_shaping_ang_vel`` with no rate time constant);
4. with ``ATC_RATE_FF_ENAB`` 0 the target *is* the command and w_t = 0.

``attitude_controller_run_quat`` then asks the rate loop for the angle correction of the body
towards R_t plus the target's angular velocity rotated into the body frame (the feedforward).
The emulator has no rate loop of its own: cyclic drives the flapping directly (the paper's
law). Its inner law is the paper's proportional law on the error to the *shaped* target, plus
that feedforward through the rate controller's FF gain (ArduPilot heli's ``ATC_RAT_x_FF``,
cyclic per rad/s, ``AC_AttitudeControl_Heli`` rate PIDs): see :func:`track`.

Everything here is pure and allocation-light: the emulator runs it every 400 Hz loop. Plain
floats and 3x3 NumPy matrices; no SciPy on the normal path.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from contract.frames import so3_log_matrix
from contract.shaping import input_shaping_angle

# ArduPilot firmware defaults (AC_AttitudeControl.cpp / .h, Copter): ATC_INPUT_TC 0.15 s
# (AC_ATTITUDE_CONTROL_INPUT_TC_DEFAULT), ATC_ACCEL_R_MAX / P_MAX 110000 cdeg/s^2
# (AC_ATTITUDE_CONTROL_ACCEL_RP_MAX_DEFAULT_CDSS), ATC_ACCEL_Y_MAX 27000 cdeg/s^2,
# ATC_RATE_R/P/Y_MAX 0 (unlimited), ATC_RATE_FF_ENAB 1.
INPUT_TC_DEFAULT_S = 0.15
ACCEL_RP_MAX_DEFAULT_CDSS = 110000.0
ACCEL_Y_MAX_DEFAULT_CDSS = 27000.0
_CD = math.pi / 18000.0          # radians per centidegree


@dataclass(frozen=True, slots=True)
class AttitudeGains:
    """Proportional cyclic/rudder gains per radian of attitude error (paper's k_phi, k_theta, k_psi),
    and the rate feedforward in cyclic per rad/s of target angular velocity (roll, pitch, yaw)."""
    k_roll: float = 3.0
    # Tuned for the default airframe's servos and bar (docs/autopilot.md, "Attitude gains"):
    # 3.0, the first round's value, limit-cycles at +-10 deg in hover once the servo delay
    # passes about 30 ms; 2.0 hovers within 0.2 deg up to 80 ms (the lab draws 20 to 50 ms).
    k_pitch: float = 2.0
    k_yaw: float = 1.5
    ff_roll: float = 0.0
    ff_pitch: float = 0.0
    ff_yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class Shaping:
    """The ATC_* shaping parameters in SI: per axis (roll, pitch, yaw), 0 = no limit."""
    input_tc_s: float = INPUT_TC_DEFAULT_S
    accel_max_rad_s2: tuple[float, float, float] = (ACCEL_RP_MAX_DEFAULT_CDSS * _CD, ACCEL_RP_MAX_DEFAULT_CDSS * _CD,
                                                    ACCEL_Y_MAX_DEFAULT_CDSS * _CD)
    rate_max_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    enabled: bool = True         # ATC_RATE_FF_ENAB

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> Shaping:
        """From ArduPilot's parameters in their units: s, cdeg/s^2, deg/s."""
        return cls(float(p["ATC_INPUT_TC"]),
                   tuple(float(p[f"ATC_ACCEL_{a}_MAX"]) * _CD for a in "RPY"),
                   tuple(math.radians(float(p[f"ATC_RATE_{a}_MAX"])) for a in "RPY"),
                   int(p["ATC_RATE_FF_ENAB"]) != 0)


@dataclass(frozen=True, slots=True)
class Target:
    """The shaped attitude target: ``dcm`` R_ned_from_target, ``omega_rad_s`` its angular
    velocity in the target frame (ArduPilot's ``_attitude_target``, ``_ang_vel_target``)."""
    dcm: np.ndarray
    omega_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _exp_so3(wx: float, wy: float, wz: float) -> list[list[float]]:
    """Exp([w]x) by Rodrigues' formula, as nested lists (3x3 algebra in plain floats is
    several times cheaper than NumPy's per-call overhead at this size)."""
    th2 = wx * wx + wy * wy + wz * wz
    if th2 < 1e-16:
        return [[1.0, -wz, wy], [wz, 1.0, -wx], [-wy, wx, 1.0]]
    th = math.sqrt(th2)
    a = math.sin(th) / th
    b = (1.0 - math.cos(th)) / th2
    return [[1.0 - b * (wy * wy + wz * wz), b * wx * wy - a * wz, b * wx * wz + a * wy],
            [b * wx * wy + a * wz, 1.0 - b * (wx * wx + wz * wz), b * wy * wz - a * wx],
            [b * wx * wz - a * wy, b * wy * wz + a * wx, 1.0 - b * (wx * wx + wy * wy)]]


def _mul(a, b) -> list[list[float]]:
    """a b for 3x3 nested lists."""
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3)] for i in range(3)]


def _mul_tn(a, b) -> list[list[float]]:
    """a^T b for 3x3 nested lists."""
    return [[a[0][i] * b[0][j] + a[1][i] * b[1][j] + a[2][i] * b[2][j] for j in range(3)] for i in range(3)]


def _log_vee(r) -> tuple[float, float, float]:
    """vee(log R) for a 3x3 nested list; contract.frames.so3_log_matrix in plain floats (which
    it falls back to near pi, where the skew part vanishes)."""
    c = max(-1.0, min(1.0, 0.5 * (r[0][0] + r[1][1] + r[2][2] - 1.0)))
    angle = math.acos(c)
    wx, wy, wz = r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]
    if angle < 1e-6:
        return 0.5 * wx, 0.5 * wy, 0.5 * wz
    if math.pi - angle < 1e-3:
        e = so3_log_matrix(np.array(r))
        return float(e[0]), float(e[1]), float(e[2])
    k = angle / (2.0 * math.sin(angle))
    return wx * k, wy * k, wz * k


def shape(target: Target, dcm_cmd: np.ndarray, s: Shaping, dt_s: float) -> Target:
    """One step of ``AC_AttitudeControl::input_quaternion``: the target advanced by its angular
    velocity, then the angular velocity reshaped towards the command, per axis. With shaping off
    (``ATC_RATE_FF_ENAB`` 0) the target jumps to the command with zero angular velocity."""
    if not s.enabled:
        return Target(dcm_cmd)
    wx, wy, wz = target.omega_rad_s
    if wx or wy or wz:
        rt = _mul(target.dcm.tolist(), _exp_so3(wx * dt_s, wy * dt_s, wz * dt_s))
        dcm = np.array(rt)
    else:
        rt, dcm = target.dcm.tolist(), target.dcm
    e = _log_vee(_mul_tn(rt, dcm_cmd.tolist()))
    tc, acc, rmax = s.input_tc_s, s.accel_max_rad_s2, s.rate_max_rad_s
    omega = (input_shaping_angle(e[0], tc, acc[0], wx, rmax[0], dt_s),
             input_shaping_angle(e[1], tc, acc[1], wy, rmax[1], dt_s),
             input_shaping_angle(e[2], tc, acc[2], wz, rmax[2], dt_s))
    return Target(dcm, omega)


def attitude_law(dcm_cmd: np.ndarray, dcm: np.ndarray, g: AttitudeGains) -> tuple[float, float, float]:
    """Paper eq. for delta_roll/pitch/rud with the sign corrected.

    ``eps = vee(log(R_cmd^T R))`` is how far the body is rotated past the command, in body
    axes; driving R towards R_cmd needs cyclic *against* it, so ``delta = -k eps``. The
    paper prints ``+k eps``, which is positive feedback. Damping comes from the rotor
    (Bell-Hillier bar) and the yaw gyro, as in the paper.
    """
    eps = so3_log_matrix(dcm_cmd.T @ dcm)
    clip = lambda v: max(-1.0, min(1.0, v))  # noqa: E731
    return clip(-g.k_roll * eps[0]), clip(-g.k_pitch * eps[1]), clip(-g.k_yaw * eps[2])


def track(target: Target, dcm: np.ndarray, g: AttitudeGains) -> tuple[float, float, float]:
    """The inner law on the shaped target: the paper's ``-k eps`` towards R_t plus the rate
    feedforward ``ff (R^T R_t) w_t``, as ``attitude_controller_run_quat`` adds the target's
    angular velocity, rotated into the body frame, to the angle correction before the rate
    loop (whose FF gain turns a rate into cyclic). With w_t = 0 this is :func:`attitude_law`."""
    wx, wy, wz = target.omega_rad_s
    if not (wx or wy or wz):
        return attitude_law(target.dcm, dcm, g)
    r_bt = _mul_tn(dcm.tolist(), target.dcm.tolist())          # R^T R_t
    ex, ey, ez = _log_vee(r_bt)
    eps = (-ex, -ey, -ez)                                       # vee(log(R_t^T R)) = -vee(log(R^T R_t))
    fx = r_bt[0][0] * wx + r_bt[0][1] * wy + r_bt[0][2] * wz
    fy = r_bt[1][0] * wx + r_bt[1][1] * wy + r_bt[1][2] * wz
    fz = r_bt[2][0] * wx + r_bt[2][1] * wy + r_bt[2][2] * wz
    clip = lambda v: max(-1.0, min(1.0, v))  # noqa: E731
    return (clip(-g.k_roll * eps[0] + g.ff_roll * fx), clip(-g.k_pitch * eps[1] + g.ff_pitch * fy),
            clip(-g.k_yaw * eps[2] + g.ff_yaw * fz))
