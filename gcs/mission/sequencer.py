"""The mission sequencer: an explicit state machine, one pure transition function.

    PREFLIGHT -> ARM -> SPOOL_UP -> TAKEOFF -> HOVER -> APPROACH -> FLARE -> ABORT
        ABORT -> BONDED -> DISARM -> DONE                     (the Velcro caught: rotor down, disarm)
        ABORT -> RECOVER -> HOVER -> LAND -> DISARM -> DONE    (missed: recover in the corridor)
    hover-only missions: HOVER -> LAND -> DISARM -> DONE
    failsafes: any flight phase -> FAILSAFE_LAND (mocap lost) | LINK_LOST (no heartbeat) -> DONE;
               a predicted corridor breach -> ABORT (approach) or RECOVER (elsewhere)

``step(state, inputs, cfg) -> (state, output)``: the output holds the guidance for the
control cascade this tick, the link requests to issue, and the events to log. The abort
runs after every flare, whether or not the vehicle touched down, as in the paper. DONE is
absorbing.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from gcs.control.approach import glide_angle_rad, glide_z
from gcs.control.brake import BrakePlan, brake_here, brake_plan
from gcs.control.cascade import first_order
from gcs.control.corridor import Corridor
from gcs.control.flare import FlareModel, FlarePlan, plan_flare
from gcs.control.guidance import (Approach, Brake, Flare, Guidance, Hover, Idle, Land,  # noqa: F401
                                  OpenLoopAttitude, Silent)
from gcs.estimation.bond import looks_bonded
from gcs.estimation.estimator import Estimate, PadEstimate
from gcs.estimation.pad_frame import alignment_rad, touchdown_point


class Phase(str, enum.Enum):
    PREFLIGHT = "PREFLIGHT"
    ARM = "ARM"
    SPOOL_UP = "SPOOL_UP"
    TAKEOFF = "TAKEOFF"
    HOVER = "HOVER"
    APPROACH = "APPROACH"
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
    MISSED = "missed"                       # moving away from the pad before any contact
    CRASH = "crash"


class Request(str, enum.Enum):
    MODE_GUIDED = "mode_guided"
    MODE_LAND = "mode_land"
    ARM = "arm"
    DISARM = "disarm"
    FORCE_DISARM = "force_disarm"
    INTERLOCK_HIGH = "interlock_high"
    INTERLOCK_LOW = "interlock_low"
    SET_PARAMS = "set_params"           # the vehicle parameters the mission relies on (GUID_TIMEOUT)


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
    preflight_timeout_s: float = 30.0
    spool_timeout_s: float = 15.0
    glide_rad: float | None = None
    switch_offset_tol_m: float = 0.15     # switch only when the predicted contact is this near the centre
    go_around_contact_s: float = 0.25     # no flare solution this close to the pad: abort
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
    brake_decel_m_s2: float = 6.0
    hover_collective: float = 0.56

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
    spool_ok: bool
    landed: bool
    operator_abort: bool = False
    crash_reported: bool = False
    battery_low: bool = False
    dt_s: float = 0.01
    mocap_rate_ok: bool = True
    params_ok: bool = True
    link_fresh: bool = True              # vehicle telemetry younger than link_stale_s


@dataclass(frozen=True, slots=True)
class SeqState:
    phase: Phase = Phase.PREFLIGHT
    t_phase_s: float = 0.0
    phases: tuple = ()                 # ((name, t_start_s), ...)
    abort_reason: AbortReason = AbortReason.NONE
    outcome: str | None = None         # set on DONE: landed | bonded | aborted | crashed | failsafe
    after_abort: bool = False
    arrived_s: float | None = None
    still_since_s: float | None = None
    t_request_s: float = -1e9
    pitch_cmd_rad: float = 0.0
    approach_vx_m_s: float = 0.0
    flare_plan: FlarePlan | None = None
    flare_switch_x_m: float | None = None
    flare_t_contact_s: float | None = None
    corridor_min_margin_m: float = math.inf
    preflight_failure: str | None = None
    bonded: bool = False
    failsafe_brake: BrakePlan | None = None


@dataclass(frozen=True, slots=True)
class Output:
    guidance: Guidance
    requests: tuple = ()
    events: tuple = ()


FLIGHT_PHASES = {Phase.TAKEOFF, Phase.HOVER, Phase.APPROACH, Phase.FLARE, Phase.ABORT, Phase.RECOVER, Phase.LAND}


def _go(st: SeqState, phase: Phase, t: float, **kw) -> SeqState:
    return replace(st, phase=phase, t_phase_s=t, phases=st.phases + ((phase.value, round(t, 3)),),
                   arrived_s=None, still_since_s=None, t_request_s=-1e9, **kw)


def _retry(st: SeqState, t: float, cfg: SequencerConfig) -> bool:
    return t - st.t_request_s >= cfg.request_retry_s


def pad_target(inp: Inputs, cfg: SequencerConfig) -> tuple[np.ndarray, float]:
    """Pad centre and pitch: measured by mocap in closed loop, the mission's numbers in open loop."""
    if cfg.closed_loop_flare and inp.pad is not None:
        return inp.pad.center_ned_m, inp.pad.pitch_rad
    return np.asarray(cfg.pad_nominal_center_ned_m), float(cfg.pad_nominal_pitch_rad)


