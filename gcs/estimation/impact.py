"""Impact and crash detection from the ground station's own data: the mocap estimate of the
helicopter, the pad estimate and the vehicle's geometry. Pure: ``impact_step(state, est, pad,
flags, cfg) -> (state, verdict)``, no I/O, no clock, no text from the vehicle.

Why: a real autopilot does not say "rotor strike". The only crash report the ground station
had was the SITL's STATUSTEXT (``gcs.io.vehicle_events.crash_text``), which no real vehicle
sends. What the SITL judges (``sitl/physics/world.py``: a structure point that is not a skid
touching the pad or the floor, a contact faster than 3 m/s along the surface normal) is, all
of it, geometry and speed that mocap sees too. The rules, each with the reason it reports:

* **strike** (``"rotor disc into the floor"``, ``"tail into the pad"``, ...): a point of the
  rotor disc (its rim sampled every 30 deg, and the hub) or the tail end, placed from the
  estimated pose and the vehicle's geometry, lies more than ``strike_depth_m`` beyond the floor
  or inside the pad's plate (between its surface and ``pad_thickness_m`` behind it, within its
  square), on ``confirm_n`` fresh estimates in a row. The skids may touch anything.
* **hard contact** (``"impact 3.4 m/s into the pad"``): the skid plane (``skid_depth_m``
  below the CG along body z) arrives on the floor or on the pad's plate with a closing speed
  along the surface normal above ``hard_contact_speed_m_s``. Gentle contacts (a landing at
  0.5 m/s, a bond at 1 m/s, a bounce) pass.
* **impact** (``"impact 9.1 g deceleration away from the pad"``): the velocity changes by more
  than ``impact_decel_m_s2`` (over ``decel_window_s``), on ``confirm_n`` estimates in a row,
  while the CG is farther than ``clear_m`` from the pad's plate and the vehicle's lowest point
  farther than ``clear_m`` above the floor: something the mission does not describe was hit.
  Near the plate a hard stop is the Velcro doing its job (a bond stops the vehicle within one
  mocap frame), and on the floor a 2.9 m/s touchdown, which the airframe survives, reads 6.6 g
  in the estimate; there the two rules above judge.
* **tumbling** (``"tumbling 14.2 rad/s"``): |body rate| above ``tumble_rate_rad_s`` for
  ``tumble_hold_s``. The flare's pitch rate is limited to the vehicle file's
  ``pitch_rate_max_rad_s`` (4.5 rad/s for the Eolo Pro); the most seen in a flight the SITL
  judged safe was 7.3 rad/s held for 50 ms (a gust in the flare: a bounce off the pad, 38 deg
  of roll half a metre above the floor, a 1.4 m/s floor contact, recovered:
  docs/reliability.md).
* **tilt** (``"tilt 105 deg from upright"``): the thrust axis more than ``tilt_max_rad``
  from upright for ``tilt_hold_s``: a 90 deg pad bonds at 90 deg, nothing the sequencer flies
  goes beyond it.

The rate-based rules (impact, tumbling) restart after a gap between estimates longer than
``max_gap_s`` and stay quiet for ``settle_s`` after it and after the first estimate: after a
long gap the estimator restarts its velocity from zero (gcs/estimation/estimator.py), which
looks like a jolt.

Detection delay, from the first estimate that shows the event: strike and impact
``confirm_n`` - 1 mocap frames (10 ms at 100 Hz), hard contact none, tumbling
``tumble_hold_s``, tilt ``tilt_hold_s``; the estimate itself lags the truth by the mocap
latency (8 ms in the SITL) and, for velocities and rates, by the estimator's ``tau_s``
(25 ms).

What the runner must pass, once per tick (wiring is not done here):

* ``est``: the helicopter's current ``Estimate`` (``None`` before the first pose). The same
  estimate passed again (no new pose: ``est.t_s`` not newer) changes nothing, so a stale
  mocap freezes the detector instead of confusing it.
* ``pad``: the current ``PadEstimate`` (``None``: no pad, the pad rules are off).
* ``flags``: ``ImpactFlags(watching=..., bonded=...)``. ``watching`` is true in the phases in
  which the rotor may turn and a crash must end the flight: SPOOL_UP, TAKEOFF, HOVER,
  APPROACH, FLARE, ABORT, RECOVER, LAND, FAILSAFE_LAND, LINK_LOST and DISARM; false in
  PREFLIGHT, ARM and DONE. ``bonded`` is the sequencer's own bond recognition (phase BONDED,
  or ``SeqState.bonded``): a bonded vehicle is not judged (as ``_crash_reported`` already
  ignores a crash report once bonded).
* ``cfg``: ``ImpactConfig.for_vehicle(vehicle, pad_size_m)``, built once.

A crash verdict (``ImpactVerdict.crash``) is latched: it is returned on every later tick.
The sequencer should act on it as it does on ``crash_reported`` today (``_crash_reported`` in
GLOBAL_TRANSITIONS: DONE, outcome ``crashed``, interlock low, forced disarm) in the phases
listed for ``watching``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numba
import numpy as np

from contract.frames import GRAVITY_M_S2
from gcs.estimation.estimator import Estimate, PadEstimate


class VehicleGeometry(Protocol):
    """What the detector needs from the vehicle file (``gcs.mission.vehiclefile.Vehicle``)."""
    skid_depth_m: float
    rotor_radius_m: float
    hub_height_m: float
    tail_length_m: float


RIM_POINTS = 12                        # rotor rim sampled every 30 deg (includes fore, aft, left, right)


@dataclass(frozen=True, slots=True)
class ImpactConfig:
    """Geometry and thresholds. Lengths in metres, body FRD from the CG. The geometry is the
    vehicle file's (``skid_depth_m``, ``rotor.radius_m``, ``rotor.hub_height_m``,
    ``tail_length_m``) and the mission's (``pad.size_m``); the thresholds are the detector's."""
    skid_depth_m: float
    rotor_radius_m: float
    hub_height_m: float
    tail_length_m: float
    pad_size_m: float
    floor_down_m: float = 0.0               # NED down of the floor (the mocap origin is on it)
    strike_depth_m: float = 0.005           # a point this far beyond a surface is in it (noise: ~3 mm)
    pad_thickness_m: float = 0.10           # the plate: from its surface to this far behind it
    contact_height_m: float = 0.03          # skid plane this close to a surface: in contact
    hard_contact_speed_m_s: float = 3.0     # closing speed at contact that breaks the airframe
    impact_decel_m_s2: float = 5.0 * GRAVITY_M_S2
    decel_window_s: float = 0.03
    clear_m: float = 0.3                    # CG this far from the plate, lowest point above the floor: "away"
    tumble_rate_rad_s: float = 12.0
    tumble_hold_s: float = 0.05
    tilt_max_rad: float = math.radians(100.0)
    tilt_hold_s: float = 0.1
    confirm_n: int = 2                      # strike and impact: this many fresh estimates in a row
    max_gap_s: float = 0.1                  # a longer gap between estimates restarts the rate rules
    settle_s: float = 0.15                  # ... which then wait this long (6 estimator tau)
    points_frd_m: np.ndarray = field(init=False, repr=False, compare=False)   # (3, N): hub, rim, tail

    def __post_init__(self) -> None:
        a = np.arange(RIM_POINTS) * (2.0 * math.pi / RIM_POINTS)
        r, h = self.rotor_radius_m, self.hub_height_m
        rim = np.stack([r * np.cos(a), r * np.sin(a), np.full(RIM_POINTS, -h)])
        pts = np.column_stack([[0.0, 0.0, -h], rim, [-self.tail_length_m, 0.0, 0.0]])
        object.__setattr__(self, "points_frd_m", pts)

    @classmethod
    def for_vehicle(cls, vehicle: VehicleGeometry, pad_size_m: float, **overrides) -> "ImpactConfig":
        return cls(skid_depth_m=vehicle.skid_depth_m, rotor_radius_m=vehicle.rotor_radius_m,
                   hub_height_m=vehicle.hub_height_m, tail_length_m=vehicle.tail_length_m,
                   pad_size_m=pad_size_m, **overrides)


POINT_NAMES = ("rotor hub",) + ("rotor disc",) * RIM_POINTS + ("tail",)


@dataclass(frozen=True, slots=True)
class ImpactFlags:
    """What the sequencer tells the detector each tick (see the module docstring)."""
    watching: bool
    bonded: bool = False


@dataclass(frozen=True, slots=True)
class ImpactVerdict:
    crash: bool = False
    reason: str = ""
    t_s: float | None = None          # estimate (capture) time of the detection

    def __bool__(self) -> bool:
        return self.crash


NO_IMPACT = ImpactVerdict()


@dataclass(frozen=True, slots=True)
class ImpactState:
    last_t_s: float = -math.inf
    hist_t_s: tuple[float, ...] = ()                 # recent estimate times, oldest first
    hist_vel: tuple[tuple[float, float, float], ...] = ()   # their NED velocities, m/s
    quiet_until_s: float = -math.inf                 # rate rules wait after a gap
    strike_n: int = 0
    decel_n: int = 0
    tumble_since_s: float | None = None
    tilt_since_s: float | None = None
    on_floor: bool = True                            # skid plane on the floor (it starts there)
    on_pad: bool = False
    closing_floor_m_s: float = 0.0                   # closing speed on the previous estimate
    closing_pad_m_s: float = 0.0
    verdict: ImpactVerdict = NO_IMPACT


_NO_PAD_CENTER = np.zeros(3)
_NO_PAD_DCM = np.eye(3)


@numba.njit(cache=True, error_model="numpy")
def _in_pad(pad_dcm, dx, dy, dz):   # pragma: no cover - compiled
    """A NED vector in the pad's axes: pad_dcm^T (dx, dy, dz)."""
    return (pad_dcm[0, 0] * dx + pad_dcm[1, 0] * dy + pad_dcm[2, 0] * dz,
            pad_dcm[0, 1] * dx + pad_dcm[1, 1] * dy + pad_dcm[2, 1] * dz,
            pad_dcm[0, 2] * dx + pad_dcm[1, 2] * dy + pad_dcm[2, 2] * dz)


