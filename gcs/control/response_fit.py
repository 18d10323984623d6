"""Fit the flare planner's pitch model to a flight: the vehicle file's ``attitude_response``.

A lab finds these numbers by flying, logging the attitude targets sent and the attitude mocap
saw, and fitting the planner's own pitch model (gcs/control/flare.py, ``_pitch_step``: the
vehicle's shaping, an onboard P loop with the target rate fed forward, a rate limit, a
first-order rate lag and a transport delay) to the record, in windows started from the
measured pitch and pitch rate, as the planner starts its predictions. The delay is fitted on a
grid of whole control ticks, the rest by least squares (``scipy.optimize.least_squares``).
Used by ``gcs identify`` (the EXCITE phase of an identification mission) and by
tools/identify_attitude.py (the approach and flare of landing flights).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from gcs.control.flare import FlareModel, _pitch_step, _response_args, delay_steps

COLUMNS = ("t_s", "pitch_rad", "q_rad_s", "pitch_cmd_rad")


@dataclass(frozen=True, slots=True)
class ResponseFit:
    gain_per_s: float
    rate_lag_s: float
    pitch_rate_max_rad_s: float
    delay_s: float
    rms_rad: float                 # pitch, over the prediction windows
    se: tuple[float, float, float]  # standard errors of the three fitted by least squares
    windows: int


def segment(rows: list[dict], phases: tuple[str, ...], t_end_s: float = math.inf) -> dict[str, np.ndarray] | None:
    """The ticks (``ticks.csv`` rows as dicts) of ``phases`` before ``t_end_s`` (a first pad
    contact), as arrays of ``COLUMNS``; None with fewer than 50."""
    keep = [r for r in rows if r["phase"] in phases and r["pitch_rad"] and float(r["t_s"]) < t_end_s]
    if len(keep) < 50:
        return None
    return {k: np.array([float(r[k]) for r in keep]) for k in COLUMNS}


def replay(th0: float, q0: float, hist: list[float], cmds: np.ndarray, m: FlareModel) -> list[float]:
    """The model's pitch after each recorded command (the vehicle acts on each ``m.delay_s``
    late), started from the measured pitch and rate, its shaped target on the body."""
    n = delay_steps(m)
    queue = ([hist[0] if hist else th0] * n + list(hist))[-n:] if n else []
    args = _response_args(m)
    th, q, tt, wt, out = th0, q0, th0, q0, []
    for c in cmds:
        queue.append(float(c))
        th, q, tt, wt = _pitch_step(th, q, tt, wt, queue.pop(0), *args)
        out.append(th)
    return out


def residuals(seg: dict[str, np.ndarray], m: FlareModel, window: int, stride: int) -> np.ndarray:
    """Predicted minus measured pitch over windows of ``window`` ticks every ``stride`` ticks."""
    th, q, cmd = seg["pitch_rad"], seg["q_rad_s"], seg["pitch_cmd_rad"]
    out = []
    for i0 in range(20, len(th) - window, stride):
        hist = list(cmd[max(0, i0 - 20):i0])
        path = replay(th[i0], q[i0], hist, cmd[i0:i0 + window], m)
        out.append(np.asarray(path) - th[i0 + 1:i0 + 1 + window])
    return np.concatenate(out) if out else np.zeros(0)


def rms(segs: list[dict], m: FlareModel, window: int, stride: int = 5) -> float:
    return float(np.sqrt(np.mean(np.concatenate([residuals(s, m, window, stride) for s in segs]) ** 2)))


def fit_response(segs: list[dict], m0: FlareModel, window: int, stride: int = 5,
                 delays_s: list[float] | None = None) -> ResponseFit:
    """Gain, rate lag and rate limit by least squares for each delay of the grid (whole ticks,
    0 to 120 ms by default); the delay with the least residual wins."""
    delays_s = [i * m0.dt_s for i in range(0, 13)] if delays_s is None else delays_s
    best = None
    for d in delays_s:
        def f(x, d=d):
            m = replace(m0, attitude_gain_per_s=x[0], rate_lag_s=x[1], pitch_rate_max_rad_s=x[2], delay_s=d)
            return np.concatenate([residuals(s, m, window, stride) for s in segs])
        r = least_squares(f, [m0.attitude_gain_per_s, m0.rate_lag_s, m0.pitch_rate_max_rad_s],
                          bounds=([1.0, 0.005, 1.0], [60.0, 0.5, 20.0]), x_scale=[5.0, 0.02, 1.0])
        e = float(np.sqrt(np.mean(r.fun ** 2)))
        if best is None or e < best[0]:
            best = (e, d, r)
    e, d, r = best
    # windows overlap and samples in a window are correlated: the covariance counts one
    # independent residual per window (a conservative reading)
    n_win = max(1, len(r.fun) // window)
    s2 = float(r.fun @ r.fun) / max(1, n_win - 3) / window
    try:
        cov = np.linalg.pinv(r.jac.T @ r.jac) * s2 * window
        se = tuple(float(math.sqrt(max(0.0, cov[i, i]))) for i in range(3))
    except np.linalg.LinAlgError:
        se = (math.nan,) * 3
    return ResponseFit(float(r.x[0]), float(r.x[1]), float(r.x[2]), d, e, se, n_win)
