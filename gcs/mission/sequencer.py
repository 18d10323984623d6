"""The mission sequencer: an explicit state machine, one pure transition function.

    PREFLIGHT -> ARM -> SPOOL_UP -> TAKEOFF -> HOVER -> APPROACH -> FLARE -> ABORT
        ABORT -> BONDED -> DISARM -> DONE                     (held against the pull-off: rotor down, disarm)
        ABORT -> RECOVER -> HOVER -> LAND -> DISARM -> DONE    (missed: recover in the corridor)
        ABORT -> DISARM -> DONE                               (pull-off undecided: the safe state)
        FLARE -> RECOVER                                      (every plan misses the plate, or it slides
                                                               off it: no pull-off, fly away now)
    hover-only missions: HOVER -> LAND -> DISARM -> DONE
    identification missions: HOVER -> EXCITE -> LAND -> DISARM -> DONE
    with a response probe: HOVER -> PROBE -> HOVER -> APPROACH (the pitch doublet that reads the
                           vehicle's response delay; gcs/control/probe.py)
    failsafes: any flight phase -> FAILSAFE_LAND (mocap lost) | LINK_LOST (no heartbeat) -> DONE;
               a predicted corridor breach -> ABORT (approach) or RECOVER (elsewhere)

``step(state, inputs, cfg) -> (state, output)``: the output holds the guidance for the
control cascade this tick, the link requests to issue, and the events to log. The abort
runs after every flare, whether or not the vehicle touched down, as in the paper: it is a
pull-off test (``_abort``). DONE is absorbing.

Every phase ends: each has a limit in simulated time (``phase_limit_s``) and a defined exit
to a safer phase when it is reached, and a recovery is entered at most ``max_recoveries``
times, so from any phase and any inputs DONE comes within ``flight_limit_s`` (docs/control.md,
"Every phase ends").

This module owns the phases, the transitions between them and the reasons for them. A tick
flows down once: ``step`` resolves the tick's geometry (``situation``: the pad frame, the CG's
height above the touchdown plane, the alignment with the pad, the corridor margins now and
ahead), tries the global transitions in order (crash detected, link lost, mocap lost,
corridor breach predicted), and if none is taken calls the current phase's handler from
``HANDLERS``. Every handler is a small pure function ``(state, inputs, cfg, situation) ->
(state, output)``. What they call lives in the layers below: pad geometry in
gcs.estimation.pad_frame, bond recognition in gcs.estimation.bond, the glide line in
gcs.control.approach, the brakes in gcs.control.brake, the flare planner in gcs.control.flare.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Callable

import numpy as np

from contract.frames import GRAVITY_M_S2

from gcs.control.approach import glide_angle_rad, glide_z
from gcs.control.brake import BrakePlan, brake_here, brake_plan
from gcs.control.cascade import first_order
from gcs.control.corridor import Corridor
from gcs.control.excitation import Step as ExciteStep, duration_s as excite_duration_s, step_at
from gcs.control.flare import FlareModel, FlarePlan, plan_flare
from gcs.control.probe import ProbeFit, ProbeParams, fit_extra_delay, probe_pitch_cmd_rad, probed_model
from gcs.control.guidance import (Approach, Brake, Excite, Flare, Guidance, Hover, Idle, Land,  # noqa: F401
                                  OpenLoopAttitude, Silent)
from gcs.mission.checks import measured_pad_problem
from gcs.estimation.bond import is_still, moving_away, on_pad, sliding
from gcs.estimation.estimator import Estimate, PadEstimate
from gcs.estimation.motion import motion
from gcs.estimation.pad_frame import PadFrame, alignment_rad, along_plane, height_above_plane_m, pad_frame


class Phase(str, enum.Enum):
    PREFLIGHT = "PREFLIGHT"
    ARM = "ARM"
    SPOOL_UP = "SPOOL_UP"
    TAKEOFF = "TAKEOFF"
    HOVER = "HOVER"
    APPROACH = "APPROACH"
    EXCITE = "EXCITE"                     # identification: the excitation schedule (gcs/control/excitation.py)
    PROBE = "PROBE"                       # the pitch doublet before the approach (gcs/control/probe.py)
    FLARE = "FLARE"
    ABORT = "ABORT"
    BONDED = "BONDED"
    RECOVER = "RECOVER"
    LAND = "LAND"
    FAILSAFE_LAND = "FAILSAFE_LAND"       # mocap lost: open-loop brake, then the vehicle's LAND mode
    LINK_LOST = "LINK_LOST"               # no vehicle heartbeat: silent, watch it land itself
    DISARM = "DISARM"
    DONE = "DONE"


class AbortReason(str, enum.Enum):
    NONE = "none"
    LANDING_SEQUENCE = "landing_sequence"   # the abort that always follows the flare (paper)
    OPERATOR = "operator"
    CORRIDOR = "corridor"
    MOCAP_LOST = "mocap_lost"
    LINK_LOST = "link_lost"
    LOW_BATTERY = "low_battery"
    TAKEOFF_TIMEOUT = "takeoff_timeout"
    PREFLIGHT = "preflight"
    NO_FLARE_SOLUTION = "no_flare_solution"
    PAD_CHECK = "pad_check"                 # the measured pad is not where the approach can land on it
    MISSED = "missed"                       # moving away from the pad before any contact
    CRASH = "crash"


class Outcome(str, enum.Enum):
    """How the flight ended, set on DONE. A str enum that equals, hashes and prints as its value
    (str(), f-strings and json alike, on every Python the project supports: 3.11 formats a
    mixed-in enum as "Outcome.BONDED" unless told otherwise), so the summary, the console line
    and the dashboard show the plain word, as they did when it was a str."""
    LANDED = "landed"
    BONDED = "bonded"
    ABORTED = "aborted"
    CRASHED = "crashed"
    FAILSAFE = "failsafe"

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


class Request(str, enum.Enum):
    MODE_GUIDED = "mode_guided"
    MODE_LAND = "mode_land"
    ARM = "arm"
    DISARM = "disarm"
    FORCE_DISARM = "force_disarm"
    INTERLOCK_HIGH = "interlock_high"
    INTERLOCK_LOW = "interlock_low"
    SET_PARAMS = "set_params"           # the vehicle parameters the mission relies on (GUID_TIMEOUT)
    REQUEST_STREAMS = "request_streams"  # the telemetry streams that do not arrive (gcs.io.streams)


# ------------------------------------------------------------------ config, inputs, state
@dataclass(frozen=True, slots=True)
class SequencerConfig:
    hover_pos_ned_m: np.ndarray
    hover_yaw_rad: float
    hold_s: float
    tolerance_m: float
    recover_pos_ned_m: np.ndarray
    corridor: Corridor
    pad_nominal_center_ned_m: np.ndarray | None
    pad_nominal_pitch_rad: float | None
    approach_speed_m_s: float
    x_switch_m: float | None
    closed_loop_flare: bool
    flare_tau_s: float
    flare_max_s: float
    flare_model: FlareModel
    skid_depth_m: float
    zero_thrust_collective: float
    takeoff_timeout_s: float
    hover_collective: float               # from the vehicle file's collective map (no default: a vehicle constant)
    preflight_timeout_s: float = 30.0
    spool_timeout_s: float = 15.0         # past the run-up estimate (or without one): give up, disarm
    # ArduCopter engages the motor interlock no earlier than ARMING_DELAY_SEC (2 s) after arming
    # (motors.cpp, motors_output: ``interlock = armed && !ap.in_arming_delay && ...``): the
    # autopilot's run-up estimate starts then at the earliest
    arming_delay_s: float = 2.0
    spool_margin_s: float = 0.5           # past the autopilot's run-up estimate before take-off is asked
    interlock_settle_s: float = 0.3       # interlock low requested this long before the ARM
    liftoff_h_m: float = 0.05             # skids this far off the floor (mocap): the vehicle is flying
    liftoff_thrust_start: float = 0.85    # take-off thrust ramp on the ground, in weights: start ..
    liftoff_thrust_max: float = 1.3       # .. most (the vehicle file's weight may be off)
    liftoff_thrust_per_s: float = 0.25    # weights per second
    takeoff_climb_m_s: float = 0.8        # the altitude target rises at this rate after lift-off (vz_max)
    glide_rad: float | None = None
    switch_offset_tol_m: float = 0.15     # switch only when the predicted contact is this near the centre,
    late_switch_contact_s: float = 0.6    # .. or anywhere a feasible plan reaches (inside 0.35 m) this near the pad:
                                          # waiting longer leaves only the softest contact (go_around_contact_s)
    # .. and the vehicle this near the pad's centre line, drifting across it no faster than this
    # (the flare is planned in the approach's vertical plane: a lateral error flies into the flare
    # unchanged, and a rotor over the plate's side edge strikes it)
    switch_lateral_tol_m: float = 0.2
    switch_lateral_speed_m_s: float = 0.5
    off_line_abort_contact_s: float = 0.9   # still off the line this near the pad: abort while the brake can stop
    go_around_contact_s: float = 0.4      # no flare solution this close to the pad: the softest contact
    off_plate_ticks: int = 3              # re-plans in a row missing the plate before the flare is called missed
    contact_h_m: float = 0.03             # CG this close to the touchdown plane counts as contact
    missed_speed_m_s: float = 0.2         # receding from the pad faster than this in the flare: missed
    brake_tilt_rad: float = math.radians(40.0)
    approach_accel_m_s2: float = 4.0
    recover_hold_s: float = 2.0
    landing_descent_m_s: float = 0.4
    link_timeout_s: float = 3.0
    request_retry_s: float = 2.0
    bonded_settle_s: float = 0.5
    corridor_lookahead_s: float = 0.5
    link_lost_watch_s: float = 60.0
    disarm_force_after_s: float = 10.0    # DISARM refused this long with the vehicle still: force it
    brake_decel_m_s2: float = 6.0
    survey_tolerance_m: float = 0.3       # the measured pad this far from its survey: no approach
    survey_tolerance_rad: float = math.radians(5.0)
    # the abort's pull-off test: a thrust of pull_weights weights along the thrust axis, pitched
    # as the pad up to pull_tilt_max_rad; bonded when still after pull_min_s of it, missed when it
    # moves away; undecided at pull_max_s: the safe state. docs/control.md,
    # "After the flare: bond recognition and the pull-off test"
    pull_weights: float = 1.3
    pull_tilt_max_rad: float = math.radians(40.0)
    pull_min_s: float = 0.5
    pull_max_s: float = 1.0
    slide_check_after_s: float = 0.12     # FLARE, at the plane: the Velcro holds within this, or it slides
    # (longer than the slide's 0.1 s fit, so that the fit holds no sample of the approach)
    # FLARE, the first tick at the plane: faster than this along the plate, the Velcro will not
    # hold (it takes 1.0 m/s, docs/model.md; the estimate has read 0.1 to 0.3 m/s under the truth
    # there) and waiting for the slide costs the height a steep pad's recovery needs
    contact_slide_speed_m_s: float = 0.85
    steep_pad_rad: float = math.radians(45.0)   # from here gravity slides an unheld vehicle off the plate
    abort_brake_s: float = 0.6            # ABORT in the air: brake this long for the pad to be reached, then RECOVER
    # the limits of the phases that had none (docs/control.md, "Every phase ends")
    arm_timeout_s: float = 20.0
    runup_max_s: float = 60.0             # a run-up estimate longer than this is taken as this
    approach_max_s: float = 20.0
    recover_max_s: float = 20.0
    recover_stuck_s: float = 1.0          # RECOVER: on the pad and still this long: attached, rotor down
    max_recoveries: int = 3
    pad_half_size_m: float = 0.6          # half the plate's side (the mission's pad.size_m): "on the pad" is over it
    land_max_s: float = 40.0
    disarm_max_s: float = 30.0
    failsafe_max_s: float = 60.0
    # identification missions (the mission's excite section): the schedule flown after the hover
    excitation: tuple[ExciteStep, ...] = ()
    # closed-loop landings: the response probe flown in the hover before the approach (None: none)
    probe: ProbeParams | None = None
    # a probe tick whose estimate's latest mocap sample is older than this is no measurement
    # (100 Hz mocap, 10 ms of latency: three frames lost in a row)
    probe_sample_age_max_s: float = 0.035

    @property
    def has_pad(self) -> bool:
        return self.pad_nominal_center_ned_m is not None


@dataclass(frozen=True, slots=True)
class Inputs:
    t_s: float
    est: Estimate | None
    est_fresh: bool
    pad: PadEstimate | None
    link_ok: bool
    armed: bool
    guided: bool
    landed: bool
    # the autopilot's rotor run-up estimate (ArduPilot max(H_RSC_RUNUP_TIME, H_RSC_RAMP_TIME + 1)),
    # None when the vehicle reports none: then the RPM alone says when the rotor is up
    runup_s: float | None = None
    # RPM at >= 97 % of the governed speed; None when no RPM sensor streams (ArduPilot sends RPM
    # only with RPM1_TYPE set): a reading confirms the run-up, its absence does not block it
    rpm_ok: bool | None = None
    operator_abort: bool = False
    crash: str | None = None             # the impact detector's reason (gcs.estimation.impact), None: no crash
    battery_low: bool = False
    dt_s: float = 0.01
    mocap_rate_ok: bool = True
    params_ok: bool = True
    params_missing: tuple[str, ...] = ()   # what is wrong with them, "GUID_OPTIONS reads 1, needs bits 8 set: ..."
    link_fresh: bool = True              # vehicle telemetry younger than link_stale_s
    streams_missing: tuple[str, ...] = ()  # requested streams short of their rate, "RPM 0.0 Hz of 5 Hz"


@dataclass(frozen=True, slots=True)
class SeqState:
    phase: Phase = Phase.PREFLIGHT
    t_phase_s: float = 0.0
    phases: tuple = ()                 # ((name, t_start_s), ...)
    abort_reason: AbortReason = AbortReason.NONE
    outcome: Outcome | None = None     # set on DONE
    after_abort: bool = False
    arrived_s: float | None = None
    still_since_s: float | None = None
    t_request_s: float = -1e9
    pitch_cmd_rad: float = 0.0
    approach_vx_m_s: float = 0.0
    flare_plan: FlarePlan | None = None
    flare_switch_x_m: float | None = None
    flare_t_contact_s: float | None = None
    flare_thrusts_n: tuple = ()         # the thrusts sent in the flare so far (the last second), oldest first
    flare_cmds_rad: tuple = ()          # the pitch commands sent likewise (before the switch: the pitch there)
    flare_off_plate_ticks: int = 0      # consecutive re-plans whose best contact misses the plate
    corridor_min_margin_m: float = math.inf
    preflight_failure: str | None = None
    ground_z_m: float | None = None    # TAKEOFF: the CG's NED z resting on the floor (mocap)
    climb_z_m: float | None = None     # TAKEOFF after lift-off: the ramped altitude target (NED z)
    arm_requested_s: float = -1e9      # ARM: when the ARM of this request round went out
    bonded: bool = False
    failsafe_brake: BrakePlan | None = None
    pull_since_s: float | None = None  # ABORT: when the pull-off started (the vehicle on the pad)
    at_plane_since_s: float | None = None  # FLARE: when the CG first reached the touchdown plane on the pad
    recoveries: int = 0                # times RECOVER was entered
    excite_step: int = -1              # EXCITE: the schedule's step flown last tick
    # PROBE: the pitch and pitch rate it started from, and the pitch measured and commanded each tick
    probe_start: tuple = ()
    probe_pitch_rad: tuple = ()
    probe_cmds_rad: tuple = ()
    probe_sample_age_s: tuple = ()      # the age of the estimate's latest mocap sample, each tick
    probe_fit: ProbeFit | None = None   # after the probe: what it read
    flare_model: FlareModel | None = None   # the planner's model for this flight (None: cfg.flare_model)


_SEQ_FIELDS = tuple(f.name for f in fields(SeqState))
_SEQ_FIELD_SET = frozenset(_SEQ_FIELDS)
_set_slot = object.__setattr__


def _evolve(st: SeqState, **changes) -> SeqState:
    """``dataclasses.replace(st, **changes)`` at half its cost, a control tick's cost: for the
    34 fields of SeqState, 22 us against 10 here. The new state's slots are set from
    ``changes`` or ``st``, without an ``__init__`` to run: SeqState has no ``__post_init__``
    and no field without a value (tests/test_sequencer.py checks it against ``replace``)."""
    unknown = changes.keys() - _SEQ_FIELD_SET
    if unknown:
        raise TypeError(f"SeqState has no field {', '.join(sorted(unknown))}")
    new = object.__new__(SeqState)
    for name in _SEQ_FIELDS:
        _set_slot(new, name, changes[name] if name in changes else getattr(st, name))
    return new


@dataclass(frozen=True, slots=True)
class Output:
    guidance: Guidance
    requests: tuple = ()
    events: tuple = ()


# ------------------------------------------------------------------ phase sets, small helpers
FLIGHT_PHASES = frozenset({Phase.TAKEOFF, Phase.HOVER, Phase.APPROACH, Phase.FLARE, Phase.ABORT, Phase.RECOVER,
                           Phase.LAND, Phase.EXCITE, Phase.PROBE})
FAILSAFE_PHASES = frozenset({Phase.FAILSAFE_LAND, Phase.LINK_LOST})   # the vehicle flies its own way down:
# the corridor margin is still recorded whenever mocap sees it, so a failsafe that ends outside is reported
LINK_WATCHED = FLIGHT_PHASES | {Phase.FAILSAFE_LAND}          # losing the heartbeat here: LINK_LOST
CORRIDOR_WATCHED = frozenset({Phase.TAKEOFF, Phase.HOVER, Phase.APPROACH, Phase.RECOVER, Phase.EXCITE,
                              Phase.PROBE})   # look-ahead checked
IMPACT_WATCHED = FLIGHT_PHASES | FAILSAFE_PHASES | {Phase.SPOOL_UP, Phase.DISARM}   # the rotor may turn
# flying free on a thrust that holds the weight: a late pose's dead reckoning may assume the
# attitude's level-flight acceleration (gcs.estimation.estimator.coasted)
LEVEL_FLIGHT = frozenset({Phase.HOVER, Phase.APPROACH, Phase.PROBE})


def _go(st: SeqState, phase: Phase, t: float, **kw) -> SeqState:
    return _evolve(st, phase=phase, t_phase_s=t, phases=st.phases + ((phase.value, round(t, 3)),),
                   **{"arrived_s": None, "still_since_s": None, "t_request_s": -1e9, "pull_since_s": None,
                      "at_plane_since_s": None, **kw})


def _to_disarm(st: SeqState, t: float, **kw) -> SeqState:
    """DISARM, entered by a transition that sends the first DISARM itself: the retry clock starts
    now, so the next tick does not send a second one (the vehicle answered both, 10 ms apart)."""
    return _go(st, Phase.DISARM, t, t_request_s=t, **kw)


def _to_recover(st: SeqState, t: float, **kw) -> SeqState:
    return _go(st, Phase.RECOVER, t, after_abort=True, recoveries=st.recoveries + 1, **kw)


def _retry(st: SeqState, t: float, cfg: SequencerConfig) -> bool:
    return t - st.t_request_s >= cfg.request_retry_s


def _requested(st: SeqState, t: float, guidance: Guidance, *requests: Request) -> tuple[SeqState, Output]:
    """Issue ``requests`` now and remember when, for ``_retry``."""
    return _evolve(st, t_request_s=t), Output(guidance, requests)


def _settling(st: SeqState, t: float, holds: bool) -> SeqState:
    """Start (or keep) the clock ``still_since_s`` of a condition that must hold for a while;
    stop it when the condition fails."""
    if not holds:
        return _evolve(st, still_since_s=None)
    return _evolve(st, still_since_s=st.still_since_s if st.still_since_s is not None else t)


def _idle(cfg: SequencerConfig) -> Idle:
    return Idle(cfg.zero_thrust_collective)


def _stop_here(est: Estimate, cfg: SequencerConfig) -> Brake:
    return brake_here(est, cfg.corridor.ceiling_m, cfg.hover_yaw_rad, cfg.brake_tilt_rad)


def approach_thrust_n(est: Estimate, m: FlareModel) -> float:
    """The thrust the approach is flying with, as the flare planner assumes it: the weight
    carried at the current tilt (the cascade's collective is not the sequencer's to know)."""
    roll, pitch, _ = est.euler
    return m.mass_kg * GRAVITY_M_S2 / max(math.cos(roll) * math.cos(pitch), 0.5)


def pull_off(est: Estimate, pad: PadFrame, cfg: SequencerConfig) -> OpenLoopAttitude:
    """The pull-off: the thrust axis pitched as the pad (at most ``pull_tilt_max_rad``), wings
    level, the current heading, and ``pull_weights`` weights of thrust through the vehicle
    file's collective map: on a pad of 40 deg or less the thrust is along the pad's outward
    normal, 0.3 weights more than a resting vehicle's weight presses into it on a flat pad;
    steeper, the vertical thrust still carries the weight (1.3 cos 40 deg = 1.0). Open loop,
    so that nothing integrates against a vehicle that cannot move, and never more than that
    thrust (1.3 weights is collective 0.67 for the Eolo Pro; full collective would give 2.2)."""
    pitch = min(float(pad.pitch_rad), cfg.pull_tilt_max_rad)
    coll = cfg.zero_thrust_collective + (cfg.hover_collective - cfg.zero_thrust_collective) * cfg.pull_weights
    return OpenLoopAttitude(0.0, pitch, est.euler[2], min(1.0, coll))


def phase_limit_s(phase: Phase, cfg: SequencerConfig) -> float | None:
    """The most simulated time a visit to ``phase`` lasts, whatever the inputs (None: DONE).
    Each handler leaves its phase by then through a defined exit (docs/control.md, "Every
    phase ends"); a global transition may leave it earlier."""
    return {
        Phase.PREFLIGHT: cfg.preflight_timeout_s,
        Phase.ARM: cfg.arm_timeout_s,
        Phase.SPOOL_UP: cfg.arming_delay_s + cfg.runup_max_s + cfg.spool_margin_s + cfg.spool_timeout_s,
        Phase.TAKEOFF: cfg.takeoff_timeout_s,
        Phase.HOVER: max(cfg.hold_s, cfg.recover_hold_s),
        Phase.APPROACH: cfg.approach_max_s,
        Phase.EXCITE: excite_duration_s(cfg.excitation),
        Phase.PROBE: cfg.probe.duration_s if cfg.probe is not None else 0.0,
        Phase.FLARE: cfg.flare_max_s,
        Phase.ABORT: cfg.abort_brake_s + cfg.pull_max_s,
        Phase.BONDED: cfg.bonded_settle_s,
        Phase.RECOVER: cfg.recover_max_s,
        Phase.LAND: cfg.land_max_s,
        Phase.DISARM: cfg.disarm_max_s,
        Phase.FAILSAFE_LAND: cfg.failsafe_max_s,
        Phase.LINK_LOST: cfg.link_lost_watch_s,
    }.get(phase)


def phase_visits(phase: Phase, cfg: SequencerConfig) -> int:
    """How often a flight enters ``phase`` at most: RECOVER ``max_recoveries`` times, HOVER once
    more (each recovery ends in HOVER) and once more after a probe, every other phase once (the
    graph has no other cycle)."""
    if phase is Phase.RECOVER:
        return cfg.max_recoveries
    if phase is Phase.HOVER:
        return 1 + cfg.max_recoveries + (cfg.probe is not None)
    return 1


def flight_limit_s(cfg: SequencerConfig) -> float:
    """The sum of the limits: from any phase and any inputs, DONE is reached within this."""
    return sum(phase_visits(p, cfg) * (phase_limit_s(p, cfg) or 0.0) for p in Phase)


def pitch_rate(est: Estimate) -> float:
    """Euler pitch rate from body rates: theta' = q cos(phi) - r sin(phi)."""
    roll = est.euler[0]
    return float(est.omega_frd_rad_s[1] * math.cos(roll) - est.omega_frd_rad_s[2] * math.sin(roll))


# ------------------------------------------------------------------ the tick's geometry, once
@dataclass(frozen=True, slots=True)
class Situation:
    """What this tick's geometry is, resolved once by ``step`` before any transition reads it."""
    pad: PadFrame | None = None              # the pad we land on (pad_target); None without one
    height_m: float | None = None            # CG above the touchdown plane (needs an estimate and a pad)
    alignment_rad: float | None = None       # body z against the pad normal (needs an estimate and a pad)
    in_plane_m: float | None = None          # CG from the touchdown point, in the touchdown plane (the same)
    corridor_margin_m: float | None = None   # to the nearest corridor wall, end or ceiling (needs an estimate)
    lookahead_margin_m: float | None = None  # the same, corridor_lookahead_s ahead; the ends ignored in APPROACH


def pad_target(inp: Inputs, cfg: SequencerConfig) -> PadFrame | None:
    """The pad: measured by mocap in closed loop, the mission's numbers in open loop (or while
    no pad pose has arrived), None on a hover-only mission without a pad pose."""
    if cfg.closed_loop_flare and inp.pad is not None:
        return pad_frame(inp.pad.center_ned_m, inp.pad.pitch_rad, cfg.skid_depth_m)
    if not cfg.has_pad:
        return None
    return pad_frame(np.asarray(cfg.pad_nominal_center_ned_m), float(cfg.pad_nominal_pitch_rad), cfg.skid_depth_m)


def situation(phase: Phase, inp: Inputs, cfg: SequencerConfig) -> Situation:
    pad, e = pad_target(inp, cfg), inp.est
    if e is None:
        return Situation(pad)
    ahead = e.pos_ned_m + cfg.corridor_lookahead_s * e.vel_ned_m_s
    h = None if pad is None else height_above_plane_m(e.pos_ned_m, pad)
    return Situation(pad, h,
                     None if pad is None else alignment_rad(e.dcm, pad.normal_ned),
                     None if pad is None else along_plane(e.pos_ned_m - pad.touchdown_ned_m, pad.normal_ned),
                     cfg.corridor.margin_m(e.pos_ned_m),
                     cfg.corridor.margin_m(ahead, ends=phase is not Phase.APPROACH))


def _on_pad(cfg: SequencerConfig, sit: Situation) -> bool:
    """The CG on the touchdown plane over the plate, body z along the normal (gcs.estimation.bond)."""
    return (cfg.has_pad and sit.pad is not None and sit.in_plane_m is not None
            and on_pad(sit.height_m, sit.alignment_rad, sit.in_plane_m, cfg.pad_half_size_m))


# ------------------------------------------------------------------ global transitions
# Each returns the transition it takes, or None; step() tries them in this order, before the
# phase's own handler.
Taken = tuple[SeqState, Output] | None


def _crash_detected(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> Taken:
    """The ground station's own impact detector (mocap and geometry, gcs.estimation.impact) saw
    a crash: rotor down, force the disarm. The detector does not judge a bonded vehicle; once
    bonded nothing here ends the flight as a crash either."""
    if inp.crash is None or st.outcome is not None or st.phase is Phase.BONDED or st.bonded:
        return None
    st = _go(st, Phase.DONE, inp.t_s, outcome=Outcome.CRASHED, abort_reason=AbortReason.CRASH)
    return st, Output(_idle(cfg), (Request.INTERLOCK_LOW, Request.FORCE_DISARM), (f"crash: {inp.crash}",))


def _link_lost(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> Taken:
    if st.phase not in LINK_WATCHED or inp.link_ok:
        return None
    st = _go(st, Phase.LINK_LOST, inp.t_s, abort_reason=AbortReason.LINK_LOST)
    return st, Output(Silent(), (), ("vehicle heartbeat lost: stop commanding (the vehicle levels on GUID_TIMEOUT, its GCS failsafe lands it)",))


def _mocap_lost(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> Taken:
    if st.phase not in FLIGHT_PHASES or inp.est_fresh:
        return None
    plan = None if inp.est is None else brake_plan(inp.est, cfg.brake_decel_m_s2, cfg.hover_collective,
                                                   cfg.zero_thrust_collective, cfg.flare_model)
    st = _go(st, Phase.FAILSAFE_LAND, inp.t_s, abort_reason=AbortReason.MOCAP_LOST, failsafe_brake=plan)
    return st, Output(plan.guidance if plan else Silent(), (),
                      ("mocap lost in flight: open-loop brake, then vehicle LAND mode",))


def _corridor_breach_predicted(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> Taken:
    """Outside the corridor within corridor_lookahead_s: brake now. Recovering from a corridor
    abort already, the same prediction does not restart the recovery."""
    if st.phase not in CORRIDOR_WATCHED or sit.lookahead_margin_m is None or not sit.lookahead_margin_m < 0.0:
        return None
    if st.phase is Phase.RECOVER and st.abort_reason is AbortReason.CORRIDOR:
        return None
    if st.phase is Phase.APPROACH:
        st = _go(st, Phase.ABORT, inp.t_s, abort_reason=AbortReason.CORRIDOR, after_abort=True)
    elif st.recoveries >= cfg.max_recoveries:     # recovered often enough: land where it is
        st = _go(st, Phase.LAND, inp.t_s, abort_reason=AbortReason.CORRIDOR, after_abort=True)
        return st, Output(_stop_here(inp.est, cfg), (), ("corridor breach predicted again: landing",))
    else:
        st = _to_recover(st, inp.t_s, abort_reason=AbortReason.CORRIDOR)
    return st, Output(_stop_here(inp.est, cfg), (), ("corridor breach predicted: abort",))


GLOBAL_TRANSITIONS = (_crash_detected, _link_lost, _mocap_lost, _corridor_breach_predicted)


# ------------------------------------------------------------------ per-phase handlers
def _preflight(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    t, idle = inp.t_s, _idle(cfg)
    missing = [name for name, ok in (("link", inp.link_ok), ("mocap", inp.est_fresh),
                                     ("mocap_rate", inp.mocap_rate_ok or not inp.est_fresh),
                                     ("vehicle_params", inp.params_ok or not inp.link_ok),
                                     ("pad", inp.pad is not None or not cfg.has_pad)) if not ok]
    streams = bool(inp.streams_missing) and inp.link_ok
    named = [f"vehicle_params ({'; '.join(inp.params_missing)})" if m == "vehicle_params" and inp.params_missing
             else m for m in missing]
    named = named + ([f"streams ({', '.join(inp.streams_missing)})"] if streams else [])
    if t - st.t_phase_s > cfg.preflight_timeout_s and (named or not inp.guided):
        named = named or ["mode (not GUIDED_NOGPS)"]
        st = _go(st, Phase.DONE, t, outcome=Outcome.ABORTED, abort_reason=AbortReason.PREFLIGHT,
                 preflight_failure=",".join(named))
        return st, Output(Silent(), (), (f"preflight failed: {', '.join(named)}",))
    if named:
        reqs = ((Request.SET_PARAMS,) if "vehicle_params" in missing else ()) + \
               ((Request.REQUEST_STREAMS,) if streams else ())
        if reqs and _retry(st, t, cfg):
            return _requested(st, t, idle, *reqs)
        return st, Output(idle)
    if inp.guided:
        # interlock low before the first ARM: ArduPilot refuses to arm with it high
        return _go(st, Phase.ARM, t, t_request_s=t), Output(idle, (Request.INTERLOCK_LOW,), ("preflight ok",))
    if _retry(st, t, cfg):
        return _requested(st, t, idle, Request.MODE_GUIDED)
    return st, Output(idle)


def _arm(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Interlock low (asked on entry and every ``request_retry_s``), then, ``interlock_settle_s``
    later, ARM once per round."""
    t, idle = inp.t_s, _idle(cfg)
    if inp.armed:
        return _go(st, Phase.SPOOL_UP, t), Output(idle, (Request.INTERLOCK_HIGH,), ("armed",))
    if t - st.t_phase_s >= cfg.arm_timeout_s:
        st = _go(st, Phase.DISARM, t, abort_reason=AbortReason.PREFLIGHT, after_abort=True, preflight_failure="arm")
        return st, Output(idle, (Request.INTERLOCK_LOW,), (f"not armed after {cfg.arm_timeout_s:.0f} s: giving up",))
    if _retry(st, t, cfg):
        return _requested(st, t, idle, Request.INTERLOCK_LOW)
    if t - st.t_request_s >= cfg.interlock_settle_s and st.arm_requested_s < st.t_request_s:
        return _evolve(st, arm_requested_s=t), Output(idle, (Request.ARM,))
    return st, Output(idle)


def spool_wait_s(runup_s: float | None, cfg: SequencerConfig) -> float | None:
    """From arming (SPOOL_UP's start, when the interlock is asked high) to the end of the
    autopilot's run-up estimate: the arming delay, the run-up, a margin."""
    return None if runup_s is None else cfg.arming_delay_s + min(runup_s, cfg.runup_max_s) + cfg.spool_margin_s


def _spool_up(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """The rotor runs up. ArduPilot keeps a landed heli on the ground until its own run-up
    estimate completes and reports that on no message, so the take-off is asked only after
    the estimate's time (from the vehicle's own H_RSC_* parameters); an RPM reading, when a
    sensor streams one, must confirm the governed speed as well."""
    t, idle = inp.t_s, _idle(cfg)
    wait = spool_wait_s(inp.runup_s, cfg)
    elapsed = t - st.t_phase_s
    runup_done = wait is not None and elapsed >= wait
    if (runup_done and inp.rpm_ok is not False) or (wait is None and inp.rpm_ok is True):
        return _go(st, Phase.TAKEOFF, t), Output(idle, (), ("rotor run-up complete",))
    if elapsed > (wait or 0.0) + cfg.spool_timeout_s:
        st = _to_disarm(st, t, abort_reason=AbortReason.TAKEOFF_TIMEOUT, after_abort=True)
        return st, Output(idle, (Request.INTERLOCK_LOW, Request.DISARM), ("rotor did not spool up",))
    if _retry(st, t, cfg) and elapsed > 1.0:
        return _requested(st, t, idle, Request.INTERLOCK_HIGH)
    return st, Output(idle)


def liftoff_collective(t_in_phase_s: float, cfg: SequencerConfig) -> float:
    """On the floor: thrust ramps from ``liftoff_thrust_start`` weights at ``liftoff_thrust_per_s``
    to at most ``liftoff_thrust_max``, through the vehicle file's affine collective map."""
    w = min(cfg.liftoff_thrust_max, cfg.liftoff_thrust_start + cfg.liftoff_thrust_per_s * max(0.0, t_in_phase_s))
    return cfg.zero_thrust_collective + (cfg.hover_collective - cfg.zero_thrust_collective) * w


def _takeoff(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Leave the floor without windup, then climb on a ramped target. On the floor nothing
    integrates: a level attitude and a rising collective, open loop, until mocap sees the
    skids ``liftoff_h_m`` up. Then the hover cascade starts from zero integrators, its target
    rising at ``takeoff_climb_m_s`` from where the vehicle is to the hover point, so the climb
    does not overshoot it."""
    t, e = inp.t_s, inp.est
    if np.linalg.norm(e.pos_ned_m - cfg.hover_pos_ned_m) < cfg.tolerance_m:
        return _go(st, Phase.HOVER, t), Output(Hover(cfg.hover_pos_ned_m, cfg.hover_yaw_rad), (), ("hover point reached",))
    if t - st.t_phase_s > cfg.takeoff_timeout_s:
        st = _go(st, Phase.LAND, t, abort_reason=AbortReason.TAKEOFF_TIMEOUT, after_abort=True)
        return st, Output(Hover(cfg.hover_pos_ned_m, cfg.hover_yaw_rad), (), ("takeoff timeout: landing",))
    z = float(e.pos_ned_m[2])
    ground = st.ground_z_m if st.ground_z_m is not None else z
    if st.climb_z_m is None:
        if ground - z < cfg.liftoff_h_m:
            g = OpenLoopAttitude(0.0, 0.0, cfg.hover_yaw_rad, liftoff_collective(t - st.t_phase_s, cfg))
            return _evolve(st, ground_z_m=ground), Output(g)
        st = _evolve(st, ground_z_m=ground, climb_z_m=z)
        return _climb(st, inp, cfg, events=(f"lift-off at {ground - z:.2f} m",))
    return _climb(st, inp, cfg)


def _climb(st: SeqState, inp: Inputs, cfg: SequencerConfig, events: tuple = ()) -> tuple[SeqState, Output]:
    hz = float(cfg.hover_pos_ned_m[2])
    step_m = cfg.takeoff_climb_m_s * inp.dt_s
    z = st.climb_z_m
    z = max(hz, z - step_m) if z > hz else min(hz, z + step_m)
    target = np.array([cfg.hover_pos_ned_m[0], cfg.hover_pos_ned_m[1], z])
    return _evolve(st, climb_z_m=z), Output(Hover(target, cfg.hover_yaw_rad), (), events)


def _hover(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Hold the hover point (the recovery point after an abort); then approach, or land."""
    t = inp.t_s
    hv = Hover(cfg.recover_pos_ned_m if st.after_abort else cfg.hover_pos_ned_m, cfg.hover_yaw_rad)
    hold = cfg.recover_hold_s if st.after_abort else cfg.hold_s
    if inp.operator_abort:
        st = _go(st, Phase.LAND, t, abort_reason=AbortReason.OPERATOR, after_abort=True)
        return st, Output(hv, (), ("operator abort: landing",))
    if t - st.t_phase_s >= hold:
        if cfg.excitation and not st.after_abort:
            if inp.battery_low:
                st = _go(st, Phase.LAND, t, abort_reason=AbortReason.LOW_BATTERY, after_abort=True)
                return st, Output(hv, (), ("battery below reserve: no excitation",))
            return _go(st, Phase.EXCITE, t, excite_step=-1), Output(hv, (), ("excitation",))
        if cfg.has_pad and not st.after_abort:
            if inp.battery_low:
                st = _go(st, Phase.LAND, t, abort_reason=AbortReason.LOW_BATTERY, after_abort=True)
                return st, Output(hv, (), ("battery below reserve: no landing attempt",))
            problem = pad_problem(inp.pad, cfg) if cfg.closed_loop_flare and inp.pad is not None else None
            if problem is not None:
                st = _go(st, Phase.LAND, t, abort_reason=AbortReason.PAD_CHECK, after_abort=True)
                return st, Output(hv, (), (f"no approach: {problem}",))
            if cfg.probe is not None and cfg.closed_loop_flare and st.probe_fit is None:
                return _go(st, Phase.PROBE, t, probe_start=()), Output(hv, (), ("response probe",))
            return _go(st, Phase.APPROACH, t, approach_vx_m_s=0.0), Output(hv, (), ("approach",))
        return _go(st, Phase.LAND, t), Output(hv, (), ("landing",))
    return st, Output(hv)


def _excite(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Fly the identification schedule (gcs/control/excitation.py) step by step, each about
    the hover point with the hover cascade closed; at its end (the phase's limit) land. An
    operator abort or a low battery lands at once; the corridor is watched as in the hover
    (a predicted breach: RECOVER, then LAND)."""
    t = inp.t_s
    i = step_at(cfg.excitation, t - st.t_phase_s)
    if i is None:
        st = _go(st, Phase.LAND, t)
        return st, Output(Hover(cfg.hover_pos_ned_m, cfg.hover_yaw_rad), (), ("excitation done: landing",))
    if inp.operator_abort or inp.battery_low:
        reason = AbortReason.OPERATOR if inp.operator_abort else AbortReason.LOW_BATTERY
        st = _go(st, Phase.LAND, t, abort_reason=reason, after_abort=True)
        return st, Output(Hover(cfg.hover_pos_ned_m, cfg.hover_yaw_rad), (), (f"excitation stopped ({reason.value}): landing",))
    step_ = cfg.excitation[i]
    events = () if i == st.excite_step else (f"excite: {step_.name}",)
    return _evolve(st, excite_step=i), Output(step_.guidance, (), events)


def _probe(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Fly the response probe (gcs/control/probe.py): a pitch doublet about the pitch the hover
    held, commanded as the flare commands its pitch (the lateral and vertical loops holding the
    hover point's y and z). At its end (the phase's limit), read the response delay from it and
    plan this flight's switch and flare with that delay; then hold the hover point again before
    the approach. An operator abort or a low battery lands at once; the corridor is watched as
    in the hover."""
    t, est, p = inp.t_s, inp.est, cfg.probe
    hv = Hover(cfg.hover_pos_ned_m, cfg.hover_yaw_rad)
    if p is None:                        # a mission without one: nothing to fly (the phase's limit is 0)
        return _go(st, Phase.LAND, t), Output(hv, (), ("no probe: landing",))
    if inp.operator_abort or inp.battery_low:
        reason = AbortReason.OPERATOR if inp.operator_abort else AbortReason.LOW_BATTERY
        st = _go(st, Phase.LAND, t, abort_reason=reason, after_abort=True)
        return st, Output(hv, (), (f"probe stopped ({reason.value}): landing",))
    if not st.probe_start:
        st = _evolve(st, probe_start=(float(est.euler[1]), pitch_rate(est)), probe_pitch_rad=(), probe_cmds_rad=(),
                     probe_sample_age_s=())
    cmd = probe_pitch_cmd_rad(t - st.t_phase_s, st.probe_start[0], p)
    if cmd is None:
        m0 = cfg.flare_model
        expected = int(round(p.duration_s / m0.dt_s))
        if len(st.probe_cmds_rad) < 0.9 * expected:
            # the fit replays one command per planner step: ticks missed (a busy machine) or
            # too long would misread the delay; fly the vehicle file's
            return _probe_not_fitted(st, t, hv, f"{len(st.probe_cmds_rad)} of {expected} control ticks", m0)
        # the pitch measured one tick after each command: the next tick's, this one's last; a
        # measurement only where the estimate's latest mocap sample is recent (through a gap it
        # holds the attitude it had)
        ages = st.probe_sample_age_s[1:] + (t - est.t_s,)
        fresh = tuple(a <= cfg.probe_sample_age_max_s for a in ages)
        if sum(fresh) < 0.9 * expected:
            return _probe_not_fitted(st, t, hv, f"{sum(fresh)} of {expected} pitch measurements fresh (mocap gaps)", m0)
        fit = fit_extra_delay(st.probe_pitch_rad[1:] + (float(est.euler[1]),), st.probe_cmds_rad,
                              *st.probe_start, m0, p, fresh=fresh)
        m = probed_model(m0, fit)
        st = _go(st, Phase.HOVER, t, probe_fit=fit, flare_model=m, probe_pitch_rad=(), probe_cmds_rad=(),
                 probe_sample_age_s=())
        return st, Output(hv, (), (f"probe: response delay {m.delay_s:.2f} s (the vehicle file's "
                                   f"{m0.delay_s:.2f} s {fit.extra_delay_s:+.2f} s), pitch rms "
                                   f"{math.degrees(fit.rms_rad):.1f} deg over {fit.samples} ticks",))
    st = _evolve(st, probe_pitch_rad=st.probe_pitch_rad + (float(est.euler[1]),),
                 probe_cmds_rad=st.probe_cmds_rad + (cmd,), probe_sample_age_s=st.probe_sample_age_s + (t - est.t_s,))
    return st, Output(Flare(cmd, cfg.hover_yaw_rad, float(cfg.hover_pos_ned_m[1]), float(cfg.hover_pos_ned_m[2]), None))


def _probe_not_fitted(st: SeqState, t: float, hv: Hover, why: str, m0: FlareModel) -> tuple[SeqState, Output]:
    """The probe's record does not line up with the model's steps: read nothing, fly the file's delay."""
    st = _go(st, Phase.HOVER, t, probe_fit=ProbeFit(0.0, math.nan, len(st.probe_cmds_rad)),
             probe_pitch_rad=(), probe_cmds_rad=(), probe_sample_age_s=())
    return st, Output(hv, (), (f"probe: {why}, not fitted: the vehicle file's response delay {m0.delay_s:.2f} s",))


def flare_model_of(st: SeqState, cfg: SequencerConfig) -> FlareModel:
    """The planner's model for this flight: the vehicle file's, with the probe's delay once flown."""
    return cfg.flare_model if st.flare_model is None else st.flare_model


def pad_problem(pad: PadEstimate, cfg: SequencerConfig) -> str | None:
    """The measured pad against its survey and the corridor (gcs.mission.checks.measured_pad_problem);
    None when the approach may fly to it. Asked before the approach in closed loop, and by
    ``gcs check``."""
    return measured_pad_problem(pad.center_ned_m, pad.pitch_rad,
                                survey_center_ned_m=cfg.pad_nominal_center_ned_m,
                                survey_pitch_rad=cfg.pad_nominal_pitch_rad, tolerance_m=cfg.survey_tolerance_m,
                                tolerance_rad=cfg.survey_tolerance_rad, corridor=cfg.corridor,
                                hover_ned_m=cfg.hover_pos_ned_m, skid_depth_m=cfg.skid_depth_m, glide_rad=cfg.glide_rad,
                                measured_heading_rad=pad.heading_rad)


def _approach(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Down the glide line at a ramped speed, until the flare switch (or an abort)."""
    t, est, pad = inp.t_s, inp.est, sit.pad
    gamma = glide_angle_rad(pad.pitch_rad, cfg.glide_rad)
    vx_target = cfg.approach_speed_m_s * math.cos(gamma)
    vx = min(vx_target, st.approach_vx_m_s + cfg.approach_accel_m_s2 * inp.dt_s)
    z_cmd = max(glide_z(float(est.pos_ned_m[0]), pad.touchdown_ned_m, gamma), -(cfg.corridor.ceiling_m - 0.15))
    g = Approach(float(pad.center_ned_m[1]), z_cmd, vx, vx * math.tan(gamma), 0.0)
    if vx != st.approach_vx_m_s:                     # ramping up (then it holds)
        st = _evolve(st, approach_vx_m_s=vx)
    if inp.operator_abort or inp.battery_low or not inp.link_fresh:
        reason = AbortReason.OPERATOR if inp.operator_abort else (
            AbortReason.LOW_BATTERY if inp.battery_low else AbortReason.LINK_LOST)
        return _go(st, Phase.ABORT, t, abort_reason=reason), Output(g, (), (f"abort: {reason.value}",))
    if sit.corridor_margin_m < 0.0:
        return _go(st, Phase.ABORT, t, abort_reason=AbortReason.CORRIDOR), Output(g, (), ("abort: corridor",))
    if t - st.t_phase_s >= cfg.approach_max_s:
        st = _go(st, Phase.ABORT, t, abort_reason=AbortReason.NO_FLARE_SOLUTION)
        return st, Output(g, (), (f"abort: no flare switch in {cfg.approach_max_s:.0f} s of approach",))
    if cfg.closed_loop_flare:
        return _switch_online(st, inp, cfg, pad, g, at_speed=vx >= 0.95 * vx_target)
    return _switch_at_x(st, inp, cfg, pad, g)


def _switch_online(st: SeqState, inp: Inputs, cfg: SequencerConfig, pad: PadFrame, g: Approach,
                   at_speed: bool) -> tuple[SeqState, Output]:
    """Closed loop: flare as soon as a flare started now is feasible and lands near the centre;
    abort if contact is this close and there is still no solution."""
    t, est, m = inp.t_s, inp.est, flare_model_of(st, cfg)
    approach_thrusts = (approach_thrust_n(est, m),) * 20
    plan = plan_flare(est.pos_ned_m, est.vel_ned_m_s, est.euler[1], est.euler[1], pad.center_ned_m, pad.pitch_rad,
                      cfg.skid_depth_m, m, pitch_rate(est), thrust_history_n=approach_thrusts, reach_only=True)
    lateral_m, lateral_m_s = float(est.pos_ned_m[1] - pad.center_ned_m[1]), float(est.vel_ned_m_s[1])
    on_line = abs(lateral_m) <= cfg.switch_lateral_tol_m and abs(lateral_m_s) <= cfg.switch_lateral_speed_m_s
    if plan.t_contact_s < cfg.off_line_abort_contact_s and not on_line:
        st = _go(st, Phase.ABORT, t, abort_reason=AbortReason.NO_FLARE_SOLUTION)
        return st, Output(g, (), (f"abort: {lateral_m:+.2f} m off the pad's centre line, drifting {lateral_m_s:+.2f} m/s "
                                  f"(the flare needs {cfg.switch_lateral_tol_m:g} m, {cfg.switch_lateral_speed_m_s:g} m/s)",))
    # near the centre, or late: then any contact the feasibility allows (inside 0.35 m)
    where_ok = abs(plan.offset_m) <= cfg.switch_offset_tol_m or plan.t_contact_s <= cfg.late_switch_contact_s
    if plan.feasible and where_ok and at_speed and on_line:
        st = _go(st, Phase.FLARE, t, pitch_cmd_rad=est.euler[1], flare_plan=plan,
                 flare_switch_x_m=float(est.pos_ned_m[0]), flare_t_contact_s=plan.t_contact_s,
                 flare_thrusts_n=approach_thrusts, flare_cmds_rad=(est.euler[1],) * 20, flare_off_plate_ticks=0)
        return st, Output(g, (), (f"flare: online switch at x = {est.pos_ned_m[0]:.2f} m, "
                                  f"contact predicted in {plan.t_contact_s:.2f} s",))
    if plan.t_contact_s < cfg.go_around_contact_s and at_speed:
        # Too near to brake short of the pad (a 3 m/s approach needs about 0.8 s to stop): the
        # safest contact is the softest one the planner finds, then the pull-off decides.
        st = _go(st, Phase.FLARE, t, pitch_cmd_rad=est.euler[1], flare_plan=plan,
                 flare_switch_x_m=float(est.pos_ned_m[0]), flare_t_contact_s=plan.t_contact_s,
                 flare_thrusts_n=approach_thrusts, flare_cmds_rad=(est.euler[1],) * 20, flare_off_plate_ticks=0)
        return st, Output(g, (), (f"flare: no feasible plan {plan.t_contact_s:.2f} s from the pad, "
                                  f"the softest contact found ({plan.normal_speed_m_s:.2f} m/s normal, "
                                  f"{plan.tangential_speed_m_s:.2f} m/s tangential)",))
    if plan.t_contact_s < cfg.go_around_contact_s:
        st = _go(st, Phase.ABORT, t, abort_reason=AbortReason.NO_FLARE_SOLUTION)
        return st, Output(g, (), ("abort: no flare solution",))
    return st, Output(g)


def _switch_at_x(st: SeqState, inp: Inputs, cfg: SequencerConfig, pad: PadFrame,
                 g: Approach) -> tuple[SeqState, Output]:
    """Open loop, as the paper: flare where x crosses x_switch (default 0.5 m short of touchdown)."""
    est = inp.est
    x_sw = cfg.x_switch_m if cfg.x_switch_m is not None else float(pad.touchdown_ned_m[0]) - 0.5
    if est.pos_ned_m[0] >= x_sw:
        st = _go(st, Phase.FLARE, inp.t_s, pitch_cmd_rad=est.euler[1], flare_switch_x_m=float(est.pos_ned_m[0]))
        return st, Output(g, (), (f"flare: x_switch {x_sw:.2f} m crossed",))
    return st, Output(g)


def _flare(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Pitch up towards the pad (the paper's first-order filter); in closed loop, replan the
    thrust every tick until contact. Then the abort, always, or earlier if it is a miss."""
    t, est, pad = inp.t_s, inp.est, sit.pad
    target = pad.pitch_rad     # at the pad: onto the plate, the skids pivot down to seat
    if (sit.height_m > cfg.contact_h_m and st.flare_plan is not None
            and math.isfinite(st.flare_plan.pitch_target_rad)):
        # the final pitch chosen at the switch (at or short of the pad's), kept for the whole
        # flare: each re-plan then predicts the pitch the vehicle is flying, and chooses the
        # thrust for it (docs/control.md, "Switch, re-planning and contact")
        target = st.flare_plan.pitch_target_rad
    theta_cmd = first_order(st.pitch_cmd_rad, target, cfg.flare_tau_s, inp.dt_s)
    cmds = (st.flare_cmds_rad + (theta_cmd,))[-20:]
    thrust, plan = None, st.flare_plan
    if cfg.closed_loop_flare:
        if sit.height_m > cfg.contact_h_m:
            plan = plan_flare(est.pos_ned_m, est.vel_ned_m_s, est.euler[1], theta_cmd, pad.center_ned_m,
                              pad.pitch_rad, cfg.skid_depth_m, flare_model_of(st, cfg), pitch_rate(est), cmds,
                              st.flare_thrusts_n, pitch_target_rad=target)
            thrust = plan.thrust_n
        else:
            thrust = 0.0   # at the pad: stop pushing away from it, let the Velcro take it
    g = Flare(theta_cmd, 0.0, float(pad.center_ned_m[1]), float(pad.touchdown_ned_m[2]), thrust)
    misses = (cfg.closed_loop_flare and plan is not None and sit.height_m > cfg.contact_h_m
              and not (math.isfinite(plan.t_contact_s) and abs(plan.offset_m) <= cfg.pad_half_size_m))
    st = _evolve(st, pitch_cmd_rad=theta_cmd, flare_plan=plan, flare_cmds_rad=cmds,
                 flare_off_plate_ticks=st.flare_off_plate_ticks + 1 if misses else 0,
                 flare_thrusts_n=(st.flare_thrusts_n + (0.0 if thrust is None else thrust,))[-20:])
    if st.flare_off_plate_ticks >= cfg.off_plate_ticks:
        # Every thrust law the planner has now misses the plate (past its edge, or not reaching
        # it within the horizon): flying on would drop the vehicle beside or below the pad.
        where = ("not reaching the plate" if not math.isfinite(plan.t_contact_s)
                 else f"{plan.offset_m:+.2f} m from the centre along the slope")
        st = _to_recover(st, t, abort_reason=AbortReason.MISSED)
        return st, Output(_stop_here(est, cfg), (), (f"missed: the flare's best plan misses the plate ({where}): "
                                                      "recovering",))
    t_contact = st.flare_t_contact_s if st.flare_t_contact_s is not None else cfg.flare_max_s
    if float(-(est.vel_ned_m_s @ pad.normal_ned)) < -cfg.missed_speed_m_s and sit.height_m > 0.1:
        st = _go(st, Phase.ABORT, t, abort_reason=AbortReason.MISSED)
        return st, Output(g, (), ("missed: moving away from the pad",))
    if _on_pad(cfg, sit) and sit.height_m <= cfg.contact_h_m:
        if (st.at_plane_since_s is None and pad.pitch_rad >= cfg.steep_pad_rad
                and (along := along_plane(est.vel_ned_m_s, pad.normal_ned)) > cfg.contact_slide_speed_m_s):
            st = _to_recover(st, t, abort_reason=AbortReason.MISSED)
            return st, Output(_stop_here(est, cfg), (), (f"missed: first contact {along:.2f} m/s along the plate, "
                                                          "faster than the Velcro holds: recovering",))
        # from the first tick at the plane, so that the slide's fit sees no approach motion
        st = _evolve(st, at_plane_since_s=t if st.at_plane_since_s is None else st.at_plane_since_s)
        if t - st.at_plane_since_s >= cfg.slide_check_after_s and sliding(est, pad.normal_ned, cfg.skid_depth_m):
            # Not held: an unbonded vehicle slides off a steep plate within half a second, so
            # no pull-off test (it would idle it there): thrust and fly away now.
            st = _to_recover(st, t, abort_reason=AbortReason.MISSED)
            return st, Output(_stop_here(est, cfg), (), ("missed: sliding on the pad, not held: recovering",))
    if t - st.t_phase_s >= min(cfg.flare_max_s, t_contact + 0.35) or inp.operator_abort:
        reason = AbortReason.OPERATOR if inp.operator_abort else AbortReason.LANDING_SEQUENCE
        return _go(st, Phase.ABORT, t, abort_reason=reason), Output(g, (), ("abort sequence (runs after every flare)",))
    return st, Output(g)


def _braked_text(reason: AbortReason) -> str:
    """The event when the abort's brake ends in the air: a flare that never reached the pad is a
    miss; any other abort (the operator's, a failsafe's) is named for what it was."""
    if reason in (AbortReason.LANDING_SEQUENCE, AbortReason.MISSED):
        return "missed: recovering"
    return f"abort ({reason.value}): braked, recovering"


def _abort(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """The pull-off test (the paper's abort after every flare). On the pad (CG on the touchdown
    plane, aligned) the vehicle is pulled away along the pad normal with a modest thrust
    (``pull_off``): moving away from the pad, or off the touchdown plane, it followed the pull,
    so it is not held: RECOVER. Still after ``pull_min_s`` of pulling (the fitted motion of the
    last 0.3 s, all of it under the pull's thrust): held by the Velcro, BONDED. Neither by
    ``pull_max_s``: undecided, the vehicle is or may be attached, so the safe state (zero-thrust
    idle, interlock low, disarm: DISARM), never more thrust. In the air (never on the pad, a
    bounce, a miss): brake where it is, and RECOVER after ``abort_brake_s`` unless it reaches the
    pad first."""
    t, est, pad = inp.t_s, inp.est, sit.pad
    at_pad = _on_pad(cfg, sit)
    if st.pull_since_s is None:
        if t - st.t_phase_s >= cfg.abort_brake_s:      # (on the pad only now: RECOVER watches for that too)
            return _to_recover(st, t), Output(_stop_here(est, cfg), (), (_braked_text(st.abort_reason),))
        if not at_pad:
            return st, Output(_stop_here(est, cfg))
        st = _evolve(st, pull_since_s=t)
    g, m = pull_off(est, pad, cfg), motion(est)
    pulled_s = t - st.pull_since_s
    slid = at_pad and sliding(est, pad.normal_ned, cfg.skid_depth_m)
    if not at_pad or moving_away(m, pad.normal_ned) or slid:
        how = "slid along the pad" if slid else "followed it"
        return _to_recover(st, t), Output(_stop_here(est, cfg), (), (
            f"pull-off: the vehicle {how} after {pulled_s:.2f} s: not bonded, recovering",))
    if pulled_s >= cfg.pull_min_s and is_still(m):
        st = _go(st, Phase.BONDED, t, abort_reason=st.abort_reason)
        return st, Output(_idle(cfg), (Request.INTERLOCK_LOW,), (
            f"bonded: held still against the pull-off for {pulled_s:.2f} s "
            f"({m.speed_m_s:.3f} m/s, {m.rate_rad_s:.3f} rad/s): rotor down, disarming",))
    if pulled_s >= cfg.pull_max_s:
        st = _to_disarm(st, t, after_abort=True)
        return st, Output(_idle(cfg), (Request.INTERLOCK_LOW, Request.DISARM), (
            f"pull-off undecided after {pulled_s:.2f} s ({m.speed_m_s:.3f} m/s, {m.rate_rad_s:.3f} rad/s, "
            f"on the pad): safe state, rotor down, disarming",))
    return st, Output(g)


def _bonded(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Rotor down first (interlock low, on entry), then the disarm phase."""
    if inp.t_s - st.t_phase_s >= cfg.bonded_settle_s or not inp.armed:
        return _to_disarm(st, inp.t_s, bonded=True), Output(_idle(cfg), (Request.DISARM,), ())
    return st, Output(_idle(cfg))


def _recover(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Brake until slow, then fly to the recovery point inside the corridor. On the pad the
    cascade is not flown (it would wind up to full collective against a vehicle that may be
    attached): the pull-off's modest thrust instead, and on the pad and still for
    ``recover_stuck_s``, the vehicle is attached: BONDED (rotor down). Not at the recovery point
    after ``recover_max_s``: LAND where it is."""
    t, est = inp.t_s, inp.est
    if t - st.t_phase_s >= cfg.recover_max_s:
        st = _go(st, Phase.LAND, t, after_abort=True)
        return st, Output(_stop_here(est, cfg), (), (f"recovery not done in {cfg.recover_max_s:.0f} s: landing",))
    if _on_pad(cfg, sit):
        st = _settling(st, t, is_still(motion(est)))
        if st.still_since_s is not None and t - st.still_since_s >= cfg.recover_stuck_s:
            st = _go(st, Phase.BONDED, t)
            return st, Output(_idle(cfg), (Request.INTERLOCK_LOW,), ("held by the pad while recovering: rotor down",))
        return st, Output(pull_off(est, sit.pad, cfg))
    st = _evolve(st, still_since_s=None)
    slow = float(np.linalg.norm(est.vel_ned_m_s[:2])) < 0.3
    braked = st.arrived_s is not None or slow
    if slow and st.arrived_s is None:
        st = _evolve(st, arrived_s=t)
    g = Hover(cfg.recover_pos_ned_m, cfg.hover_yaw_rad, cfg.brake_tilt_rad) if braked else _stop_here(est, cfg)
    if np.linalg.norm(est.pos_ned_m - cfg.recover_pos_ned_m) < cfg.tolerance_m * 2:
        return _go(st, Phase.HOVER, t), Output(g, (), ("recovered",))
    return st, Output(g)


def _land(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Descend below the hover point (the recovery point after an abort) until on the ground for
    0.5 s: mocap shows the skids on the floor and no vertical motion (the windowed fit), or the
    vehicle's own land detector says landed. Not down after ``land_max_s``: DISARM (interlock
    low; ArduPilot refuses a plain disarm in the air, ``AP_Arming_Copter::disarm``)."""
    t, est = inp.t_s, inp.est
    home = cfg.recover_pos_ned_m if st.after_abort and cfg.has_pad else cfg.hover_pos_ned_m
    g = Land(np.array([home[0], home[1], 0.0]), cfg.hover_yaw_rad, cfg.landing_descent_m_s)
    if t - st.t_phase_s >= cfg.land_max_s:
        st = _to_disarm(st, t)
        return st, Output(_idle(cfg), (Request.INTERLOCK_LOW, Request.DISARM),
                          (f"not down after {cfg.land_max_s:.0f} s of landing: rotor down, disarming",))
    low = (float(-est.pos_ned_m[2]) < cfg.skid_depth_m + 0.05
           and abs(float(motion(est).vel_ned_m_s[2])) < 0.15)
    st = _settling(st, t, low or inp.landed)
    if st.still_since_s is not None and t - st.still_since_s > 0.5:
        st = _to_disarm(st, t)
        return st, Output(_idle(cfg), (Request.INTERLOCK_LOW, Request.DISARM), ("touchdown: disarming",))
    return st, Output(g)


def _disarm(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Interlock low and DISARM, again every ``request_retry_s``, until the heartbeat shows the
    vehicle disarmed (an ACK is not the state). ArduPilot refuses a plain disarm until its own
    land detector says landed (``AP_Arming_Copter::disarm``); the rotor is already stopped by
    the interlock, so the ground station keeps asking, and only after ``disarm_force_after_s``
    with mocap showing the vehicle still does it force the disarm."""
    t = inp.t_s
    outcome = Outcome.BONDED if st.bonded else (Outcome.ABORTED if st.after_abort else Outcome.LANDED)
    if not inp.armed:
        return _go(st, Phase.DONE, t, outcome=outcome), Output(Silent(), (), ("disarmed",))
    if t - st.t_phase_s >= cfg.disarm_max_s:     # the rotor has been down (interlock low) all this time
        return _go(st, Phase.DONE, t, outcome=outcome), Output(
            Silent(), (Request.INTERLOCK_LOW, Request.FORCE_DISARM),
            (f"still armed after {cfg.disarm_max_s:.0f} s of disarming: forced disarm, not confirmed",))
    e = inp.est
    still = e is not None and inp.est_fresh and is_still(motion(e))
    if t - st.t_phase_s >= cfg.disarm_force_after_s and still and _retry(st, t, cfg):
        return _evolve(st, t_request_s=t), Output(_idle(cfg), (Request.INTERLOCK_LOW, Request.FORCE_DISARM),
                                                  ("vehicle still armed on the ground: forcing the disarm",))
    if _retry(st, t, cfg):
        return _requested(st, t, _idle(cfg), Request.INTERLOCK_LOW, Request.DISARM)
    return st, Output(_idle(cfg))


def _down_and_still(inp: Inputs, cfg: SequencerConfig) -> bool:
    """Mocap (fresh) shows the vehicle on the floor and not moving (the windowed fit)."""
    e = inp.est
    return (e is not None and inp.est_fresh and float(-e.pos_ned_m[2]) < cfg.skid_depth_m + 0.1
            and is_still(motion(e)))


def _failsafe_land(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Mocap lost: the open-loop brake planned on entry, then the vehicle's own LAND mode. Once
    mocap is back and shows the vehicle down and still for 1 s, or the vehicle's own land
    detector says landed for 1 s (EXTENDED_SYS_STATE, ArduCopter land_detector.cpp), the rotor
    comes down and the vehicle is disarmed as in DISARM (ArduPilot's LAND does not disarm a heli
    whose interlock is still high): interlock low and DISARM every ``request_retry_s``, forced
    after ``disarm_force_after_s`` more. After ``failsafe_max_s``: DONE, the vehicle left to its
    own LAND mode."""
    t = inp.t_s
    if not inp.armed:
        st = _go(st, Phase.DONE, t, outcome=Outcome.FAILSAFE)
        return st, Output(Silent(), (), ("vehicle down and disarmed",))
    if t - st.t_phase_s >= cfg.failsafe_max_s:
        st = _go(st, Phase.DONE, t, outcome=Outcome.FAILSAFE)
        return st, Output(Silent(), (), (f"failsafe landing not confirmed after {cfg.failsafe_max_s:.0f} s: "
                                         "left to the vehicle's LAND mode",))
    plan = st.failsafe_brake
    if plan is not None and t - st.t_phase_s < plan.duration_s:
        return st, Output(plan.guidance)
    st = _settling(st, t, _down_and_still(inp, cfg) or inp.landed)
    if st.still_since_s is not None and t - st.still_since_s >= 1.0:
        if not _retry(st, t, cfg):
            return st, Output(_idle(cfg))
        force = t - st.still_since_s >= 1.0 + cfg.disarm_force_after_s
        disarm = Request.FORCE_DISARM if force else Request.DISARM
        return _requested(st, t, _idle(cfg), Request.INTERLOCK_LOW, disarm)
    if _retry(st, t, cfg):
        return _requested(st, t, Silent(), Request.MODE_LAND)
    return st, Output(Silent())


def _link_lost_watch(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """No heartbeat: command nothing, watch the vehicle land itself (or give up watching)."""
    t = inp.t_s
    on_ground = _down_and_still(inp, cfg)
    watched_out = t - st.t_phase_s > cfg.link_lost_watch_s
    st = _settling(st, t, on_ground or watched_out)
    if st.still_since_s is not None and (t - st.still_since_s >= 1.0 or watched_out):
        return _go(st, Phase.DONE, t, outcome=Outcome.FAILSAFE), Output(Silent(), (), ("vehicle down after link loss",))
    return st, Output(Silent())


def _done(st: SeqState, inp: Inputs, cfg: SequencerConfig, sit: Situation) -> tuple[SeqState, Output]:
    """Absorbing."""
    return st, Output(Silent() if inp.armed is False else _idle(cfg))


Handler = Callable[[SeqState, Inputs, SequencerConfig, Situation], tuple[SeqState, Output]]
HANDLERS: MappingProxyType[Phase, Handler] = MappingProxyType({
    Phase.PREFLIGHT: _preflight,
    Phase.ARM: _arm,
    Phase.SPOOL_UP: _spool_up,
    Phase.TAKEOFF: _takeoff,
    Phase.HOVER: _hover,
    Phase.APPROACH: _approach,
    Phase.EXCITE: _excite,
    Phase.PROBE: _probe,
    Phase.FLARE: _flare,
    Phase.ABORT: _abort,
    Phase.BONDED: _bonded,
    Phase.RECOVER: _recover,
    Phase.LAND: _land,
    Phase.FAILSAFE_LAND: _failsafe_land,
    Phase.LINK_LOST: _link_lost_watch,
    Phase.DISARM: _disarm,
    Phase.DONE: _done,
})


# ------------------------------------------------------------------ the step
def step(st: SeqState, inp: Inputs, cfg: SequencerConfig) -> tuple[SeqState, Output]:
    if not st.phases:
        st = _evolve(st, phases=((Phase.PREFLIGHT.value, round(inp.t_s, 3)),), t_phase_s=inp.t_s)
    sit = situation(st.phase, inp, cfg)
    if st.phase is not Phase.DONE:                     # DONE is absorbing: nothing global leaves it
        if (sit.corridor_margin_m is not None and sit.corridor_margin_m < st.corridor_min_margin_m
                and (st.phase in FLIGHT_PHASES or st.phase in FAILSAFE_PHASES and inp.est_fresh)):
            st = _evolve(st, corridor_min_margin_m=sit.corridor_margin_m)
        for transition in GLOBAL_TRANSITIONS:
            taken = transition(st, inp, cfg, sit)
            if taken is not None:
                return taken
    return HANDLERS[st.phase](st, inp, cfg, sit)
