"""Fit the flare planner's pitch model to a flight: the vehicle file's ``attitude_response``.

A lab finds these numbers by flying, logging the attitude targets sent and the attitude mocap
saw, and fitting the planner's own pitch model (gcs/control/flare.py, ``_pitch_step``: the
vehicle's shaping, an onboard P loop with the target rate fed forward through a gain, a rate
limit, a first-order rate lag and a transport delay) to the record, in windows started from the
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
    se: tuple[float, ...]          # standard errors of those fitted by least squares, in this order
    windows: int
    rate_ff_gain: float = 1.0


def segment(rows: list[dict], phases: tuple[str, ...], t_end_s: float = math.inf) -> dict[str, np.ndarray] | None:
    """The ticks (``ticks.csv`` rows as dicts) of ``phases`` before ``t_end_s`` (a first pad
    contact), as arrays of ``COLUMNS``; None with fewer than 50."""
    keep = [r for r in rows if r["phase"] in phases and r["pitch_rad"] and float(r["t_s"]) < t_end_s]
    if len(keep) < 50:
        return None
    return {k: np.array([float(r[k]) for r in keep]) for k in COLUMNS}


def replay(th0: float, q0: float, hist: list[float], cmds: np.ndarray, m: FlareModel,
           rates: list | None = None) -> list[float]:
    """The model's pitch after each recorded command (the vehicle acts on each ``m.delay_s``
    late), started from the measured pitch and rate, its shaped target on the body; its pitch
    rates are appended to ``rates`` when given."""
    n = delay_steps(m)
    queue = ([hist[0] if hist else th0] * n + list(hist))[-n:] if n else []
    args = _response_args(m)
    th, q, tt, wt, out = th0, q0, th0, q0, []
    for c in cmds:
        queue.append(float(c))
        th, q, tt, wt = _pitch_step(th, q, tt, wt, queue.pop(0), *args)
        out.append(th)
        if rates is not None:
            rates.append(q)
    return out


def errors(seg: dict[str, np.ndarray], m: FlareModel, window: int, stride: int,
           tail: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Predicted minus measured pitch, and pitch rate, over windows of ``window`` ticks every
    ``stride`` ticks; with ``tail``, only the windows that start in the segment's last ``tail``
    ticks (a flare's last moments before contact, cut short at the segment's end)."""
    th, q, cmd = seg["pitch_rad"], seg["q_rad_s"], seg["pitch_cmd_rad"]
    n, e_th, e_q = len(th), [], []
    starts = range(20, n - window, stride) if tail is None else range(max(20, n - tail), n - 5, stride)
    for i0 in starts:
        w = min(window, n - 1 - i0)
        rates: list[float] = []
        path = replay(th[i0], q[i0], list(cmd[max(0, i0 - 20):i0]), cmd[i0:i0 + w], m, rates)
        e_th.append(np.asarray(path) - th[i0 + 1:i0 + 1 + w])
        e_q.append(np.asarray(rates) - q[i0 + 1:i0 + 1 + w])
    if not e_th:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(e_th), np.concatenate(e_q)


def residuals(seg: dict[str, np.ndarray], m: FlareModel, window: int, stride: int, tail: int | None = None,
              rate_weight_s: float = 0.0) -> np.ndarray:
    """The pitch errors of :func:`errors` and, with ``rate_weight_s``, its pitch-rate errors
    times that weight (rad per rad/s): the least-squares residual."""
    e_th, e_q = errors(seg, m, window, stride, tail)
    return np.concatenate([e_th, rate_weight_s * e_q]) if rate_weight_s else e_th


def rms(segs: list[dict], m: FlareModel, window: int, stride: int = 5, tail: int | None = None) -> float:
    """The pitch's rms error over the windows of :func:`errors`."""
    return float(np.sqrt(np.mean(np.concatenate([errors(s, m, window, stride, tail)[0] for s in segs]) ** 2)))


def rate_rms(segs: list[dict], m: FlareModel, window: int, stride: int = 5, tail: int | None = None) -> float:
    """The pitch rate's rms error over the same windows."""
    return float(np.sqrt(np.mean(np.concatenate([errors(s, m, window, stride, tail)[1] for s in segs]) ** 2)))


def fit_response(segs: list[dict], m0: FlareModel, window: int, stride: int = 5,
                 delays_s: list[float] | None = None, fit_ff: bool = False, tail: int | None = None,
                 rate_weight_s: float = 0.0) -> ResponseFit:
    """Gain, rate lag and rate limit (and with ``fit_ff`` the rate feedforward's gain) by least
    squares for each delay of the grid (whole ticks, 0 to 120 ms by default); the delay with
    the least residual wins. ``tail``: fit only the windows of :func:`errors`' tail;
    ``rate_weight_s``: fit the pitch rate too, at that weight (:func:`residuals`)."""
    delays_s = [i * m0.dt_s for i in range(0, 13)] if delays_s is None else delays_s
    best = None
    x0, lo, hi, scale = ([m0.attitude_gain_per_s, m0.rate_lag_s, m0.pitch_rate_max_rad_s], [1.0, 0.005, 1.0],
                         [60.0, 0.5, 20.0], [5.0, 0.02, 1.0])
    if fit_ff:
        x0, lo, hi, scale = x0 + [m0.rate_ff_gain], lo + [0.0], hi + [3.0], scale + [0.2]
    for d in delays_s:
        def f(x, d=d):
            m = replace(m0, attitude_gain_per_s=x[0], rate_lag_s=x[1], pitch_rate_max_rad_s=x[2], delay_s=d,
                        rate_ff_gain=x[3] if fit_ff else m0.rate_ff_gain)
            return np.concatenate([residuals(s, m, window, stride, tail, rate_weight_s) for s in segs])
        r = least_squares(f, x0, bounds=(lo, hi), x_scale=scale)
        e = float(np.sqrt(np.mean(r.fun ** 2)))
        if best is None or e < best[0]:
            best = (e, d, r)
    e, d, r = best
    # windows overlap and samples in a window are correlated: the covariance counts one
    # independent residual per window (a conservative reading)
    n_win, k = max(1, len(r.fun) // window), len(r.x)
    s2 = float(r.fun @ r.fun) / max(1, n_win - k) / window
    try:
        cov = np.linalg.pinv(r.jac.T @ r.jac) * s2 * window
        se = tuple(float(math.sqrt(max(0.0, cov[i, i]))) for i in range(k))
    except np.linalg.LinAlgError:
        se = (math.nan,) * k
    return ResponseFit(float(r.x[0]), float(r.x[1]), float(r.x[2]), d, e, se, n_win,
                       float(r.x[3]) if fit_ff else m0.rate_ff_gain)