def pitch_rate(est: Estimate) -> float:
    """Euler pitch rate from body rates: theta' = q cos(phi) - r sin(phi)."""
    roll = est.euler[0]
    return float(est.omega_frd_rad_s[1] * math.cos(roll) - est.omega_frd_rad_s[2] * math.sin(roll))


def _brake(est: Estimate, cfg: SequencerConfig) -> Brake:
    return brake_here(est, cfg.corridor.ceiling_m, cfg.hover_yaw_rad, cfg.brake_tilt_rad)


def step(st: SeqState, inp: Inputs, cfg: SequencerConfig) -> tuple[SeqState, Output]:
    t = inp.t_s
    if not st.phases:
        st = replace(st, phases=((Phase.PREFLIGHT.value, round(t, 3)),), t_phase_s=t)
    ph = st.phase
    idle = Idle(cfg.zero_thrust_collective)
    events: list[str] = []

    if ph is Phase.DONE:
        return st, Output(Silent() if inp.armed is False else idle)

    if inp.est is not None:
        st = replace(st, corridor_min_margin_m=min(st.corridor_min_margin_m, cfg.corridor.margin_m(inp.est.pos_ned_m))
                     if ph in FLIGHT_PHASES else st.corridor_min_margin_m)

    # ---- global transitions: crash, link loss, mocap loss
    if inp.crash_reported and st.outcome is None and ph is not Phase.BONDED and not st.bonded:
        st = _go(st, Phase.DONE, t, outcome="crashed", abort_reason=AbortReason.CRASH)
        return st, Output(idle, (Request.INTERLOCK_LOW, Request.FORCE_DISARM), ("crash reported by the vehicle",))
    if ph in FLIGHT_PHASES | {Phase.FAILSAFE_LAND} and not inp.link_ok:
        st = _go(st, Phase.LINK_LOST, t, abort_reason=AbortReason.LINK_LOST)
        return st, Output(Silent(), (), ("vehicle heartbeat lost: stop commanding (vehicle GUID_TIMEOUT lands it)",))
    if ph in FLIGHT_PHASES and not inp.est_fresh:
        plan = brake_plan(inp.est, cfg.brake_decel_m_s2, cfg.hover_collective, cfg.zero_thrust_collective,
                          cfg.flare_model) if inp.est is not None else None
        st = _go(st, Phase.FAILSAFE_LAND, t, abort_reason=AbortReason.MOCAP_LOST, failsafe_brake=plan)
        return st, Output(plan.guidance if plan else Silent(), (),
                          ("mocap lost in flight: open-loop brake, then vehicle LAND mode",))
    if ph in (Phase.TAKEOFF, Phase.HOVER, Phase.APPROACH, Phase.RECOVER) and inp.est is not None:
        ahead = inp.est.pos_ned_m + cfg.corridor_lookahead_s * inp.est.vel_ned_m_s
        if cfg.corridor.margin_m(ahead, ends=ph is not Phase.APPROACH) < 0.0 and not (
                ph is Phase.RECOVER and st.abort_reason is AbortReason.CORRIDOR):
            nxt = Phase.ABORT if ph is Phase.APPROACH else Phase.RECOVER
            st = _go(st, nxt, t, abort_reason=AbortReason.CORRIDOR, after_abort=True)
            return st, Output(_brake(inp.est, cfg), (), ("corridor breach predicted: abort",))

    est = inp.est
    if ph is Phase.PREFLIGHT:
        missing = [name for name, ok in (("link", inp.link_ok), ("mocap", inp.est_fresh),
                                         ("mocap_rate", inp.mocap_rate_ok or not inp.est_fresh),
                                         ("vehicle_params", inp.params_ok or not inp.link_ok),
                                         ("pad", inp.pad is not None or not cfg.has_pad)) if not ok]
        if missing and t - st.t_phase_s > cfg.preflight_timeout_s:
            st = _go(st, Phase.DONE, t, outcome="aborted", abort_reason=AbortReason.PREFLIGHT,
                     preflight_failure=",".join(missing))
            return st, Output(Silent(), (), (f"preflight failed: {', '.join(missing)}",))
        if missing:
            if "vehicle_params" in missing and _retry(st, t, cfg):
                return replace(st, t_request_s=t), Output(idle, (Request.SET_PARAMS,))
            return st, Output(idle)
        if inp.guided:
            return _go(st, Phase.ARM, t), Output(idle, (Request.ARM,), ("preflight ok",))
        if _retry(st, t, cfg):
            return replace(st, t_request_s=t), Output(idle, (Request.MODE_GUIDED,))
        return st, Output(idle)

    if ph is Phase.ARM:
        if inp.armed:
            return _go(st, Phase.SPOOL_UP, t), Output(idle, (Request.INTERLOCK_HIGH,), ("armed",))
        if _retry(st, t, cfg) and t - st.t_phase_s > 0.5:
            return replace(st, t_request_s=t), Output(idle, (Request.INTERLOCK_LOW, Request.ARM))
        return st, Output(idle)

    if ph is Phase.SPOOL_UP:
        if inp.spool_ok:
            return _go(st, Phase.TAKEOFF, t), Output(idle, (), ("rotor at governed speed",))
        if t - st.t_phase_s > cfg.spool_timeout_s:
            st = _go(st, Phase.DISARM, t, abort_reason=AbortReason.TAKEOFF_TIMEOUT, after_abort=True)
            return st, Output(idle, (Request.INTERLOCK_LOW, Request.DISARM), ("rotor did not spool up",))
        if _retry(st, t, cfg) and t - st.t_phase_s > 1.0:
            return replace(st, t_request_s=t), Output(idle, (Request.INTERLOCK_HIGH,))
        return st, Output(idle)

    if ph is Phase.TAKEOFF:
        hv = Hover(cfg.hover_pos_ned_m, cfg.hover_yaw_rad)
        if np.linalg.norm(est.pos_ned_m - cfg.hover_pos_ned_m) < cfg.tolerance_m:
            return _go(st, Phase.HOVER, t), Output(hv, (), ("hover point reached",))
        if t - st.t_phase_s > cfg.takeoff_timeout_s:
            st = _go(st, Phase.LAND, t, abort_reason=AbortReason.TAKEOFF_TIMEOUT, after_abort=True)
            return st, Output(hv, (), ("takeoff timeout: landing",))
        return st, Output(hv)

    if ph is Phase.HOVER:
        target = cfg.recover_pos_ned_m if st.after_abort else cfg.hover_pos_ned_m
        hv = Hover(target, cfg.hover_yaw_rad)
        hold = cfg.recover_hold_s if st.after_abort else cfg.hold_s
        if inp.operator_abort:
            return _go(st, Phase.LAND, t, abort_reason=AbortReason.OPERATOR, after_abort=True), Output(hv, (), ("operator abort: landing",))
        if t - st.t_phase_s >= hold:
            if cfg.has_pad and not st.after_abort:
                if inp.battery_low:
                    st = _go(st, Phase.LAND, t, abort_reason=AbortReason.LOW_BATTERY, after_abort=True)
                    return st, Output(hv, (), ("battery below reserve: no landing attempt",))
                return _go(st, Phase.APPROACH, t, approach_vx_m_s=0.0), Output(hv, (), ("approach",))
            return _go(st, Phase.LAND, t), Output(hv, (), ("landing",))
        return st, Output(hv)

    if ph is Phase.APPROACH:
        center, pitch = pad_target(inp, cfg)
        p_td, n = touchdown_point(center, pitch, cfg)
        gamma = glide_angle_rad(pitch, cfg.glide_rad)
        vx_target = cfg.approach_speed_m_s * math.cos(gamma)
        vx = min(vx_target, st.approach_vx_m_s + cfg.approach_accel_m_s2 * inp.dt_s)
        vz_ff = vx * math.tan(gamma)
        z_cmd = max(glide_z(float(est.pos_ned_m[0]), p_td, gamma), -(cfg.corridor.ceiling_m - 0.15))
        g = Approach(float(center[1]), z_cmd, vx, vz_ff, 0.0)
        st = replace(st, approach_vx_m_s=vx)
        if inp.operator_abort or inp.battery_low or not inp.link_fresh:
            reason = AbortReason.OPERATOR if inp.operator_abort else (
                AbortReason.LOW_BATTERY if inp.battery_low else AbortReason.LINK_LOST)
            return _go(st, Phase.ABORT, t, abort_reason=reason), Output(g, (), (f"abort: {reason.value}",))
        if cfg.corridor.margin_m(est.pos_ned_m) < 0.0:
            return _go(st, Phase.ABORT, t, abort_reason=AbortReason.CORRIDOR), Output(g, (), ("abort: corridor",))
        if cfg.closed_loop_flare:
            plan = plan_flare(est.pos_ned_m, est.vel_ned_m_s, est.euler[1], est.euler[1], center, pitch,
                              cfg.skid_depth_m, cfg.flare_model, pitch_rate(est))
            if plan.feasible and abs(plan.offset_m) <= cfg.switch_offset_tol_m and vx >= 0.95 * vx_target:
                st = _go(st, Phase.FLARE, t, pitch_cmd_rad=est.euler[1], flare_plan=plan,
                         flare_switch_x_m=float(est.pos_ned_m[0]), flare_t_contact_s=plan.t_contact_s)
                return st, Output(g, (), (f"flare: online switch at x = {est.pos_ned_m[0]:.2f} m, "
                                          f"contact predicted in {plan.t_contact_s:.2f} s",))
            if plan.t_contact_s < cfg.go_around_contact_s:
                return _go(st, Phase.ABORT, t, abort_reason=AbortReason.NO_FLARE_SOLUTION), Output(g, (), ("abort: no flare solution",))
        else:
            x_sw = cfg.x_switch_m if cfg.x_switch_m is not None else float(p_td[0]) - 0.5
            if est.pos_ned_m[0] >= x_sw:
                st = _go(st, Phase.FLARE, t, pitch_cmd_rad=est.euler[1], flare_switch_x_m=float(est.pos_ned_m[0]))
                return st, Output(g, (), (f"flare: x_switch {x_sw:.2f} m crossed",))
        return st, Output(g)

    if ph is Phase.FLARE:
        center, pitch = pad_target(inp, cfg)
        theta_cmd = first_order(st.pitch_cmd_rad, pitch, cfg.flare_tau_s, inp.dt_s)
        thrust = None
        plan = st.flare_plan
        elapsed = t - st.t_phase_s
        if cfg.closed_loop_flare:
            p_td, n = touchdown_point(center, pitch, cfg)
            h = float((est.pos_ned_m - p_td) @ n)
            if h > cfg.contact_h_m:
                plan = plan_flare(est.pos_ned_m, est.vel_ned_m_s, est.euler[1], theta_cmd, center, pitch,
                                  cfg.skid_depth_m, cfg.flare_model, pitch_rate(est))
                thrust = plan.thrust_n
            else:
                thrust = 0.0   # at the pad: stop pushing away from it, let the Velcro take it
        p_td, _ = touchdown_point(center, pitch, cfg)
        g = Flare(theta_cmd, 0.0, float(center[1]), float(p_td[2]), thrust)
        st = replace(st, pitch_cmd_rad=theta_cmd, flare_plan=plan)
        t_contact = st.flare_t_contact_s if st.flare_t_contact_s is not None else cfg.flare_max_s
        p_td, n = touchdown_point(center, pitch, cfg)
        receding = float(-(est.vel_ned_m_s @ n)) < -cfg.missed_speed_m_s and float((est.pos_ned_m - p_td) @ n) > 0.1
        if receding:
            return _go(st, Phase.ABORT, t, abort_reason=AbortReason.MISSED), Output(g, (), ("missed: moving away from the pad",))
        if elapsed >= min(cfg.flare_max_s, t_contact + 0.35) or inp.operator_abort:
            reason = AbortReason.OPERATOR if inp.operator_abort else AbortReason.LANDING_SEQUENCE
            return _go(st, Phase.ABORT, t, abort_reason=reason), Output(g, (), ("abort sequence (runs after every flare)",))
        return st, Output(g)

    if ph is Phase.ABORT:
        g = _brake(est, cfg)
        center, pitch = pad_target(inp, cfg) if cfg.has_pad else (None, None)
        p_td, n = touchdown_point(center, pitch, cfg) if center is not None else (None, None)
        if center is not None and looks_bonded(est, float((est.pos_ned_m - p_td) @ n), alignment_rad(est.rot, n)):
            since = st.still_since_s if st.still_since_s is not None else t
            st = replace(st, still_since_s=since)
            if t - since >= 0.3:
                st = _go(st, Phase.BONDED, t, abort_reason=st.abort_reason)
                return st, Output(g, (Request.INTERLOCK_LOW,), ("bonded to the pad: rotor down, disarming",))
        else:
            st = replace(st, still_since_s=None)
        if t - st.t_phase_s >= 0.6:
            return _go(st, Phase.RECOVER, t, after_abort=True), Output(g, (), ("missed: recovering",))
        return st, Output(g)

    if ph is Phase.BONDED:
        # rotor down first (interlock low), then the disarm phase
        if t - st.t_phase_s >= cfg.bonded_settle_s or not inp.armed:
            return _go(st, Phase.DISARM, t, bonded=True), Output(idle, (Request.DISARM,), ())
        return st, Output(idle)

    if ph is Phase.RECOVER:
        slow = float(np.linalg.norm(est.vel_ned_m_s[:2])) < 0.3
        braked = st.arrived_s is not None or slow
        if slow and st.arrived_s is None:
            st = replace(st, arrived_s=t)
        g = Hover(cfg.recover_pos_ned_m, cfg.hover_yaw_rad, cfg.brake_tilt_rad) if braked else _brake(est, cfg)
        if np.linalg.norm(est.pos_ned_m - cfg.recover_pos_ned_m) < cfg.tolerance_m * 2:
            return _go(st, Phase.HOVER, t), Output(g, (), ("recovered",))
        return st, Output(g)

    if ph is Phase.LAND:
        here = np.array([cfg.recover_pos_ned_m[0], cfg.recover_pos_ned_m[1], 0.0]) if st.after_abort and cfg.has_pad \
            else np.array([cfg.hover_pos_ned_m[0], cfg.hover_pos_ned_m[1], 0.0])
        g = Land(here, cfg.hover_yaw_rad, cfg.landing_descent_m_s)
        low = float(-est.pos_ned_m[2]) < cfg.skid_depth_m + 0.05 and abs(float(est.vel_ned_m_s[2])) < 0.15
        if low or inp.landed:
            since = st.still_since_s if st.still_since_s is not None else t
            st = replace(st, still_since_s=since)
            if t - since > 0.5:
                st = _go(st, Phase.DISARM, t)
                return st, Output(idle, (Request.INTERLOCK_LOW, Request.DISARM), ("touchdown: disarming",))
        else:
            st = replace(st, still_since_s=None)
        return st, Output(g)

    if ph is Phase.DISARM:
        if not inp.armed:
            outcome = "bonded" if st.bonded else ("aborted" if st.after_abort else "landed")
            return _go(st, Phase.DONE, t, outcome=outcome), Output(Silent(), (), ("disarmed",))
        if _retry(st, t, cfg):
            return replace(st, t_request_s=t), Output(idle, (Request.INTERLOCK_LOW, Request.DISARM))
        return st, Output(idle)

    if ph is Phase.FAILSAFE_LAND:
        if not inp.armed:
            return _go(st, Phase.DONE, t, outcome="failsafe"), Output(Silent(), (), ("vehicle landed and disarmed itself",))
        plan = st.failsafe_brake
        if plan is not None and t - st.t_phase_s < plan.duration_s:
            return st, Output(plan.guidance)
        if _retry(st, t, cfg):
            return replace(st, t_request_s=t), Output(Silent(), (Request.MODE_LAND,))
        return st, Output(Silent())

    if ph is Phase.LINK_LOST:
        on_ground = inp.est is not None and inp.est_fresh and float(-inp.est.pos_ned_m[2]) < cfg.skid_depth_m + 0.1 \
            and float(np.linalg.norm(inp.est.vel_ned_m_s)) < 0.1
        if on_ground or t - st.t_phase_s > cfg.link_lost_watch_s:
            since = st.still_since_s if st.still_since_s is not None else t
            st = replace(st, still_since_s=since)
            if t - since >= 1.0 or t - st.t_phase_s > cfg.link_lost_watch_s:
                return _go(st, Phase.DONE, t, outcome="failsafe"), Output(Silent(), (), ("vehicle down after link loss",))
        else:
            st = replace(st, still_since_s=None)
        return st, Output(Silent())

    raise AssertionError(f"unhandled phase {ph}")  # pragma: no cover
