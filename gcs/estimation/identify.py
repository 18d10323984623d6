"""Least-squares identification of the inversion's constants from a flown record (pure).

The cascade inverts the paper's model (docs/control.md), whose constants the paper says were
"determined experimentally": the collective map T = k_coll (delta - delta_0), the heave damping
k_zdot and the quadratic drags k_du, k_dv. This module fits them to a record of the estimate
and the commands (``Record``: uniform ticks, as ``gcs identify`` resamples a log's ticks.csv),
each by linear least squares on the model's own equation:

* **Heave and collective map** (the paper's vertical model, as written):

      m v_z' = -k_coll (delta(t - d) - delta_0) cos(theta) cos(phi) + m g - k_zdot v_z

  linear in (k_coll, k_coll delta_0, k_zdot) with m known: regressors
  [-delta_d c, c, -v_z] against m (v_z' - g). ``d`` is the command's delay to the measured
  acceleration (link, servo transport and dynamics, mocap latency), found by minimising the
  residual over a grid. **Identifiability**: dividing by m, the data fix k_coll/m, delta_0 and
  k_zdot/m; gravity (the hover point's k_coll (delta_h - delta_0) = m g) anchors the scale of
  the accelerations, not of the forces, so the mass is not identifiable from a flight and
  k_coll, k_zdot are only as good as the weighed mass the caller gives.
* **Drag** (the paper's planar model, m u' = -T theta - k_du |u| u, written along the body
  axes where the thrust has no component: to first order in the tilt, body-x specific force
  f_x = u' + g theta, so m f_x = -k_du |u| u is the paper's equation with T = m g):

      m f_x = -k_du |u_b| u_b + b_x + c_x theta'' + e_x f_z,   m f_y = -k_dv |v_b| v_b + b_y + c_y phi'' + e_y f_z

  f = R^T (a - g e_3) in body axes from the measured attitude. b is a constant side force
  (the trim's disc tilt against a CG offset, the tail rotor's push) and c theta'' the disc tilt
  that makes the pitch (roll) acceleration (the flapping moment M_a1s a_1): nuisance terms
  estimated with the drag so that they do not leak into it; e f_z a force in proportion to the
  thrust (the trim's disc tilt as the thrust varies, ``fit_drag``). No delay: attitude and
  position come from the same mocap frame. Rows whose filter window sees the attitude swing
  more than 10 deg are left out: there the filtered rotation times the filtered acceleration is
  not the filtered body force (``MAX_SWING_RAD``).

Derivatives come from one Savitzky-Golay filter (``scipy.signal.savgol_filter``) of the
positions and angles, and every other regressor goes through the same filter, so both sides
of each equation are smoothed alike. Standard errors are the least-squares covariance
sigma^2 (X^T X)^-1 inflated by the residuals' autocorrelation (samples 10 ms apart are not
independent; ``_acf_factor``), the derived constants' by the delta method.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

GRAVITY_M_S2 = 9.80665
# The Savitzky-Golay window. The attitude response rings near 3 Hz (gain 37 1/s over a 0.12 s
# lag, docs/control.md): its disc-tilt forces are no part of either model, and a window of half
# a second filters them out (residual 0.05 m/s^2 on the lab SITL against 0.3 at 0.25 s).
WINDOW_S = 0.5


@dataclass(frozen=True, slots=True)
class Record:
    """Uniformly sampled flight data, one row per tick, ``dt_s`` apart; several contiguous
    ``segment`` ids (a gap in the log starts a new one). Shapes (n,) or (n, 3).

    pos_ned_m (n, 3) m; euler_rad (n, 3) roll, pitch, yaw (ZYX) rad; collective (n,) 0..1,
    the command sent that tick; segment (n,) int."""
    dt_s: float
    pos_ned_m: np.ndarray
    euler_rad: np.ndarray
    collective: np.ndarray
    segment: np.ndarray


@dataclass(frozen=True, slots=True)
class Fitted:
    value: float
    se: float          # one standard error, same unit

    def as_dict(self) -> dict:
        return {"value": self.value, "se": self.se}


@dataclass(frozen=True, slots=True)
class HeaveFit:
    k_coll_n: Fitted           # N per unit collective
    zero_thrust: Fitted        # delta_0
    k_zdot_n_s_m: Fitted       # N s/m
    delay_s: float             # command -> measured acceleration
    rms_m_s2: float            # residual of v_z' (acceleration, not force)
    samples: int


@dataclass(frozen=True, slots=True)
class DragFit:
    k: Fitted                  # N s^2/m^2
    bias_n: float
    tilt_n_s2: float           # coefficient of the angular acceleration (disc tilt)
    rms_m_s2: float
    samples: int
    speed_max_m_s: float       # the largest body-axis speed in the data
    thrust_coeff_kg: float = 0.0   # coefficient of f_z + g (f_z the body-z specific force, -T/m): b is at hover


@dataclass(frozen=True, slots=True)
class Smoothed:
    """Savitzky-Golay derivatives of a ``Record``, per row (segments filtered separately)."""
    pos: np.ndarray            # (n, 3) m
    vel: np.ndarray            # (n, 3) m/s
    acc: np.ndarray            # (n, 3) m/s^2
    euler: np.ndarray          # (n, 3) rad
    euler_dd: np.ndarray       # (n, 3) rad/s^2
    collective: np.ndarray     # (n,)
    valid: np.ndarray          # (n,) bool: at least half a window from a segment's ends
    window_s: float = WINDOW_S


def window_samples(window_s: float, dt_s: float) -> int:
    n = int(round(window_s / dt_s))
    return max(5, n + 1 - n % 2)     # odd, at least 5


def smooth(rec: Record, window_s: float = WINDOW_S, polyorder: int = 3) -> Smoothed:
    """One Savitzky-Golay filter over every signal of each segment: value, first and second
    derivative of the positions, value and second derivative of the angles (unwrapped), the
    value of the collective."""
    n = len(rec.collective)
    w = window_samples(window_s, rec.dt_s)
    out = {k: np.full((n, 3), np.nan) for k in ("pos", "vel", "acc", "euler", "euler_dd")}
    coll = np.full(n, np.nan)
    valid = np.zeros(n, dtype=bool)
    for s in np.unique(rec.segment):
        idx = np.flatnonzero(rec.segment == s)
        if len(idx) < 2 * w:
            continue
        p = rec.pos_ned_m[idx]
        e = np.unwrap(rec.euler_rad[idx], axis=0)
        sg = lambda x, d: savgol_filter(x, w, polyorder, deriv=d, delta=rec.dt_s, axis=0)  # noqa: E731
        out["pos"][idx], out["vel"][idx], out["acc"][idx] = sg(p, 0), sg(p, 1), sg(p, 2)
        out["euler"][idx], out["euler_dd"][idx] = sg(e, 0), sg(e, 2)
        coll[idx] = sg(rec.collective[idx], 0)
        v = np.ones(len(idx), dtype=bool)
        v[:w // 2 + 1], v[-(w // 2 + 1):] = False, False
        valid[idx] = v
    return Smoothed(collective=coll, valid=valid, window_s=window_s, **out)


def delayed(x: np.ndarray, segment: np.ndarray, delay_s: float, dt_s: float) -> np.ndarray:
    """``x(t - delay)`` by linear interpolation within each segment; NaN before its start."""
    out = np.full(len(x), np.nan)
    for s in np.unique(segment):
        idx = np.flatnonzero(segment == s)
        t = np.arange(len(idx)) * dt_s
        out[idx] = np.interp(t - delay_s, t, x[idx], left=np.nan)
    return out


def rotation_matrices(euler_rad: np.ndarray) -> np.ndarray:
    """R_ned_from_frd for each row of ZYX (roll, pitch, yaw), shape (n, 3, 3)."""
    r, p, y = euler_rad[:, 0], euler_rad[:, 1], euler_rad[:, 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
        np.stack([-sp, cp * sr, cp * cr], axis=-1),
    ], axis=-2)


def _acf_factor(res: np.ndarray, max_lag: int = 200) -> float:
    """1 + 2 sum of the residuals' autocorrelations up to the first that is not positive:
    how many times the variance of a mean exceeds that of independent samples."""
    r = res - res.mean()
    v = float(r @ r)
    if v <= 0.0 or len(r) < 4:
        return 1.0
    f = 1.0
    for k in range(1, min(max_lag, len(r) // 4)):
        rho = float(r[:-k] @ r[k:]) / v
        if rho <= 0.0:
            break
        f += 2.0 * rho
    return f


def lstsq(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(beta, covariance, residuals) of y = X beta, the covariance inflated by ``_acf_factor``."""
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ beta
    n, k = X.shape
    s2 = float(res @ res) / max(1, n - k)
    cov = s2 * np.linalg.pinv(X.T @ X) * _acf_factor(res)
    return beta, cov, res


