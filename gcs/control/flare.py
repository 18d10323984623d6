"""Closed-loop flare: plan the pitch-up and collective from where the vehicle and pad actually are.

The paper flew the flare open loop (fixed x_switch, fixed pitch step) and blames the aborts
on it. Here, every control tick, a small shooting planner predicts the flare in the pad's
vertical plane from the current estimate and the *measured* pad pose:

* the pitch command follows the paper's first-order filter towards the pad pitch; the vehicle
  shapes it into an attitude target (ArduPilot's input shaping, ``FlareModel.shaping``,
  gcs/control/shaping.py) and its pitch follows that target through the onboard proportional
  loop with the target's rate fed forward (a rate demand ``k (theta_t - theta) + f omega_t``,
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

import functools
import math
from dataclasses import dataclass, replace

import numba
import numpy as np

from contract.frames import GRAVITY_M_S2

from contract.shaping import input_shaping_angle
from gcs.control.shaping import AttitudeShaping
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
    # from a command leaving the ground station to the measured response starting: the link,
    # the servos' transport delay and the mocap latency (the vehicle file's attitude_response)
    delay_s: float = 0.0
    # body rate demanded per rad/s of the shaped target's rate (1: the target's rate in full,
    # as a rate loop with a unit feedforward flies it; the vehicle file's attitude_response)
    rate_ff_gain: float = 1.0
    thrust_delay_s: float = 0.0         # from a thrust command to the thrust, as the estimate sees it
    rotor_radius_m: float = 0.0         # for the pad's ground effect (0: none)
    hub_height_m: float = 0.0           # rotor plane above the CG
    skid_half_length_m: float = 0.0     # CG to the skid ends along body x: the first to touch a plate
                                        # the body is tilted against (0: the skid plane's depth only)
    # the final pitch targets tried: the pad's pitch and these short of it
    pitch_shortfalls_rad: tuple[float, ...] = tuple(math.radians(d) for d in (0.0, 5.0, 10.0, 15.0))
    dt_s: float = 0.01
    horizon_s: float = 1.2
    n_thrust: int = 13
    n_step_levels: int = 5
    step_times_s: tuple[float, ...] = (0.1, 0.2, 0.3)
    align_tol_rad: float = math.radians(18.0)   # the Velcro takes 30 deg (docs/model.md); 12 deg margin
    min_normal_speed_m_s: float = 0.5
    max_normal_speed_m_s: float = 1.2
    target_normal_speed_m_s: float = 0.8   # firm enough to reach the pad despite model error
    max_tangential_speed_m_s: float = 0.8
    max_contact_rate_rad_s: float = 1.5    # pitch rate at contact (the Velcro takes 2.5 rad/s)


@dataclass(frozen=True, slots=True)
class FlarePlan:
    feasible: bool           # reaches the plane aligned and inside the plate
    thrust_n: float
    t_contact_s: float       # inf if the plane is not reached within the horizon
    offset_m: float          # upslope offset of the contact point from the pad centre
    normal_speed_m_s: float
    tangential_speed_m_s: float
    pitch_error_rad: float
    pitch_target_rad: float = math.nan   # the final pitch command this plan flies towards
    pitch_rate_rad_s: float = math.nan   # |pitch rate| at contact


def pitch_path(pitch_rad: float, pitch_rate_rad_s: float, pitch_cmd_rad: float, pad_pitch_rad: float,
               m: FlareModel, steps: int, target_pitch_rad: float | None = None,
               target_rate_rad_s: float | None = None, cmd_history_rad=None) -> list[float]:
    """The predicted pitch (:func:`pitch_response`'s first half)."""
    return pitch_response(pitch_rad, pitch_rate_rad_s, pitch_cmd_rad, pad_pitch_rad, m, steps, target_pitch_rad,
                          target_rate_rad_s, cmd_history_rad)[0]


def pitch_response(pitch_rad: float, pitch_rate_rad_s: float, pitch_cmd_rad: float, pad_pitch_rad: float,
                   m: FlareModel, steps: int, target_pitch_rad: float | None = None,
                   target_rate_rad_s: float | None = None, cmd_history_rad=None) -> tuple[list[float], list[float]]:
    """The predicted pitch and pitch rate after each of ``steps`` steps of ``m.dt_s``: the ground station's
    command filter towards the pad pitch, the vehicle's shaping of it (``m.shaping``), and the
    inner loop on the shaped target through the rotor's rate lag (docs/control.md, "Shaped
    attitude response"). The pitch does not depend on the thrust, so one path serves every
    candidate. The shaped target starts at ``target_pitch_rad``/``target_rate_rad_s``, by
    default at the body's pitch and pitch rate (with the rate feedforward, a vehicle tracking a
    steady ramp has no lag to its target).

    The vehicle acts on a command ``m.delay_s`` after the ground station sends it
    (:func:`delay_steps`): for the first steps it still flies the commands already sent,
    ``cmd_history_rad`` (oldest first, one per step; by default all equal to ``pitch_cmd_rad``,
    a vehicle holding its last command), and only then this path's filtered commands."""
    a = pad_pitch_rad
    af = math.exp(-m.dt_s / m.pitch_filter_tau_s)
    th, q, thc = float(pitch_rad), float(pitch_rate_rad_s), float(pitch_cmd_rad)
    tt = th if target_pitch_rad is None else float(target_pitch_rad)
    wt = q if target_rate_rad_s is None else float(target_rate_rad_s)
    out, rates = _pitch_kernel(th, q, thc, tt, wt, a, af, _cmd_queue(m, thc, cmd_history_rad), steps,
                               *_response_args(m))
    return list(out), list(rates)


@numba.njit(cache=True, error_model="numpy")
def _pitch_kernel(th, q, thc, tt, wt, a, af, queue, steps, dt, k, qmax, aq, shaped, tc, acc,
                  rmax, ff):   # pragma: no cover - compiled
    """:func:`pitch_response`'s loop: the command filter, the delay line (``queue``, oldest
    first: a command goes in, the one sent ``len(queue)`` steps before comes out), the response."""
    n = len(queue)
    buf = queue.copy()
    head = 0
    out, rates = np.empty(steps), np.empty(steps)
    for i in range(steps):
        thc = a + (thc - a) * af
        cmd = thc
        if n:
            cmd = buf[head]
            buf[head] = thc
            head = (head + 1) % n
        th, q, tt, wt = _pitch_step(th, q, tt, wt, cmd, dt, k, qmax, aq, shaped, tc, acc, rmax, ff)
        out[i] = th
        rates[i] = q
    return out, rates


def _pitch_paths(pitch_rad: float, pitch_rate_rad_s: float, pitch_cmd_rad: float, targets, m: FlareModel,
                 steps: int, cmd_history_rad=None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pitch_response` towards each final pitch of ``targets`` at once: (pitch, pitch
    rate), each (steps, n_targets), C order, in one compiled call (the same loop)."""
    th, q, thc = float(pitch_rad), float(pitch_rate_rad_s), float(pitch_cmd_rad)
    return _pitch_paths_kernel(th, q, thc, th, q, np.asarray(targets, dtype=float),
                               math.exp(-m.dt_s / m.pitch_filter_tau_s), _cmd_queue(m, thc, cmd_history_rad), steps,
                               *_response_args(m))


@numba.njit(cache=True, error_model="numpy")
def _pitch_paths_kernel(th, q, thc, tt, wt, targets, af, queue, steps, dt, k, qmax, aq, shaped, tc, acc,
                        rmax, ff):   # pragma: no cover - compiled
    n_t = targets.shape[0]
    ths, qs = np.empty((steps, n_t)), np.empty((steps, n_t))
    for c in range(n_t):
        out, rates = _pitch_kernel(th, q, thc, tt, wt, targets[c], af, queue, steps, dt, k, qmax, aq, shaped, tc,
                                   acc, rmax, ff)
        ths[:, c] = out
        qs[:, c] = rates
    return ths, qs


def delay_steps(m: FlareModel) -> int:
    """The command delay in planner steps."""
    return _in_steps(m.delay_s, m.dt_s)


def _in_steps(delay_s: float, dt_s: float) -> int:
    """A delay in planner steps of ``dt_s``, to the nearest (the command and thrust delays both)."""
    return max(0, int(round(delay_s / dt_s)))


def _response_args(m: FlareModel) -> tuple:
    """The model's pitch-response constants, as :func:`_pitch_step` takes them."""
    sh = m.shaping
    return (m.dt_s, m.attitude_gain_per_s, m.pitch_rate_max_rad_s, 1.0 - math.exp(-m.dt_s / m.rate_lag_s),
            bool(sh.enabled), float(sh.input_tc_s), float(sh.accel_max_rad_s2), float(sh.rate_max_rad_s),
            float(m.rate_ff_gain))


@numba.njit(cache=True, error_model="numpy")
def _pitch_step(th, q, tt, wt, cmd, dt, k, qmax, aq, shaped, tc, acc, rmax, ff):
    """One ``dt`` step of the vehicle's pitch response to the command ``cmd``: pitch, pitch
    rate, shaped target and its rate (``_response_args``: the attitude gain ``k``, the rate
    authority ``qmax``, the rate lag's factor ``aq``, the vehicle's shaping and its rate
    feedforward ``ff``)."""
    if shaped:
        tt += wt * dt                                             # update_attitude_target
        wt = input_shaping_angle(cmd - tt, tc, acc, wt, rmax, dt)   # the shaped target's rate
        dem = k * (tt - th) + ff * wt             # angle correction + target-rate feedforward
    else:
        tt, wt = cmd, 0.0
        dem = k * (cmd - th)                      # the paper's law on the command
    q += aq * (max(-qmax, min(qmax, dem)) - q)
    return th + q * dt, q, tt, wt


def thrust_laws(pitch_paths: np.ndarray, pad_pitch_rad: float, m: FlareModel) -> np.ndarray:
    """The candidate thrust histories for each pitch path (``pitch_paths`` (steps, n_paths)),
    as (steps, n_paths, n_laws), clipped to [0, thrust_max]:

    * constant thrusts, ``m.n_thrust`` levels;
    * "tangential-null" laws, T = kappa m g sin(a) / sin(a - theta), which cancel gravity's
      downslope pull while the disc is tilted back from the pad;
    * two-step laws, T1 until t_s then T2 (``m.n_step_levels`` levels each, ``m.step_times_s``):
      push upslope early, while the disc is far from the pad's plane, and ease off (or push
      harder) once it is nearly aligned."""
    a, steps = pad_pitch_rad, pitch_paths.shape[0]
    th = pitch_paths[:, :, None]
    const = np.linspace(0.0, m.thrust_max_n, m.n_thrust)
    kappa = np.linspace(0.6, 1.6, m.n_thrust)
    w_null = m.mass_kg * GRAVITY_M_S2 * math.sin(a)
    c = np.broadcast_to(const, th.shape[:2] + const.shape)
    null = kappa * w_null / np.maximum(np.sin(a - th), 0.05)
    lv = np.linspace(0.0, m.thrust_max_n, m.n_step_levels)
    t = (np.arange(steps) + 1) * m.dt_s
    t1, t2, ts = np.meshgrid(lv, lv, np.asarray(m.step_times_s), indexing="ij")
    t1, t2, ts = t1.ravel(), t2.ravel(), ts.ravel()
    two = np.where(t[:, None] < ts[None, :], t1[None, :], t2[None, :])          # (steps, n_two)
    two = np.broadcast_to(two[:, None, :], th.shape[:2] + two.shape[1:])
    keep = _law_table_of(m)[4]
    return np.clip(np.concatenate([c, null, two], axis=2), 0.0, m.thrust_max_n)[:, :, keep]


def ground_effect_ratio(dist_m: np.ndarray, radius_m: float) -> np.ndarray:
    """T_IGE / T_OGE, Cheeseman and Bennett (ARC R&M 3021, 1955): 1 / (1 - (R / 4z)^2), ``z``
    the hub's distance to the surface along the rotor axis; held at its z/R = 0.5 value
    (4/3) closer in, where the formula diverges; 1 beyond 8 R and for ``radius_m`` 0."""
    if radius_m <= 0.0:
        return np.ones_like(dist_m)
    k = radius_m / (4.0 * np.maximum(dist_m, 0.5 * radius_m))
    return np.where(dist_m < 8.0 * radius_m, 1.0 / (1.0 - k * k), 1.0)


@functools.lru_cache(maxsize=16)
def law_table(n_thrust: int, thrust_max_n: float, n_step_levels: int, step_times_s: tuple[float, ...]) -> tuple:
    """:func:`thrust_laws` as parameters, one row per law in its order: (kind, v1, v2, t_s) with
    kind 0 a constant thrust v1, 1 a tangential-null law of gain v1, 2 a two-step law v1 until
    t_s then v2. The compiled integrator evaluates them step by step (:func:`_law`), in the
    same arithmetic; they do not depend on the state, so they are made once per model.

    A law that is an earlier one again is left out: a two-step law with v1 = v2 is a constant
    thrust, the same for each t_s, and one of the constant levels wherever the two grids meet
    bit for bit (13 and 5 levels share 0, 1/4, 1/2, 3/4 and 1 of T_max; whether linspace gives
    the same bits depends on T_max). Flown, it would give the earlier law's contact to the bit
    and lose every tie to it (the plan is the first cheapest), so the plan is the same without
    it: for the shipped vehicle 86 laws instead of 101. The fifth element is the mask of the
    laws kept, over the full grid (:func:`thrust_laws` applies it)."""
    const = np.linspace(0.0, thrust_max_n, n_thrust)
    kappa = np.linspace(0.6, 1.6, n_thrust)
    lv = np.linspace(0.0, thrust_max_n, n_step_levels)
    t1, t2, ts = np.meshgrid(lv, lv, np.asarray(step_times_s, dtype=float), indexing="ij")
    n_two = t1.size
    kind = np.concatenate([np.zeros(n_thrust, np.int64), np.ones(n_thrust, np.int64), np.full(n_two, 2, np.int64)])
    v1 = np.concatenate([const, kappa, t1.ravel()])
    v2 = np.concatenate([np.zeros(2 * n_thrust), t2.ravel()])
    t_s = np.concatenate([np.zeros(2 * n_thrust), ts.ravel()])
    seen, keep = set(), np.ones(kind.size, bool)
    for i in range(kind.size):
        if kind[i] == 1:
            continue                                   # depends on the path: never another law's
        key = (float(v1[i]),) if kind[i] == 0 or v1[i] == v2[i] else (float(v1[i]), float(v2[i]), float(t_s[i]))
        keep[i] = key not in seen
        seen.add(key)
    kind, v1, v2, t_s = kind[keep], v1[keep], v2[keep], t_s[keep]
    for arr in (kind, v1, v2, t_s, keep):
        arr.setflags(write=False)
    return kind, v1, v2, t_s, keep


def laws_of(m: FlareModel) -> tuple:
    """The model's thrust laws (:func:`law_table`): (kind, v1, v2, t_s)."""
    return _law_table_of(m)[:4]


def _law_table_of(m: FlareModel) -> tuple:
    """:func:`law_table` of the model's grid (cached there)."""
    return law_table(m.n_thrust, float(m.thrust_max_n), m.n_step_levels, tuple(float(t) for t in m.step_times_s))


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _law(kind, v1, v2, t_s, c, dt, sin_null, w_null, tmax):   # pragma: no cover - compiled
    """Command ``c`` (the ``c``-th step's) of one law of :func:`law_table`, clipped to [0, tmax];
    ``sin_null``: max(sin(a - theta_c), 0.05) on the law's pitch path, for the null law."""
    if kind == 0:
        v = v1
    elif kind == 1:
        v = v1 * w_null / sin_null
    else:
        v = v1 if (c + 1) * dt < t_s else v2
    return min(max(v, 0.0), tmax)


def _fly(rel, vel_ned_m_s, th, qs, path_of, law_of, n, a, skid_depth_m, m: FlareModel, thrust_history_n,
         reach_only: bool = False):
    """Integrate every candidate in the pad's vertical plane until its CG crosses the
    touchdown plane: semi-implicit Euler at ``m.dt_s``. A candidate is a pitch path
    (``path_of``, a column of ``th``/``qs``, (steps, n_paths)) and a thrust law of
    :func:`laws_of` (``law_of``), the law evaluated on its pitch path. The rotor's thrust is the
    commanded thrust ``m.thrust_delay_s`` late (before that, ``thrust_history_n``: the thrusts
    already sent, oldest first, one per step; by default each candidate's own first value),
    times the pad's ground effect on the hub's distance to the plate along the rotor axis.
    Returns, per candidate, the contact position and velocity (x, z), time (inf: none within
    the horizon; then the last state), pitch, pitch rate and first thrust command. The
    geometry along the paths is :func:`_path_geometry`, the integration :func:`_fly_kernel`,
    both compiled (:func:`plan_flare` calls them inside one compiled call, :func:`_plan_kernel`);
    ``reach_only``: the kernel's early drop of the candidates that cannot reach the plane (the
    last state of one is then where it was dropped)."""
    th, qs = np.ascontiguousarray(th, dtype=float), np.ascontiguousarray(qs, dtype=float)   # C order: the
    nd, hist = _thrust_delay(m, thrust_history_n)               # kernel is compiled for it (any other is 3x slower)
    kind, v1, v2, t_s = laws_of(m)
    x_c, v_c, t_c, th_c, q_c, thrust0 = _fly_kernel(
        float(rel[0]), float(rel[1]), float(vel_ned_m_s[0]), float(vel_ned_m_s[2]), th, qs,
        *_path_geometry(th, float(a), float(skid_depth_m), float(m.skid_half_length_m)),
        np.asarray(path_of, dtype=np.int64), np.asarray(law_of, dtype=np.int64), kind, v1, v2, t_s,
        float(m.mass_kg * GRAVITY_M_S2 * math.sin(a)), float(m.thrust_max_n), hist, nd, float(n[0]), float(n[1]),
        float(skid_depth_m), float(m.hub_height_m), float(m.rotor_radius_m), m.dt_s, GRAVITY_M_S2, float(m.mass_kg),
        1.0 - m.drag_per_s * m.dt_s, bool(reach_only))
    return x_c, v_c, t_c, th_c, np.abs(q_c), thrust0


def _thrust_delay(m: FlareModel, thrust_history_n) -> tuple[int, np.ndarray]:
    """The thrust delay in steps and the thrusts already sent that act within it (the last
    ``<= nd``, oldest first)."""
    nd = _in_steps(m.thrust_delay_s, m.dt_s)
    return nd, np.asarray([] if thrust_history_n is None or not nd else list(thrust_history_n)[-nd:], dtype=float)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _path_geometry(th, a, skid_depth_m, skid_half_length_m):   # pragma: no cover - compiled
    """Along pitch paths ``th`` (steps, n_paths), C order: sin and cos of the pitch; the rotor
    axis's cosine against the pad normal (at least 0.1); the leading skid end's lift, the
    skid end tilted towards the plate touching first: skid_depth (1 - cos e) - L |sin e| below
    the touchdown plane's contact (e the misalignment), so the CG reaches it that much higher
    (docs/control.md, "First contact at a skid end"); and max(sin(a - theta), 0.05), the
    tangential-null law's divisor."""
    steps, n_p = th.shape
    sin_t, cos_t, axis_cos = np.empty((steps, n_p)), np.empty((steps, n_p)), np.empty((steps, n_p))
    end_lift, sin_null = np.empty((steps, n_p)), np.empty((steps, n_p))
    for i in range(steps):
        for p in range(n_p):
            t = th[i, p]
            e = t - a
            sin_t[i, p], cos_t[i, p] = math.sin(t), math.cos(t)
            axis_cos[i, p] = max(math.cos(e), 0.1)
            end_lift[i, p] = skid_depth_m * (1.0 - math.cos(e)) - skid_half_length_m * abs(math.sin(e))
            sin_null[i, p] = max(math.sin(a - t), 0.05)
    return sin_t, cos_t, axis_cos, end_lift, sin_null


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _fly_kernel(x0, z0, vx0, vz0, th, qs, sin_t, cos_t, axis_cos, end_lift, sin_null, path_of, law_of, kind, v1, v2, t_s,
                w_null, tmax, hist, nd, n0, n1, skid_depth_m, hub_height_m, radius_m, dt, g, mass, drag,
                reach_only):   # pragma: no cover - compiled (tests/test_flare_shaping.py checks it against a step loop)
    """Pitch path by pitch path, a step of every live candidate of the path at a time: h, the
    ground effect (:func:`ground_effect_ratio`), the thrust (for the first ``nd`` steps the
    candidate's own first command, then ``hist``, the last ``len(hist) <= nd`` sent; then its
    law's command ``i - nd``: the delay), velocity then position, and the crossing from above.
    The path's values of the step are loaded once for its candidates (5 % faster than the steps
    of all paths' candidates together, the same arithmetic). The candidates are the inner loop:
    their steps are independent, so the processor overlaps them (one candidate at a time, each
    step waits on the last one's two divisions, 2.5x slower); the live ones are kept in a
    compacted index list. Contact: the CG within
    ``end_lift`` (<= 0: the leading skid end's height under the touchdown plane's) of the
    touchdown plane, from above it. ``th``, ``qs``, ``sin_t``, ``cos_t``, ``axis_cos``,
    ``end_lift``, ``sin_null``: (steps, n_paths), C order, no bounds checks.

    ``reach_only`` (the switch search, which acts only on a plan that reaches the plane): a
    candidate that provably cannot reach it within the horizon is dropped where it is. The
    bound: the acceleration towards the plane is g cos(a) - t cos(theta - a), t the thrust's
    acceleration (the ground effect only adds to it). While the disc is tilted less than 90 deg
    from the pad's normal for the rest of the path (cos >= c_min >= 0) and the candidate's
    thrust is never under t_lo, it is at most A = max(g cos(a) - t_lo c_min, 0), and drag (a
    factor under 1) only shrinks the closing speed: over N more steps the CG closes at most
    dt (N c+ + dt A N (N + 1) / 2), c+ the closing speed now if positive. A candidate higher
    above the plane than that, plus the highest a skid end reaches below the CG
    (``-end_lift``), never touches. Every candidate that reaches the plane is integrated
    exactly as without it."""
    steps, k, n_hist = th.shape[0], path_of.shape[0], hist.shape[0]
    x, z, vx, vz = np.full(k, x0), np.full(k, z0), np.full(k, vx0), np.full(k, vz0)
    first = np.empty(k)
    for j in range(k):
        ll = law_of[j]
        first[j] = _law(kind[ll], v1[ll], v2[ll], t_s[ll], 0, dt, sin_null[0, path_of[j]], w_null, tmax)
    reach_only = reach_only and 0.0 <= drag <= 1.0      # the bound needs drag to shrink the speed
    # the bound's terms: per path and step, the least cos(theta - a) from that step to the
    # horizon's end (the disc's tilt from the pad normal); per candidate, the least thrust it
    # can act with (its first command, the thrusts already sent, its law's least: a null law's
    # gain times m g sin(a), since sin(a - theta) <= 1); the highest skid-end reach below the CG
    n_paths = th.shape[1]
    g_closing_m_s2 = -g * n1                # gravity's pull towards the plane, g cos(a)
    cos_min = np.ones((steps + 1, n_paths))
    thrust_lo_n = np.zeros(k)
    lift_max_m = 0.0
    if reach_only:
        for pp in range(n_paths):
            for ii in range(steps - 1, -1, -1):
                cos_min[ii, pp] = min(cos_min[ii + 1, pp], -(cos_t[ii, pp] * n1 + sin_t[ii, pp] * n0))
                lift_max_m = max(lift_max_m, -end_lift[ii, pp])
        sent_lo_n = np.inf
        for ii in range(n_hist):
            sent_lo_n = min(sent_lo_n, hist[ii])
        for j in range(k):
            ll = law_of[j]
            if kind[ll] == 0:
                law_lo_n = v1[ll]
            elif kind[ll] == 1:
                law_lo_n = v1[ll] * w_null
            else:
                law_lo_n = min(v1[ll], v2[ll])
            thrust_lo_n[j] = max(min(min(max(law_lo_n, 0.0), tmax), first[j], sent_lo_n), 0.0)
    t_c, th_c, q_c = np.full(k, np.inf), np.zeros(k), np.zeros(k)
    live = np.empty(k, np.int64)
    for p in range(n_paths):            # path by path: its step's values are loaded once for all its candidates
        n_live = 0
        for j in range(k):
            if path_of[j] == p:
                live[n_live] = j
                n_live += 1
        for i in range(steps):
            if n_live == 0:
                break
            c = i - nd
            held = i - (nd - n_hist)                            # the sent thrust acting now, if >= 0
            left = steps - 1 - i                                # steps after this one
            growth = dt * dt * left * (left + 1) * 0.5
            ac, st, ct, el = axis_cos[i, p], sin_t[i, p], cos_t[i, p], end_lift[i, p]
            cm = cos_min[i + 1, p]
            droppable = reach_only and cm >= 0.0
            sn = sin_null[c, p] if c >= 0 else 1.0
            held_n = hist[held] if c < 0 and held >= 0 else 0.0
            m = 0
            for jj in range(n_live):
                j = live[jj]
                h = x[j] * n0 + z[j] * n1                        # CG above the touchdown plane
                d = (h + skid_depth_m + hub_height_m * ac) / ac
                ge = 1.0
                if radius_m > 0.0 and d < 8.0 * radius_m:
                    kk = radius_m / (4.0 * max(d, 0.5 * radius_m))
                    ge = 1.0 / (1.0 - kk * kk)
                if c >= 0:
                    ll = law_of[j]
                    thrust_n = _law(kind[ll], v1[ll], v2[ll], t_s[ll], c, dt, sn, w_null, tmax)
                else:
                    thrust_n = held_n if held >= 0 else first[j]
                t_eff = max(thrust_n * ge, 0.0) / mass
                vxj = drag * vx[j] - dt * t_eff * st
                vzj = drag * vz[j] + dt * (g - t_eff * ct)
                xj = x[j] + vxj * dt
                zj = z[j] + vzj * dt
                vx[j], vz[j], x[j], z[j] = vxj, vzj, xj, zj
                hj = xj * n0 + zj * n1
                if hj + el <= 0.0 and h > 0.0:   # a skid end reaching the plate
                    t_c[j], th_c[j], q_c[j] = (i + 1) * dt, th[i, p], qs[i, p]
                elif not (droppable
                          and hj > (max(-(vxj * n0 + vzj * n1), 0.0) * dt * left + lift_max_m + 1e-6
                                    + growth * max(g_closing_m_s2 - thrust_lo_n[j] * cm / mass, 0.0))):
                    live[m] = j
                    m += 1
            n_live = m
    x_c, v_c = np.empty((k, 2)), np.empty((k, 2))
    x_c[:, 0], x_c[:, 1], v_c[:, 0], v_c[:, 1] = x, z, vx, vz
    return x_c, v_c, t_c, th_c, q_c, first


def plan_flare(pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray, pitch_rad: float, pitch_cmd_rad: float,
               pad_center_ned_m: np.ndarray, pad_pitch_rad: float, skid_depth_m: float,
               m: FlareModel, pitch_rate_rad_s: float = 0.0, cmd_history_rad=None,
               thrust_history_n=None, pitch_target_rad: float | None = None, reach_only: bool = False) -> FlarePlan:
    """Predict the flare for a grid of thrust laws and return the best one.

    One pitch path per final pitch target (:func:`pitch_response`'s loop for each), the thrust
    laws on each (:func:`thrust_laws`, evaluated as :func:`laws_of`), every candidate integrated
    until it crosses the touchdown plane (:func:`_fly`'s kernel), each judged on its contact,
    the cheapest chosen: all of it one compiled call, :func:`_plan_kernel`. ``pitch_target_rad``:
    the final pitch already chosen (the flare keeps the one chosen at the switch), else one of
    the pad's pitch and short of it.

    ``reach_only`` (the switch search: it acts only on a plan that reaches the plane): the
    candidates that provably cannot reach the plane within the horizon are dropped early
    (:func:`_fly_kernel`; about half the work of a search in the approach). The plan is then
    the same whenever any candidate reaches the plane; when none does, it is a plan without
    contact (``t_contact_s`` inf, not feasible) whose other figures have no meaning."""
    a = float(pad_pitch_rad)
    sa, ca = math.sin(a), math.cos(a)
    # the touchdown plane's point under the pad centre, and the CG relative to it in the pad's
    # vertical plane (x, z)
    p0 = touchdown_plane(pad_center_ned_m, [-sa, 0.0, -ca], skid_depth_m)
    c = _constants(m)
    # One pitch path per final pitch target: the pad's pitch, or short of it (the disc still
    # tilted back from the pad at contact keeps pushing upslope against gravity's pull down it).
    targets = [a - d for d in c.shortfalls_rad] if pitch_target_rad is None else [float(pitch_target_rad)]
    nd, hist = _thrust_delay(m, thrust_history_n)
    th0, q0, thc0 = float(pitch_rad), float(pitch_rate_rad_s), float(pitch_cmd_rad)
    j, thrust0, t_c, s_c, vn, vt, err, q_c, ok = _plan_kernel(
        float(pos_ned_m[0] - p0[0]), float(pos_ned_m[2] - p0[2]), float(vel_ned_m_s[0]), float(vel_ned_m_s[2]),
        th0, q0, thc0, np.array(targets, dtype=float),
        c.filter_factor, _cmd_queue(m, thc0, cmd_history_rad), c.steps, *c.response, a, float(skid_depth_m),
        *c.laws, hist, nd, *c.fly, bool(reach_only), *c.judge)
    return FlarePlan(bool(ok), thrust0, t_c, s_c, vn, vt, err, targets[j // c.n_laws], q_c)


@dataclass(frozen=True, slots=True)
class _Constants:
    """A model's planner constants, as :func:`_plan_kernel` takes them (:func:`_constants`)."""
    steps: int
    filter_factor: float
    response: tuple
    laws: tuple
    n_laws: int
    shortfalls_rad: tuple[float, ...]
    fly: tuple
    judge: tuple


_CONSTANTS: dict[int, tuple[FlareModel, _Constants]] = {}


def _constants(m: FlareModel) -> _Constants:
    """:class:`_Constants` of ``m``, made once per model object (a flight has one or two)."""
    hit = _CONSTANTS.get(id(m))
    if hit is not None and hit[0] is m:
        return hit[1]
    laws = laws_of(m)
    c = _Constants(
        int(m.horizon_s / m.dt_s), math.exp(-m.dt_s / m.pitch_filter_tau_s), _response_args(m), laws, len(laws[0]),
        tuple(float(d) for d in m.pitch_shortfalls_rad),
        (float(m.skid_half_length_m), float(m.mass_kg * GRAVITY_M_S2), float(m.thrust_max_n), float(m.hub_height_m),
         float(m.rotor_radius_m), GRAVITY_M_S2, float(m.mass_kg), 1.0 - m.drag_per_s * m.dt_s),
        (float(m.target_normal_speed_m_s), float(m.align_tol_rad), float(m.max_contact_rate_rad_s),
         float(m.max_tangential_speed_m_s), float(m.min_normal_speed_m_s), float(m.max_normal_speed_m_s)))
    if len(_CONSTANTS) >= 16:
        _CONSTANTS.clear()
    _CONSTANTS[id(m)] = (m, c)      # the entry holds the model: its id is not reused while cached
    return c


def _cmd_queue(m: FlareModel, pitch_cmd_rad: float, cmd_history_rad) -> np.ndarray:
    """The pitch commands in flight to the vehicle at the plan's start (:func:`pitch_response`),
    oldest first: the last :func:`delay_steps` of ``cmd_history_rad``, padded in front with
    ``pitch_cmd_rad``."""
    n = delay_steps(m)
    queue = list(cmd_history_rad)[-n:] if cmd_history_rad is not None and n else []
    return np.array([pitch_cmd_rad] * (n - len(queue)) + queue, dtype=float)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _plan_kernel(x0, z0, vx0, vz0, th0, q0, thc0, targets, af, queue, steps, dt, k, qmax, aq, shaped, tc, acc, rmax,
                 ff, a, skid_depth_m, kind, v1, v2, t_s, hist, nd, skid_half_length_m, weight_n, tmax, hub_height_m,
                 radius_m, g, mass, drag, reach_only, vn_target, align_tol, rate_max, vt_max, vn_min,
                 vn_max):   # pragma: no cover - compiled (tests/test_flare.py checks it against its parts)
    """:func:`plan_flare` in one call: the pitch paths (:func:`_pitch_paths_kernel`), their
    geometry (:func:`_path_geometry`), every candidate (target-major: each target's path with
    every law) flown (:func:`_fly_kernel`) and judged (:func:`_judge_kernel`); returns the
    cheapest (the first of equal costs): its index, first thrust, contact time, offset,
    normal and tangential speeds, misalignment, |pitch rate| and feasibility."""
    sa, ca = math.sin(a), math.cos(a)
    n0, n1 = -sa, -ca                                    # (x, z) outward normal
    u0, u1 = ca, -sa                                     # (x, z) upslope
    ths, qs = _pitch_paths_kernel(th0, q0, thc0, th0, q0, targets, af, queue, steps, dt, k, qmax, aq, shaped, tc,
                                  acc, rmax, ff)
    sin_t, cos_t, axis_cos, end_lift, sin_null = _path_geometry(ths, a, skid_depth_m, skid_half_length_m)
    n_t, n_laws = targets.shape[0], kind.shape[0]
    path_of, law_of = np.empty(n_t * n_laws, np.int64), np.empty(n_t * n_laws, np.int64)
    for p in range(n_t):
        for ll in range(n_laws):
            path_of[p * n_laws + ll], law_of[p * n_laws + ll] = p, ll
    x_c, v_c, t_c, th_c, q_c, first = _fly_kernel(
        x0, z0, vx0, vz0, ths, qs, sin_t, cos_t, axis_cos, end_lift, sin_null, path_of, law_of, kind, v1, v2, t_s,
        weight_n * sa, tmax, hist, nd, n0, n1, skid_depth_m, hub_height_m, radius_m, dt, g, mass, drag, reach_only)
    n_c = t_c.shape[0]
    s, vn, vt, err, h = np.empty(n_c), np.empty(n_c), np.empty(n_c), np.empty(n_c), np.empty(n_c)
    for j in range(n_c):
        s[j] = x_c[j, 0] * u0 + x_c[j, 1] * u1
        vn[j] = -(v_c[j, 0] * n0 + v_c[j, 1] * n1)
        vt[j] = abs(v_c[j, 0] * u0 + v_c[j, 1] * u1)
        err[j] = abs(th_c[j] - a)
        h[j] = x_c[j, 0] * n0 + x_c[j, 1] * n1
        q_c[j] = abs(q_c[j])
    cost, ok = _judge_kernel(t_c, s, vn, vt, err, q_c, h, vn_target, align_tol, rate_max, vt_max, vn_min, vn_max)
    j = np.argmin(cost)
    return j, first[j], t_c[j], s[j], vn[j], vt[j], err[j], q_c[j], ok[j]


def warm_up(m: FlareModel) -> None:
    """Compile (or load from numba's disk cache) the planner's kernels now: the first call
    costs 0.1 to 2 s, which must not fall on a control tick in the approach. The ground station
    calls it before it connects (gcs.app.runner.Runner)."""
    plan_flare(np.array([-1.0, 0.0, -1.0]), np.array([0.5, 0.0, 0.0]), 0.0, 0.0, np.zeros(3), math.radians(45.0),
               0.1, replace(m, horizon_s=0.3))          # any pose and skid depth: only the types matter
    _brake_final_speed(0.5, 0.0, 0.0, 0.1, 0.0, replace(m, dt_s=0.5))


@numba.njit(cache=True, error_model="numpy")
def _judge_kernel(t_c, s, vn, vt, err, q_c, h, vn_target, align_tol, rate_max, vt_max, vn_min,
                  vn_max):   # pragma: no cover - compiled
    """Per candidate, from its contact's upslope offset ``s``, closing speed ``vn``, speed along
    the plate ``vt``, misalignment ``err``, pitch rate ``q_c``: the cost, a sum of squares each
    scaled by its tolerance (1e6 plus the final height ``h`` for one that never reaches the
    plane), and feasibility."""
    k = t_c.shape[0]
    cost, ok = np.empty(k), np.empty(k, np.bool_)
    for j in range(k):
        done = t_c[j] < np.inf
        if done:
            c1, c2, c3 = s[j] / 0.1, vt[j] / 0.3, (vn[j] - vn_target) / 0.25
            c4, c5 = err[j] / align_tol, q_c[j] / rate_max
            cost[j] = c1 * c1 + c2 * c2 + c3 * c3 + c4 * c4 + c5 * c5
        else:
            cost[j] = 1e6 + h[j]
        ok[j] = (done and err[j] <= align_tol and q_c[j] <= rate_max and abs(s[j]) <= 0.35 and vt[j] <= vt_max
                 and vn[j] >= vn_min and vn[j] <= vn_max)
    return cost, ok


def _brake_final_speed(u0: float, th0: float, q0: float, brake: float, hold_s: float, m: FlareModel) -> float:
    """Forward speed once the vehicle is level again after holding ``brake`` pitch for ``hold_s``."""
    g = GRAVITY_M_S2
    th, q, u, t = th0, q0, u0, 0.0
    tt, wt = th0, q0                 # the vehicle's shaped target starts on the body
    args = _response_args(m)
    while t < hold_s + 1.5:
        cmd = brake if t < hold_s else 0.0
        th, q, tt, wt = _pitch_step(th, q, tt, wt, cmd, *args)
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