@numba.njit(cache=True, error_model="numpy")
def _geometry(r, cg, vel, points, skid_depth_m, floor_down_m, contact_height_m, has_pad, pad_center, pad_dcm, half,
              strike_depth_m, pad_thickness_m):   # pragma: no cover - compiled (tests/test_impact.py checks it against NumPy's)
    """The tick's geometry, from the attitude ``r`` (R_ned_from_frd), the CG and its velocity
    (NED): the deepest body point (``points``, (3, N) FRD from the CG) below the floor, its depth
    and the lowest point's height (the skid plane's centre among them), the skid plane on the
    floor; with a pad (``pad_dcm``: its axes, x up the slope, z into the plate), the first body
    point inside the plate (-1: none), the skid plane on the plate, the closing speed into it and
    the CG's distance from the plate's surface rectangle (its three legs: math.hypot of them)."""
    n = points.shape[1]
    sx = cg[0] + skid_depth_m * r[0, 2]
    sy = cg[1] + skid_depth_m * r[1, 2]
    sz = cg[2] + skid_depth_m * r[2, 2]
    floor_i, deepest = 0, -np.inf
    strike_pad = -1
    for i in range(n):
        px = r[0, 0] * points[0, i] + r[0, 1] * points[1, i] + r[0, 2] * points[2, i] + cg[0]
        py = r[1, 0] * points[0, i] + r[1, 1] * points[1, i] + r[1, 2] * points[2, i] + cg[1]
        pz = r[2, 0] * points[0, i] + r[2, 1] * points[1, i] + r[2, 2] * points[2, i] + cg[2]
        if pz > deepest:
            floor_i, deepest = i, pz
        if has_pad and strike_pad < 0:
            lx, ly, lz = _in_pad(pad_dcm, px - pad_center[0], py - pad_center[1], pz - pad_center[2])
            if abs(lx) <= half and abs(ly) <= half and lz > strike_depth_m and lz < pad_thickness_m:
                strike_pad = i
    floor_depth = deepest - floor_down_m
    floor_clear = floor_down_m - max(deepest, sz)
    on_floor = floor_down_m - sz < contact_height_m
    on_pad, closing_pad, pad_dist = False, 0.0, (np.inf, 0.0, 0.0)
    if has_pad:
        s0, s1, s2 = _in_pad(pad_dcm, sx - pad_center[0], sy - pad_center[1], sz - pad_center[2])
        c0, c1, c2 = _in_pad(pad_dcm, cg[0] - pad_center[0], cg[1] - pad_center[1], cg[2] - pad_center[2])
        closing_pad = _in_pad(pad_dcm, vel[0], vel[1], vel[2])[2]        # into the plate: the pad's +z
        on_pad = abs(s0) <= half and abs(s1) <= half and -contact_height_m < s2 < pad_thickness_m
        pad_dist = (max(abs(c0) - half, 0.0), max(abs(c1) - half, 0.0), c2)
    return floor_i, floor_depth, floor_clear, on_floor, strike_pad, on_pad, closing_pad, pad_dist


