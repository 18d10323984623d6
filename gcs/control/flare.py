"""Closed-loop flare: plan the pitch-up and collective from where the vehicle and pad actually are.

The paper flew the flare open loop (fixed x_switch, fixed pitch step) and blames the aborts
on it. Here, every control tick, a small shooting planner predicts the flare in the pad's
vertical plane from the current estimate and the *measured* pad pose:

* the pitch command follows the paper's first-order filter towards the pad pitch, and the
  vehicle's pitch follows the command through the onboard proportional loop (a rate demand
  ``k (theta_c - theta)``, saturated) and the rotor's first-order rate lag;
* the rotor thrust acts along the body -z axis; gravity and a linear drag act on the CG;
* a thrust law is chosen, from a grid, for the rest of the flare: constant thrusts, and
  "tangential-null" laws T = kappa m g sin(a) / sin(a - theta) that cancel gravity's pull
  down the slope while the disc is still tilted back from the pad.

Each candidate is integrated until the CG crosses the *touchdown plane* (the pad surface
lifted by the skid depth along its normal, gcs.estimation.pad_frame). The chosen thrust
minimises a cost on the contact point's offset from the pad centre and on the contact
speeds. During the approach the same prediction decides the switch
(gcs/mission/sequencer.py): FLARE starts at the first tick at which a flare started *now* is
feasible (reaches the plane inside the plate, aligned within ``align_tol_rad``, normal speed
within [min, max], tangential speed under its limit), the predicted contact is within 0.15 m
of the pad centre, and the approach speed is reached.
Derivation and figures: docs/control.md, "Closed-loop flare".
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contract.frames import GRAVITY_M_S2
from gcs.estimation.pad_frame import touchdown_plane


@dataclass(frozen=True, slots=True)
class FlareModel:
    mass_kg: float
    thrust_max_n: float
    pitch_filter_tau_s: float          # the paper's theta_d low-pass (the mission's flare)
    # the vehicle's pitch response, from its vehicle file (attitude_response)
    attitude_gain_per_s: float         # rate demand per radian of attitude error
    rate_lag_s: float                  # lag between rate demand and body rate
    pitch_rate_max_rad_s: float        # rate authority
    drag_per_s: float
    dt_s: float = 0.01
    horizon_s: float = 1.6
    n_thrust: int = 33
    align_tol_rad: float = math.radians(8.0)
    min_normal_speed_m_s: float = 0.5
    max_normal_speed_m_s: float = 1.2
    target_normal_speed_m_s: float = 0.8   # firm enough to reach the pad despite model error
    max_tangential_speed_m_s: float = 0.8


@dataclass(frozen=True, slots=True)
class FlarePlan:
    feasible: bool           # reaches the plane aligned and inside the plate
    thrust_n: float
    t_contact_s: float       # inf if the plane is not reached within the horizon
    offset_m: float          # upslope offset of the contact point from the pad centre
    normal_speed_m_s: float
    tangential_speed_m_s: float
    pitch_error_rad: float


def plan_flare(pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray, pitch_rad: float, pitch_cmd_rad: float,
               pad_center_ned_m: np.ndarray, pad_pitch_rad: float, skid_depth_m: float,
               m: FlareModel, pitch_rate_rad_s: float = 0.0) -> FlarePlan:
    """Predict the flare for a grid of constant thrusts and return the best one (vectorised)."""
    a = pad_pitch_rad
    n = np.array([-math.sin(a), -math.cos(a)])      # (x, z) outward normal
    t_up = np.array([math.cos(a), -math.sin(a)])    # (x, z) upslope
    p0 = touchdown_plane(pad_center_ned_m, [n[0], 0.0, n[1]], skid_depth_m)
    rel = np.array([pos_ned_m[0] - p0[0], pos_ned_m[2] - p0[2]])
    # Candidate thrust laws: constant thrusts, and "tangential-null" laws that scale the
    # thrust cancelling gravity's downslope pull, T = kappa m g sin(a) / sin(a - theta).
    const = np.linspace(0.0, m.thrust_max_n, m.n_thrust)
    kappa = np.linspace(0.6, 1.6, m.n_thrust)
    k = 2 * m.n_thrust
    is_null = np.r_[np.zeros(m.n_thrust, bool), np.ones(m.n_thrust, bool)]
    level = np.r_[const, kappa]
    w_null = m.mass_kg * GRAVITY_M_S2 * math.sin(a)

    def thrust_of(theta):
        null = level * w_null / np.maximum(np.sin(a - theta), 0.05)
        return np.clip(np.where(is_null, null, level), 0.0, m.thrust_max_n)
    x = np.tile(rel, (k, 1))
    v = np.tile([vel_ned_m_s[0], vel_ned_m_s[2]], (k, 1)).astype(float)
    th = np.full(k, float(pitch_rad))
    q = np.full(k, float(pitch_rate_rad_s))
    thc = float(pitch_cmd_rad)
    done = np.zeros(k, bool)
    t_c = np.full(k, np.inf)
    x_c = np.zeros((k, 2))
    v_c = np.zeros((k, 2))
    th_c = np.zeros(k)
    af = math.exp(-m.dt_s / m.pitch_filter_tau_s)
    aq = 1.0 - math.exp(-m.dt_s / m.rate_lag_s)
    qmax = m.pitch_rate_max_rad_s
    steps = int(m.horizon_s / m.dt_s)
    h_prev = x @ n
    for i in range(steps):
        thc = a + (thc - a) * af
        q = q + aq * (np.clip(m.attitude_gain_per_s * (thc - th), -qmax, qmax) - q)
        th = th + q * m.dt_s
        thrust = thrust_of(th)
        acc = np.stack([-thrust / m.mass_kg * np.sin(th), GRAVITY_M_S2 - thrust / m.mass_kg * np.cos(th)], 1)
        acc -= m.drag_per_s * v
        v = v + acc * m.dt_s
        x = x + v * m.dt_s
        h = x @ n
        hit = (~done) & (h <= 0.0) & (h_prev > 0.0)
        if hit.any():
            t_c[hit] = (i + 1) * m.dt_s
            x_c[hit], v_c[hit], th_c[hit] = x[hit], v[hit], th[hit]
            done |= hit
        h_prev = h
        if done.all():
            break
    s = x_c @ t_up
    vn = -(v_c @ n)
    vt = np.abs(v_c @ t_up)
    err = np.abs(th_c - a)
    cost = np.where(done, (s / 0.1) ** 2 + (vt / 0.3) ** 2 + ((vn - m.target_normal_speed_m_s) / 0.25) ** 2
                    + (err / m.align_tol_rad) ** 2, 1e6 + np.abs(h_prev))
    j = int(np.argmin(cost))
    thrust_now = float(thrust_of(np.array([float(pitch_rad)]).repeat(k))[j])
    feasible = bool(done[j] and err[j] <= m.align_tol_rad and abs(s[j]) <= 0.35 and vt[j] <= m.max_tangential_speed_m_s
                    and m.min_normal_speed_m_s <= vn[j] <= m.max_normal_speed_m_s)
    return FlarePlan(feasible, thrust_now, float(t_c[j]), float(s[j]), float(vn[j]), float(vt[j]), float(err[j]))


def _brake_final_speed(u0: float, th0: float, q0: float, brake: float, hold_s: float, m: FlareModel) -> float:
    """Forward speed once the vehicle is level again after holding ``brake`` pitch for ``hold_s``."""
    g = GRAVITY_M_S2
    th, q, u, t = th0, q0, u0, 0.0
    aq = 1.0 - math.exp(-m.dt_s / m.rate_lag_s)
    qm = m.pitch_rate_max_rad_s
    while t < hold_s + 1.5:
        cmd = brake if t < hold_s else 0.0
        q += aq * (max(-qm, min(qm, m.attitude_gain_per_s * (cmd - th))) - q)
        th += q * m.dt_s
        u -= g * math.tan(max(-1.2, min(1.2, th))) * m.dt_s
        t += m.dt_s
        if t >= hold_s and abs(th) < math.radians(1.0) and abs(q) < 0.2:
            break
    return u


def brake_time_s(u0_m_s: float, pitch0_rad: float, pitch_rate0_rad_s: float, brake_pitch_rad: float,
                 m: FlareModel, max_s: float = 3.0, end_speed_m_s: float = -0.3) -> float:
    """How long to hold ``brake_pitch_rad`` (nose up, positive) so that the forward speed,
    starting at ``u0`` with the vehicle at ``pitch0``, is ``end_speed`` (slightly backwards,
    away from the pad: the safe side of the error) once the vehicle is level again:
    the same pitch response as the flare model (onboard P loop, rotor rate lag, rate limit),
    altitude held (forward acceleration -g tan(theta)), bisection on the hold time. Used when
    mocap is lost: dead reckoning, no feedback."""
    lo, hi = 0.0, max_s
    if _brake_final_speed(u0_m_s, pitch0_rad, pitch_rate0_rad_s, brake_pitch_rad, 0.0, m) <= end_speed_m_s:
        return 0.0
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        if _brake_final_speed(u0_m_s, pitch0_rad, pitch_rate0_rad_s, brake_pitch_rad, mid, m) > end_speed_m_s:
            lo = mid
        else:
            hi = mid
    return hi
