"""How the vehicle moves over the last few tenths of a second: a windowed least-squares fit of
mocap positions and attitudes (NED/FRD, SI). Pure.

The estimator's velocity and body rates (gcs.estimation.estimator) are a 10 ms finite
difference smoothed over 25 ms: right for the control cascade, which must not lag, and far
too noisy to tell "still" from "slowly moving". At mocap position noise sigma 2 mm they read
0.2 m/s, at attitude noise 0.3 deg 1 rad/s, on a vehicle held still by the pad. The decisions
that ask "is it still?" (bond recognition, the pull-off test, landed and down-and-still) read
this fit instead: a straight line through the positions of the last ``window_s`` (its slope
is the velocity) and through the attitudes, as rotation vectors relative to the newest one in
its body frame (the slope is the body rate, FRD).

Noise of the fit (white noise sigma per axis, N samples evenly spread over the window, sample
spacing dt): the least-squares slope has sigma / sqrt(S_tt), S_tt = sum (t_i - t_mean)^2 =
N (N^2 - 1) dt^2 / 12. 100 Hz over 0.3 s (N = 31): S_tt = 0.248 s^2, slope sigma = 2.0 sigma
per second. The thresholds built on it are in gcs.estimation.bond. A constant bias (the
mocap's per-body bias) does not change a slope; latency only delays it (capture times are
used, not arrival times).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from gcs.estimation.estimator import Estimate

FIT_WINDOW_S = 0.3          # the window the fit spans (the bond test's 0.3 s)
FIT_MIN_SAMPLES = 10        # fewer accepted samples in it (dropouts, a burst): no fit
FIT_MIN_SPAN_S = 0.2        # and they must span this much of it


@dataclass(frozen=True, slots=True)
class Motion:
    """The vehicle's motion over a window: velocity (NED, m/s) and body rates (FRD, rad/s).
    ``n`` samples over ``span_s``; ``n == 1`` and ``span_s == 0``: the estimate's own values
    (no window to fit)."""
    vel_ned_m_s: np.ndarray
    omega_frd_rad_s: np.ndarray
    n: int
    span_s: float

    @property
    def fitted(self) -> bool:
        return self.span_s > 0.0

    @property
    def speed_m_s(self) -> float:
        return float(np.linalg.norm(self.vel_ned_m_s))

    @property
    def rate_rad_s(self) -> float:
        return float(np.linalg.norm(self.omega_frd_rad_s))


def fit_motion(est: Estimate, window_s: float = FIT_WINDOW_S, min_samples: int = FIT_MIN_SAMPLES,
               min_span_s: float = FIT_MIN_SPAN_S) -> Motion | None:
    """The least-squares slope of position (NED) and attitude (body frame of the newest sample)
    over the estimate's samples of the last ``window_s``; None if fewer than ``min_samples``
    spanning less than ``min_span_s`` are there."""
    h = [x for x in est.history if est.t_s - x[0] <= window_s + 1e-9]
    if len(h) < min_samples:
        return None
    t = np.array([x[0] for x in h])
    span = float(t[-1] - t[0])
    if span < min_span_s:
        return None
    vel, omega = _fit_kernel(t, np.array([x[1] for x in h]), np.array([x[2] for x in h]))
    return Motion(vel, omega, len(h), span)


@numba.njit(cache=True, error_model="numpy")
def _fit_kernel(t, pos, q):   # pragma: no cover - compiled (tests/test_motion.py checks it against NumPy's)
    """The slopes of position (N, 3) and of each attitude q_i (N, 4, w x y z) as the rotation
    vector of conj(q_newest) q_i (the short way round: :func:`contract.frames.rotvecs_between_q`)
    against time (N,): least squares, sum (t_i - t_mean) (y_i - y_mean) / sum (t_i - t_mean)^2.
    Compiled: the same fit in NumPy is 0.3 ms, most of it the overhead of a dozen small calls."""
    n = t.shape[0]
    t_mean = 0.0
    for i in range(n):
        t_mean += t[i]
    t_mean /= n
    w0, x0, y0, z0 = q[n - 1, 0], -q[n - 1, 1], -q[n - 1, 2], -q[n - 1, 3]
    phi = np.empty((n, 3))
    for i in range(n):
        w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        qw = w0 * w - (x0 * x + y0 * y + z0 * z)
        qx = w0 * x + w * x0 + (y0 * z - z0 * y)
        qy = w0 * y + w * y0 + (z0 * x - x0 * z)
        qz = w0 * z + w * z0 + (x0 * y - y0 * x)
        if qw < 0.0:
            qw, qx, qy, qz = -qw, -qx, -qy, -qz
        sn = math.sqrt(qx * qx + qy * qy + qz * qz)
        scale = 2.0 * math.atan2(sn, qw) / sn if sn > 1e-12 else 2.0
        phi[i, 0], phi[i, 1], phi[i, 2] = qx * scale, qy * scale, qz * scale
    stt = 0.0
    vel, omega = np.zeros(3), np.zeros(3)
    pos_mean, phi_mean = np.zeros(3), np.zeros(3)
    for i in range(n):
        for c in range(3):
            pos_mean[c] += pos[i, c]
            phi_mean[c] += phi[i, c]
    for c in range(3):
        pos_mean[c] /= n
        phi_mean[c] /= n
    for i in range(n):
        tc = t[i] - t_mean
        stt += tc * tc
        for c in range(3):
            vel[c] += tc * (pos[i, c] - pos_mean[c])
            omega[c] += tc * (phi[i, c] - phi_mean[c])
    for c in range(3):
        vel[c] /= stt
        omega[c] /= stt
    return vel, omega


def warm_up() -> None:
    """Compile (or load from numba's disk cache) the fit now, not on the first tick that asks
    whether the vehicle is still (the pull-off, mid-flight). gcs.app.runner.Runner calls it."""
    _fit_kernel(np.arange(3.0), np.zeros((3, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (3, 1)))


def motion(est: Estimate) -> Motion:
    """The fit when the estimate has one, else the estimate's own velocity and rates (an estimate
    built by hand, the first samples of a flight, or right after a gap): those are noisier, so a
    stillness test on them only errs towards "moving"."""
    m = fit_motion(est)
    return m if m is not None else Motion(np.asarray(est.vel_ned_m_s), np.asarray(est.omega_frd_rad_s), 1, 0.0)