def warm_up() -> None:
    """Compile (or load from numba's disk cache) the geometry now, not on the first tick that
    watches for a crash. gcs.app.runner.Runner calls it."""
    _geometry(np.eye(3), np.zeros(3), np.zeros(3), np.zeros((3, 2)), 0.1, 0.0, 0.03, True, np.zeros(3), np.eye(3), 0.6,
              0.005, 0.1)


def impact_step(state: ImpactState, est: Estimate | None, pad: PadEstimate | None, flags: ImpactFlags,
                cfg: ImpactConfig) -> tuple[ImpactState, ImpactVerdict]:
    """One tick. Returns the new state and the verdict (latched once a crash is seen)."""
    if state.verdict.crash:
        return state, state.verdict
    if est is None or est.t_s <= state.last_t_s:
        return state, NO_IMPACT
    t = est.t_s
    gap = t - state.last_t_s > cfg.max_gap_s
    quiet_until = t + cfg.settle_s if gap else state.quiet_until_s     # the first estimate too
    vel = est.vel_ned_m_s
    vel_t = (float(vel[0]), float(vel[1]), float(vel[2]))
    if gap:
        hist_t, hist_v = (t,), (vel_t,)
    else:      # the window, plus the one sample just beyond it
        old_t, first = state.hist_t_s, 0
        while first + 1 < len(old_t) and t - old_t[first + 1] >= cfg.decel_window_s - 1e-9:
            first += 1
        hist_t, hist_v = old_t[first:] + (t,), state.hist_vel[first:] + (vel_t,)

    r = est.dcm
    z_body = r[:, 2]
    has_pad = pad is not None
    (floor_i, floor_depth, floor_clear, on_floor, strike_pad, on_pad, closing_pad,
     pad_dist) = _geometry(r, np.asarray(est.pos_ned_m, dtype=float), np.asarray(vel, dtype=float), cfg.points_frd_m,
                           cfg.skid_depth_m, cfg.floor_down_m, cfg.contact_height_m, has_pad,
                           pad.center_ned_m if has_pad else _NO_PAD_CENTER, pad.dcm if has_pad else _NO_PAD_DCM,
                           0.5 * cfg.pad_size_m, cfg.strike_depth_m, cfg.pad_thickness_m)
    pad_dist = math.hypot(*pad_dist)
    closing_floor = vel_t[2]                                 # down is towards the floor

    if not flags.watching or flags.bonded:
        return ImpactState(t, hist_t, hist_v, quiet_until, 0, 0, None, None, on_floor, on_pad,
                           closing_floor, closing_pad), NO_IMPACT

    reason = None
    # strike: a rotor or tail point in the floor or in the plate
    strike_reason = None
    if floor_depth > cfg.strike_depth_m:
        strike_reason = f"{POINT_NAMES[floor_i]} into the floor"
    elif strike_pad >= 0:
        strike_reason = f"{POINT_NAMES[strike_pad]} into the pad"
    strike_n = state.strike_n + 1 if strike_reason else 0
    if strike_n >= cfg.confirm_n:
        reason = strike_reason

    # hard contact: the skids arrive on a surface too fast (closing speed before or at contact)
    if reason is None and on_floor and not state.on_floor:
        v = max(closing_floor, state.closing_floor_m_s)
        if v > cfg.hard_contact_speed_m_s:
            reason = f"impact {v:.1f} m/s into the floor"
    if reason is None and on_pad and not state.on_pad:
        v = max(closing_pad, state.closing_pad_m_s)
        if v > cfg.hard_contact_speed_m_s:
            reason = f"impact {v:.1f} m/s into the pad"

    # impact: a jolt away from the pad
    decel_n = 0
    if t >= quiet_until and len(hist_t) >= 2 and hist_t[-1] - hist_t[0] > 0.5 * cfg.decel_window_s:
        decel = math.dist(hist_v[-1], hist_v[0]) / (hist_t[-1] - hist_t[0])
        if decel > cfg.impact_decel_m_s2 and pad_dist > cfg.clear_m and floor_clear > cfg.clear_m:
            decel_n = state.decel_n + 1
            if reason is None and decel_n >= cfg.confirm_n:
                reason = f"impact {decel / GRAVITY_M_S2:.1f} g deceleration away from the pad"

    # tumbling
    w = est.omega_frd_rad_s
    rate = math.sqrt(float(w @ w))
    tumble_since = None
    if t >= quiet_until and rate > cfg.tumble_rate_rad_s:
        tumble_since = state.tumble_since_s if state.tumble_since_s is not None else t
        if reason is None and t - tumble_since >= cfg.tumble_hold_s - 1e-9:
            reason = f"tumbling {rate:.1f} rad/s"

    # tilt: thrust axis (-z body) against up (-z NED): cos(tilt) = z_body . down
    tilt = math.acos(max(-1.0, min(1.0, float(z_body[2]))))
    tilt_since = None
    if tilt > cfg.tilt_max_rad:
        tilt_since = state.tilt_since_s if state.tilt_since_s is not None else t
        if reason is None and t - tilt_since >= cfg.tilt_hold_s - 1e-9:
            reason = f"tilt {math.degrees(tilt):.0f} deg from upright"

    verdict = NO_IMPACT if reason is None else ImpactVerdict(True, reason, t)
    return ImpactState(t, hist_t, hist_v, quiet_until, strike_n, decel_n, tumble_since, tilt_since, on_floor,
                       on_pad, closing_floor, closing_pad, verdict), verdict