def equation_filter(x: np.ndarray, segment: np.ndarray, dt_s: float, window_s: float = WINDOW_S,
                    polyorder: int = 3, integrals: int = 2) -> np.ndarray:
    """``x`` through the filter the acceleration went through: the Savitzky-Golay second
    derivative of its double integral (``integrals`` 2; 1 for a signal whose integral is
    measured, such as v_z, the integral of z). The acceleration is the filter's second
    derivative of the position, whose kernel, seen from the acceleration, is not the plain
    smoothing kernel; filtering every term of the equation with the same kernel keeps the
    equation exact (integration constants are polynomials the second derivative removes)."""
    w = window_samples(window_s, dt_s)
    out = np.full(len(x), np.nan)
    for s in np.unique(segment):
        idx = np.flatnonzero(segment == s)
        if len(idx) < 2 * w:
            continue
        y = np.asarray(x[idx], dtype=float)
        for _ in range(integrals):
            y = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * dt_s)])
        out[idx] = savgol_filter(y, w, polyorder, deriv=2, delta=dt_s)
    return out


def _heave_rows(sm: Smoothed, rec: Record, mass_kg: float, delay_s: float):
    """Regressors and left-hand side of the vertical model for one delay, every term through
    ``equation_filter`` (the acceleration's own filter)."""
    c = np.cos(rec.euler_rad[:, 0]) * np.cos(rec.euler_rad[:, 1])
    dc = delayed(rec.collective, rec.segment, delay_s, rec.dt_s)
    known = np.isfinite(dc)
    dc = np.where(known, dc, rec.collective)
    f = lambda x, k=2: equation_filter(x, rec.segment, rec.dt_s, sm.window_s, integrals=k)  # noqa: E731
    # the filter reaches half a window back: the delayed command known over all of it
    half_s = window_samples(sm.window_s, rec.dt_s) // 2 * rec.dt_s
    ok = sm.valid & (delayed(known.astype(float), rec.segment, half_s, rec.dt_s) == 1.0)
    X = np.column_stack([-f(dc * c), f(c), -f(rec.pos_ned_m[:, 2], 1)])
    y = mass_kg * (sm.acc[:, 2] - GRAVITY_M_S2 * f(np.ones(len(c))))
    ok &= np.all(np.isfinite(X), axis=1) & np.isfinite(y)
    return X[ok], y[ok]


