"""The identification mission's excitation: a fixed schedule of guidance values (pure).

``gcs identify`` fits the inversion's constants and the attitude response to a flight
(docs/control.md, "Identification: gcs identify"); each needs its own excitation, flown about
the hover point with the hover cascade closed around it so that the vehicle stays put:

* collective doublets (an offset added to the vertical loop's collective): the collective map's
  slope k_coll/m against the hover point's m g;
* climb and descent steps (the vertical velocity command): steady collective against steady
  v_z, the heave damping;
* attitude doublets (an offset added to the planar loop's pitch, then roll): the attitude
  response the flare planner models, its rate limit included for steps past gain x rate_max;
* speed legs forward and back, then right and left (the velocity command on one axis between
  two points leg_m either side of the hover point): the quadratic drags at a steady speed, both
  signs, so that a mean wind cancels.

Every step ends on a hold of the hover point (``Hover`` through ``Excite`` with no offsets).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.control.guidance import Excite


@dataclass(frozen=True, slots=True)
class ExciteParams:
    """The mission's ``excite`` section (docs/missions.md), SI units and radians."""
    collective_step: float = 0.06
    collective_step_s: float = 0.5
    climb_m_s: float = 0.5
    climb_s: float = 1.0
    speed_m_s: float = 2.0
    leg_m: float = 2.0
    attitude_step_rad: float = math.radians(12.0)
    attitude_step_s: float = 0.3
    settle_s: float = 2.0


@dataclass(frozen=True, slots=True)
class Step:
    name: str
    duration_s: float
    guidance: Excite


def schedule(hover_ned_m: np.ndarray, yaw_rad: float, p: ExciteParams) -> tuple[Step, ...]:
    """The steps in order; their durations sum to the EXCITE phase's limit."""
    h = np.asarray(hover_ned_m, dtype=float)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    fwd, right = np.array([c, s, 0.0]), np.array([-s, c, 0.0])

    def hold(name, at=h, t=p.settle_s):
        return Step(name, t, Excite(np.array(at, dtype=float), yaw_rad))

    out = [hold("settle", t=1.0)]
    a, ta = p.collective_step, p.collective_step_s
    for sign in (1.0, -1.0):
        out += [Step("collective doublet", ta, Excite(h, yaw_rad, collective_offset=sign * a)),
                Step("collective doublet", ta, Excite(h, yaw_rad, collective_offset=-sign * a)),
                hold("collective doublet: hold")]
    for sign in (-1.0, 1.0):                  # NED: climb first
        out += [Step("climb step" if sign < 0 else "descent step", p.climb_s,
                     Excite(h, yaw_rad, vel_ned_m_s=(math.nan, math.nan, sign * p.climb_m_s))),
                hold("vertical step: hold")]
    for axis in ("pitch", "roll"):
        for sign in (1.0, -1.0):
            off = sign * p.attitude_step_rad
            kw = {"pitch_offset_rad": off} if axis == "pitch" else {"roll_offset_rad": off}
            out.append(Step(f"{axis} doublet", p.attitude_step_s, Excite(h, yaw_rad, **kw)))
        out.append(hold(f"{axis} doublet: hold"))
    leg_s = 2.0 * p.leg_m / p.speed_m_s
    for name, d in (("forward", fwd), ("lateral", right)):
        start, end = h - p.leg_m * d, h + p.leg_m * d
        v = p.speed_m_s * d
        out += [hold(f"{name} leg: to the start", start, p.settle_s + p.leg_m),
                Step(f"{name} leg", leg_s, Excite(start, yaw_rad, vel_ned_m_s=(v[0], v[1], math.nan))),
                hold(f"{name} leg: stop", end, p.settle_s + 1.0),
                Step(f"{name} leg back", leg_s, Excite(end, yaw_rad, vel_ned_m_s=(-v[0], -v[1], math.nan))),
                hold(f"{name} leg: back to the hover point", h, p.settle_s + p.leg_m)]
    return tuple(out)


def duration_s(steps: tuple[Step, ...]) -> float:
    return float(sum(st.duration_s for st in steps))


def step_at(steps: tuple[Step, ...], t_s: float) -> int | None:
    """Index of the step flown ``t_s`` into the schedule; None past its end."""
    acc = 0.0
    for i, st in enumerate(steps):
        acc += st.duration_s
        if t_s < acc:
            return i
    return None


def reach_ned_m(hover_ned_m: np.ndarray, yaw_rad: float, p: ExciteParams,
                lookahead_s: float = 0.5) -> tuple[np.ndarray, ...]:
    """The points the excitation's corridor look-ahead reaches (the legs' ends and the vertical
    steps' tops and bottoms, plus ``lookahead_s`` at the step's speed: the sequencer's
    corridor_lookahead_s), for the mission's corridor check."""
    h = np.asarray(hover_ned_m, dtype=float)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    reach = p.leg_m + lookahead_s * p.speed_m_s
    dz = np.array([0.0, 0.0, p.climb_m_s * (p.climb_s + lookahead_s)])
    return tuple([h + k * reach * np.array(d) for k in (-1, 1) for d in ((c, s, 0.0), (-s, c, 0.0))]
                 + [h - dz, h + dz])
