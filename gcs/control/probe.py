"""The response probe: a pitch doublet flown in the hover before the approach, and the vehicle's
response delay read from it (pure).

The flare planner's pitch model (gcs/control/flare.py) comes from the vehicle file, identified
on other flights. Its delay, from a command leaving the ground station to the pitch moving
in mocap, holds the servos' transport delay, and that differs from airframe to airframe and
from day to day (20-50 ms in the lab world set, docs/worlds.md). A steep pad punishes a
late response: the vehicle meets the plate still rotating
(docs/performance.md, "slope75's misses: what decides them (issue 11, sixth session)").
So, before the approach, the vehicle flies a short pitch doublet about its hover pitch (the
lateral and vertical loops closed, the pitch open loop as in the flare) and the
ground station scores the planner's model with each candidate extra delay against the pitch
mocap measured: the best one is added to the model's delay for the switch and the flare.

A doublet (nose up, then as far nose down, then back) leaves the vehicle close to still where
it started; nose up first, so that it backs away from the pad. Its steps stay well inside
the rate authority (a 15 deg step asks for 2.3 rad/s of the Eolo Pro's 4 rad/s), the regime
the flare's first 0.2 s flies in, where the delay decides the contact.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np

from gcs.control.flare import FlareModel, _pitch_step, _response_args, delay_steps


@dataclass(frozen=True, slots=True)
class ProbeParams:
    """The mission's ``flare.probe_*`` keys (docs/missions.md), SI units and radians."""
    step_rad: float = math.radians(15.0)
    step_s: float = 0.3                # each half of the doublet
    settle_s: float = 0.5              # holding the start pitch after it, still recorded
    # the extra delays scored, added to the vehicle file's (a control tick apart)
    extra_delays_s: tuple[float, ...] = tuple(round(0.01 * i, 2) for i in range(-3, 9))

    @property
    def duration_s(self) -> float:
        return 2.0 * self.step_s + self.settle_s


@dataclass(frozen=True, slots=True)
class ProbeFit:
    extra_delay_s: float          # the best candidate: added to the model's delay
    rms_rad: float                # the pitch residual's rms with it
    samples: int                  # the measurements scored


def probe_pitch_cmd_rad(t_s: float, start_pitch_rad: float, p: ProbeParams) -> float | None:
    """The pitch command ``t_s`` into the probe; None past its end."""
    if t_s < p.step_s:
        return start_pitch_rad + p.step_rad
    if t_s < 2.0 * p.step_s:
        return start_pitch_rad - p.step_rad
    if t_s < p.duration_s:
        return start_pitch_rad
    return None


def fit_extra_delay(pitch_rad, cmds_rad, pitch0_rad: float, pitch_rate0_rad_s: float, m: FlareModel,
                    p: ProbeParams, fresh=None) -> ProbeFit:
    """Score each of ``p.extra_delays_s``: the model ``m`` with that much more delay, started
    from the pitch and pitch rate measured as the probe began (``pitch0_rad``,
    ``pitch_rate0_rad_s``; the vehicle holding that pitch before), fed the commands sent
    (``cmds_rad``, one per control tick of ``m.dt_s``), against the pitch measured one tick
    after each (``pitch_rad``), those of them ``fresh`` says are (by default all: a pitch held
    through a mocap gap is not a measurement). The lowest sum of squares wins; a tie goes to
    the smaller delay. ``samples`` counts the measurements scored."""
    th = np.asarray(pitch_rad, dtype=float)
    cmds = np.asarray(cmds_rad, dtype=float)
    n = min(len(th), len(cmds))
    w = np.ones(n) if fresh is None else np.asarray(fresh, dtype=float)[:n]
    used = int(np.count_nonzero(w))
    if used < 10:
        raise ValueError(f"the probe measured {used} ticks: too few to fit a delay")
    steps = np.array([delay_steps(replace(m, delay_s=max(0.0, m.delay_s + e))) for e in p.extra_delays_s],
                     dtype=np.int64)
    sse = _score_kernel(float(pitch0_rad), float(pitch_rate0_rad_s), cmds[:n], th[:n], w, steps, *_response_args(m))
    best = int(np.argmin(sse))
    return ProbeFit(float(p.extra_delays_s[best]), math.sqrt(float(sse[best]) / used), used)


def warm_up(m: FlareModel, p: ProbeParams = ProbeParams()) -> None:
    """Compile (or load from numba's disk cache) the fit's kernel now: its first call would
    otherwise fall on the tick that ends the probe. gcs.app.runner.Runner calls it."""
    fit_extra_delay(np.zeros(12), np.zeros(12), 0.0, 0.0, m, p)


@numba.njit(cache=True, error_model="numpy")
def _score_kernel(th0, q0, cmds, meas, w, steps, dt, k, qmax, aq, shaped, tc, acc, rmax, ff):   # pragma: no cover - compiled
    """The sum of squared pitch errors, each weighted by ``w``, of the replay with each delay
    (in ticks) of ``steps``."""
    out = np.zeros(steps.shape[0])
    for c in range(steps.shape[0]):
        n = steps[c]
        th, q, tt, wt = th0, q0, th0, q0
        s = 0.0
        for i in range(cmds.shape[0]):
            cmd = cmds[i - n] if i >= n else th0      # before the probe: holding its start pitch
            th, q, tt, wt = _pitch_step(th, q, tt, wt, cmd, dt, k, qmax, aq, shaped, tc, acc, rmax, ff)
            e = th - meas[i]
            s += w[i] * e * e
        out[c] = s
    return out


def probed_model(m: FlareModel, fit: ProbeFit) -> FlareModel:
    """The planner's model with the probe's delay."""
    return replace(m, delay_s=max(0.0, m.delay_s + fit.extra_delay_s))