def fit_heave(rec: Record, mass_kg: float, sm: Smoothed | None = None,
              delays_s: np.ndarray | None = None, max_horizontal_speed_m_s: float = 0.5) -> HeaveFit:
    """The collective map and the heave damping (module docstring), the delay on a 5 ms grid
    from 0 to 200 ms. ``mass_kg`` is the weighed mass: k_coll and k_zdot scale with it. Rows
    faster than ``max_horizontal_speed_m_s`` are left out: the paper's vertical model has no
    term for forward flight (the rotor's heave damping acts on the body-axis speed, which a
    tilted vehicle in forward flight has without any vertical speed)."""
    sm = smooth(rec) if sm is None else sm
    slow = np.hypot(sm.vel[:, 0], sm.vel[:, 1]) < max_horizontal_speed_m_s
    sm = Smoothed(sm.pos, sm.vel, sm.acc, sm.euler, sm.euler_dd, sm.collective, sm.valid & slow, sm.window_s)
    delays_s = np.arange(0.0, 0.2001, 0.005) if delays_s is None else delays_s
    best = None
    for d in delays_s:
        X, y = _heave_rows(sm, rec, mass_kg, float(d))
        beta, *_ = np.linalg.lstsq(X, y, rcond=None)
        rss = float(np.sum((y - X @ beta) ** 2)) / len(y)
        if best is None or rss < best[0]:
            best = (rss, float(d))
    d = best[1]
    X, y = _heave_rows(sm, rec, mass_kg, d)
    beta, cov, res = lstsq(X, y)
    k, kd0, kz = beta
    d0 = kd0 / k
    g = np.array([-kd0 / k ** 2, 1.0 / k, 0.0])
    return HeaveFit(Fitted(float(k), math.sqrt(cov[0, 0])), Fitted(float(d0), math.sqrt(float(g @ cov @ g))),
                    Fitted(float(kz), math.sqrt(cov[2, 2])), d,
                    float(np.sqrt(np.mean(res ** 2))) / mass_kg, len(y))


def body_specific_force(sm: Smoothed, rec: Record) -> tuple[np.ndarray, np.ndarray]:
    """(f, v) in body axes (FRD), each (n, 3): f = R^T (a - g e_3), v = R^T v_ned, with the
    rotation's elements through ``equation_filter`` (the acceleration's own kernel), so that
    g R^T e_3, which carries the tilt, is filtered exactly as the acceleration it balances."""
    R = rotation_matrices(rec.euler_rad)
    RF = np.empty_like(R)
    for i in range(3):
        for j in range(3):
            RF[:, i, j] = equation_filter(R[:, i, j], rec.segment, rec.dt_s, sm.window_s)
    vF = np.column_stack([equation_filter(rec.pos_ned_m[:, k], rec.segment, rec.dt_s, sm.window_s, integrals=1)
                          for k in range(3)])
    return (np.einsum("nji,nj->ni", RF, sm.acc) - GRAVITY_M_S2 * RF[:, 2, :],
            np.einsum("nji,nj->ni", RF, vF))


