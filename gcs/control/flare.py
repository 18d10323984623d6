"""Closed-loop flare: plan the pitch-up and collective from where the vehicle and pad actually are.

The paper flew the flare open loop (fixed x_switch, fixed pitch step) and blames the aborts
on it. Here, every control tick, a small shooting planner predicts the flare in the pad's
vertical plane from the current estimate and the *measured* pad pose:

* the pitch command follows the paper's first-order filter towards the pad pitch; the vehicle
  shapes it into an attitude target (ArduPilot's input shaping, ``FlareModel.shaping``,
  gcs/control/shaping.py) and its pitch follows that target through the onboard proportional
  loop with the target's rate fed forward (a rate demand ``k (theta_t - theta) + omega_t``,
  saturated) and the rotor's first-order rate lag; with shaping off, ``k (theta_c - theta)``;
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

from gcs.control.shaping import AttitudeShaping, shaped_rate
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
    # the vehicle's shaping of the attitude target (its ATC_* parameters); the default is
    # ArduPilot's, to be replaced by the values read off the vehicle (AttitudeShaping.from_params)
    shaping: AttitudeShaping = AttitudeShaping()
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


def pitch_path(pitch_rad: float, pitch_rate_rad_s: float, pitch_cmd_rad: float, pad_pitch_rad: float,
               m: FlareModel, steps: int, target_pitch_rad: float | None = None,
               target_rate_rad_s: float | None = None) -> list[float]:
    """The predicted pitch after each of ``steps`` steps of ``m.dt_s``: the ground station's
    command filter towards the pad pitch, the vehicle's shaping of it (``m.shaping``), and the
    inner loop on the shaped target through the rotor's rate lag (docs/control.md, "Shaped
    attitude response"). The pitch does not depend on the thrust, so one path serves every
    candidate. The shaped target starts at ``target_pitch_rad``/``target_rate_rad_s``, by
    default at the body's pitch and pitch rate (with the rate feedforward, a vehicle tracking a
    steady ramp has no lag to its target)."""
    a = pad_pitch_rad
    af = math.exp(-m.dt_s / m.pitch_filter_tau_s)
    aq = 1.0 - math.exp(-m.dt_s / m.rate_lag_s)
    th, q, thc = float(pitch_rad), float(pitch_rate_rad_s), float(pitch_cmd_rad)
    tt = th if target_pitch_rad is None else float(target_pitch_rad)
    wt = q if target_rate_rad_s is None else float(target_rate_rad_s)
    out = []
    for _ in range(steps):
        thc = a + (thc - a) * af
        th, q, tt, wt = _pitch_step(th, q, tt, wt, thc, m, aq)
        out.append(th)
    return out


def _pitch_step(th: float, q: float, tt: float, wt: float, cmd: float, m: FlareModel,
                aq: float) -> tuple[float, float, float, float]:
    """One ``m.dt_s`` step of the vehicle's pitch response to the command ``cmd``: pitch, pitch
    rate, shaped target and its rate."""
    dt, sh, k, qmax = m.dt_s, m.shaping, m.attitude_gain_per_s, m.pitch_rate_max_rad_s
    if sh.enabled:
        tt += wt * dt                             # update_attitude_target
        wt = shaped_rate(cmd - tt, wt, sh, dt)    # input_shaping_angle
        dem = k * (tt - th) + wt                  # angle correction + target-rate feedforward
    else:
        tt, wt = cmd, 0.0
        dem = k * (cmd - th)                      # the paper's law on the command
    q += aq * (max(-qmax, min(qmax, dem)) - q)
    return th + q * dt, q, tt, wt


def plan_flare(pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray, pitch_rad: float, pitch_cmd_rad: float,
               pad_center_ned_m: np.ndarray, pad_pitch_rad: float, skid_depth_m: float,
               m: FlareModel, pitch_rate_rad_s: float = 0.0) -> FlarePlan:
    """Predict the flare for a grid of thrust laws and return the best one.

    The pitch path is computed once (:func:`pitch_path`); the translation of all candidates
    over the whole horizon at once: with r = 1 - drag dt the semi-implicit Euler steps
    v_{i+1} = r v_i + f_i dt, x_{i+1} = x_i + v_{i+1} dt are a first-order recursion over
    all candidates at once and a cumulative sum; contact is the first step at which the height above
    the touchdown plane goes from positive to <= 0."""
    a = pad_pitch_rad
    n = np.array([-math.sin(a), -math.cos(a)])      # (x, z) outward normal
    t_up = np.array([math.cos(a), -math.sin(a)])    # (x, z) upslope
    p0 = touchdown_plane(pad_center_ned_m, [n[0], 0.0, n[1]], skid_depth_m)
    rel = np.array([pos_ned_m[0] - p0[0], pos_ned_m[2] - p0[2]])
    # Candidate thrust laws: constant thrusts, and "tangential-null" laws that scale the
    # thrust cancelling gravity's downslope pull, T = kappa m g sin(a) / sin(a - theta).
    const = np.linspace(0.0, m.thrust_max_n, m.n_thrust)
    kappa = np.linspace(0.6, 1.6, m.n_thrust)
    is_null = np.r_[np.zeros(m.n_thrust, bool), np.ones(m.n_thrust, bool)]
    level = np.r_[const, kappa]
    w_null = m.mass_kg * GRAVITY_M_S2 * math.sin(a)

    def thrust_of(theta):            # theta (steps, 1) -> thrust (steps, candidates)
        null = level * w_null / np.maximum(np.sin(a - theta), 0.05)
        return np.clip(np.where(is_null, null, level), 0.0, m.thrust_max_n)
    steps, dt = int(m.horizon_s / m.dt_s), m.dt_s
    th = np.array(pitch_path(pitch_rad, pitch_rate_rad_s, pitch_cmd_rad, a, m, steps))[:, None]
    thrust_per_kg = thrust_of(th) / m.mass_kg
    f = np.stack([-thrust_per_kg * np.sin(th), GRAVITY_M_S2 - thrust_per_kg * np.cos(th)], 2)   # (steps, k, 2)
    r = 1.0 - m.drag_per_s * dt
    v0 = np.array([vel_ned_m_s[0], vel_ned_m_s[2]], dtype=float)
    v = np.empty_like(f)
    vi = np.broadcast_to(v0, f.shape[1:])
    for i in range(steps):
        vi = r * vi + dt * f[i]
        v[i] = vi
    x = rel + np.cumsum(v, axis=0) * dt
    h = x @ n                                                   # (steps, k)
    h_prev = np.vstack([np.full((1, h.shape[1]), rel @ n), h[:-1]])
    hit = (h <= 0.0) & (h_prev > 0.0)
    done = hit.any(axis=0)
    first = np.argmax(hit, axis=0)
    cols = np.arange(h.shape[1])
    t_c = np.where(done, (first + 1) * dt, np.inf)
    reached = done[:, None]          # a candidate that never reaches the plane reports zeros
    x_c, v_c = np.where(reached, x[first, cols], 0.0), np.where(reached, v[first, cols], 0.0)
    th_c = np.where(done, th[first, 0], 0.0)
    s = x_c @ t_up
    vn = -(v_c @ n)
    vt = np.abs(v_c @ t_up)
    err = np.abs(th_c - a)
    cost = np.where(done, (s / 0.1) ** 2 + (vt / 0.3) ** 2 + ((vn - m.target_normal_speed_m_s) / 0.25) ** 2
                    + (err / m.align_tol_rad) ** 2, 1e6 + np.abs(h[-1]))
    j = int(np.argmin(cost))
    thrust_now = float(thrust_of(np.array([[float(pitch_rad)]]))[0, j])
    feasible = bool(done[j] and err[j] <= m.align_tol_rad and abs(s[j]) <= 0.35 and vt[j] <= m.max_tangential_speed_m_s
                    and m.min_normal_speed_m_s <= vn[j] <= m.max_normal_speed_m_s)
    return FlarePlan(feasible, thrust_now, float(t_c[j]), float(s[j]), float(vn[j]), float(vt[j]), float(err[j]))


def _brake_final_speed(u0: float, th0: float, q0: float, brake: float, hold_s: float, m: FlareModel) -> float:
    """Forward speed once the vehicle is level again after holding ``brake`` pitch for ``hold_s``."""
    g = GRAVITY_M_S2
    th, q, u, t = th0, q0, u0, 0.0
    tt, wt = th0, q0                 # the vehicle's shaped target starts on the body
    aq = 1.0 - math.exp(-m.dt_s / m.rate_lag_s)
    while t < hold_s + 1.5:
        cmd = brake if t < hold_s else 0.0
        th, q, tt, wt = _pitch_step(th, q, tt, wt, cmd, m, aq)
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
    the same pitch response as the flare model (the vehicle's shaping, onboard P loop with the
    rate feedforward, rotor rate lag, rate limit),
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