# The drag fit's rows: the attitude's swing (max - min of the fitted axis's raw angle) over the
# filter's window at most this. The body force is the filtered rotation times the filtered
# acceleration, which is not the filtered body force while both change within the window: in
# the legs' starts and stops (pitch swinging 35 to 40 deg in 0.3 s at 5 to 6 m/s^2) that error
# is 0.1 to 0.3 N, more than the drag itself (0.05 N at 2 m/s), and of the sign of the speed,
# so that it took 12 to 40 % off k_du (docs/control.md, Identification).
MAX_SWING_RAD = math.radians(10.0)


def fit_drag(rec: Record, mass_kg: float, axis: int, sm: Smoothed | None = None,
             min_speed_m_s: float = 0.0, max_swing_rad: float = MAX_SWING_RAD) -> DragFit:
    """k_du (``axis`` 0, body x against the pitch acceleration) or k_dv (``axis`` 1, body y
    against the roll acceleration), module docstring, with one more nuisance term: e f_z, a
    force in proportion to the thrust (f_z the body-z specific force, -T/m), which the trim's
    disc tilt (a CG offset's, a side force's) makes and a constant b cannot when the thrust
    varies, as it does in the climbs and the legs' turns; a mocap body frame tilted from the
    shaft makes the same term. Rows slower than ``min_speed_m_s`` on the axis are left out
    (they carry no drag, only the trim's noise), and rows whose window sees the attitude swing
    more than ``max_swing_rad`` (``MAX_SWING_RAD``: the filtered product's error)."""
    sm = smooth(rec) if sm is None else sm
    f, v = body_specific_force(sm, rec)
    ang = sm.euler_dd[:, 1] if axis == 0 else sm.euler_dd[:, 0]
    u = v[:, axis]
    ok = sm.valid & np.isfinite(f[:, axis]) & np.isfinite(u) & (np.abs(u) >= min_speed_m_s)
    ok &= swing_rad(rec, 1 if axis == 0 else 0, sm.window_s) <= max_swing_rad
    X = np.column_stack([-np.abs(u) * u, np.ones_like(u), ang, f[:, 2] + GRAVITY_M_S2])[ok]   # b: at hover
    y = mass_kg * f[ok, axis]
    beta, cov, res = lstsq(X, y)
    return DragFit(Fitted(float(beta[0]), math.sqrt(cov[0, 0])), float(beta[1]), float(beta[2]),
                   float(np.sqrt(np.mean(res ** 2))) / mass_kg, int(ok.sum()), float(np.max(np.abs(u[ok]))),
                   float(beta[3]))


def swing_rad(rec: Record, angle: int, window_s: float = WINDOW_S) -> np.ndarray:
    """Max minus min of ``rec.euler_rad[:, angle]`` over the filter's window centred on each row
    (within its segment; NaN where the window leaves it)."""
    w = window_samples(window_s, rec.dt_s)
    out = np.full(len(rec.segment), np.nan)
    for s in np.unique(rec.segment):
        idx = np.flatnonzero(rec.segment == s)
        if len(idx) < w:
            continue
        win = np.lib.stride_tricks.sliding_window_view(np.unwrap(rec.euler_rad[idx, angle]), w)
        out[idx[w // 2:len(idx) - w // 2]] = win.max(axis=1) - win.min(axis=1)
    return out


def resample(t_s: np.ndarray, columns: dict[str, np.ndarray], dt_s: float = 0.01,
             max_gap_s: float = 0.05) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Logged ticks (``t_s`` increasing, possibly with gaps) onto a uniform grid ``dt_s`` apart,
    split where two ticks are more than ``max_gap_s`` apart: (columns, segment ids)."""
    t_s = np.asarray(t_s, dtype=float)
    breaks = np.flatnonzero(np.diff(t_s) > max_gap_s) + 1
    bounds = np.concatenate([[0], breaks, [len(t_s)]])
    out = {k: [] for k in columns}
    seg = []
    for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        if b - a < 2:
            continue
        grid = np.arange(t_s[a], t_s[b - 1] + 1e-9, dt_s)
        for k, x in columns.items():
            x = np.asarray(x, dtype=float)
            if x.ndim == 1:
                out[k].append(np.interp(grid, t_s[a:b], x[a:b]))
            else:
                out[k].append(np.column_stack([np.interp(grid, t_s[a:b], x[a:b, j]) for j in range(x.shape[1])]))
        seg.append(np.full(len(grid), i))
    if not seg:
        return {k: np.zeros((0,) + np.asarray(x).shape[1:]) for k, x in columns.items()}, np.zeros(0, dtype=int)
    return {k: np.concatenate(v) for k, v in out.items()}, np.concatenate(seg)
