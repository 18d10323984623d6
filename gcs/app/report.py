"""What a flight leaves behind, as pure functions of plain values: the per-tick record the
summary needs, one ``ticks.csv`` row, the summary (``summary.json``) and the dashboard
``Snapshot``. No I/O and no clock: the runner passes everything in (docs/architecture.md,
"Summary JSON", lists the summary's keys)."""
from __future__ import annotations

import math
import textwrap
from types import MappingProxyType
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from contract.ids import LANDED_IN_AIR, LANDED_ON_GROUND
from gcs.control.cascade import ControlState
from gcs.control.guidance import AttitudeTarget, Reference
from gcs.estimation.estimator import Estimate, PadEstimate
from gcs.io.vehicle_events import VehicleStatus
from gcs.estimation.pad_frame import alignment_rad, along_plane, pad_normal, touchdown_point
from gcs.mission.sequencer import AbortReason, Phase, SeqState, SequencerConfig, spool_wait_s
from gcs.view.dashboard import Snapshot

TOUCHDOWN_H_M = 0.02        # CG this close to the touchdown plane: the summary's touchdown
LANDED_NAMES = MappingProxyType({LANDED_ON_GROUND: "ON_GROUND", LANDED_IN_AIR: "IN_AIR"})


@dataclass(frozen=True, slots=True)
class Touchdown:
    t_s: float
    pos_err_m: float            # in-plane distance from the touchdown point
    normal_speed_m_s: float     # from the previous tick's estimate
    tangential_speed_m_s: float
    att_err_deg: float          # body z against the pad's inward normal; updated while BONDED
    first_att_err_deg: float | None = None   # the same at the first contact, never updated

    def as_dict(self) -> dict:
        return {"t_s": self.t_s, "pos_err_m": self.pos_err_m, "normal_speed_m_s": self.normal_speed_m_s,
                "tangential_speed_m_s": self.tangential_speed_m_s, "att_err_deg": self.att_err_deg,
                "first_att_err_deg": self.att_err_deg if self.first_att_err_deg is None else self.first_att_err_deg}


@dataclass(frozen=True, slots=True)
class FlightRecord:
    """What the summary needs, folded tick by tick (``record``)."""
    hover_n: int = 0
    hover_sq_sum_m2: float = 0.0
    hover_max_m: float = 0.0
    touchdown: Touchdown | None = None
    prev_est: Estimate | None = None

    @property
    def hover_rms_m(self) -> float | None:
        return math.sqrt(self.hover_sq_sum_m2 / self.hover_n) if self.hover_n else None


def align_deg(est: Estimate, n: np.ndarray) -> float:
    """Angle between the body z axis and the pad's inward normal ``-n``, degrees."""
    return math.degrees(alignment_rad(est.dcm, n))


def record(rec: FlightRecord, st: SeqState, est: Estimate | None, pad: PadEstimate | None, now_s: float,
           cfg: SequencerConfig) -> FlightRecord:
    """The record after one tick: hover error in the first HOVER, the first touchdown in FLARE or
    ABORT, the final misalignment while BONDED."""
    if est is None:
        return rec
    if st.phase is Phase.HOVER and not st.after_abort:
        e = float(np.linalg.norm(est.pos_ned_m - cfg.hover_pos_ned_m))
        rec = replace(rec, hover_n=rec.hover_n + 1, hover_sq_sum_m2=rec.hover_sq_sum_m2 + e * e,
                      hover_max_m=max(rec.hover_max_m, e))
    if cfg.has_pad and st.phase in (Phase.FLARE, Phase.ABORT) and rec.touchdown is None and pad is not None:
        p_td, n = touchdown_point(pad.center_ned_m, pad.pitch_rad, cfg)
        if float((est.pos_ned_m - p_td) @ n) < TOUCHDOWN_H_M:
            v = (rec.prev_est or est).vel_ned_m_s
            vn = float(-(v @ n))
            d = est.pos_ned_m - p_td
            att = align_deg(est, n)
            rec = replace(rec, touchdown=Touchdown(
                round(now_s, 3), along_plane(d, n), vn, along_plane(v, n),
                att, att))
    if st.phase is Phase.BONDED and rec.touchdown is not None and pad is not None:
        _, n = touchdown_point(pad.center_ned_m, pad.pitch_rad, cfg)
        rec = replace(rec, touchdown=replace(rec.touchdown, att_err_deg=align_deg(est, n)))
    return replace(rec, prev_est=est)


def collective_saturated(collective: float) -> bool:
    """The collective at either end of its [0, 1] range (the dashboard's flag and the log's
    ``collective_saturated``: one rule)."""
    return collective >= 0.999 or collective <= 0.001


def pad_distance_m(est: Estimate, pad: PadEstimate, cfg: SequencerConfig) -> float:
    """Distance of the CG from the measured pad's touchdown point, m (dashboard and log)."""
    p_td, _ = touchdown_point(pad.center_ned_m, pad.pitch_rad, cfg)
    return math.dist(est.pos_ned_m.tolist(), p_td.tolist())


REF_COLUMNS = (("x_cmd_m", "y_cmd_m", "z_cmd_m"), ("vx_cmd_m_s", "vy_cmd_m_s", "vz_cmd_m_s"))


def tick_row(now_s: float, phase: Phase, events: Sequence[str], est: Estimate | None, target: AttitudeTarget | None,
             cs: ControlState, pad: PadEstimate | None, cfg: SequencerConfig, ref: Reference | None = None,
             abort_reason: str = "") -> dict:
    """One ``ticks.csv`` row (columns: ``gcs.io.recorder.TICK_COLUMNS``). ``ref``: what the
    loops tracked (``gcs.control.guidance.Reference``); an axis without one is left empty."""
    row = {"t_s": now_s, "phase": phase.value, "event": " | ".join(events)}
    if abort_reason not in ("", AbortReason.NONE.value):
        row["abort_reason"] = abort_reason
    if est is not None:
        p = est.pos_ned_m
        row["x_m"], row["y_m"], row["z_m"] = p.tolist()
        row["vx_m_s"], row["vy_m_s"], row["vz_m_s"] = est.vel_ned_m_s.tolist()
        row["roll_rad"], row["pitch_rad"], row["yaw_rad"] = est.euler
        row["p_rad_s"], row["q_rad_s"], row["r_rad_s"] = est.omega_frd_rad_s.tolist()
        row["corridor_margin_m"], row["mocap_age_s"] = cfg.corridor.margin_m(p), est.age_s(now_s)
        row["mocap_t_s"] = f"{est.t_s:.6f}"      # to the microsecond: a source clock may be large
        if pad is not None:
            row["pad_distance_m"] = pad_distance_m(est, pad, cfg)
    if target is not None:
        row.update(roll_cmd_rad=target.roll_rad, pitch_cmd_rad=target.pitch_rad, yaw_cmd_rad=target.yaw_rad,
                   collective=target.collective, collective_saturated=int(collective_saturated(target.collective)))
    row.update(i_u_m_s=cs.i_u, i_v_m_s=cs.i_v, i_vz_m_s=cs.i_vz)
    if pad is not None:
        row["pad_x_m"], row["pad_y_m"], row["pad_z_m"] = pad.center_ned_m.tolist()
        row["pad_pitch_rad"] = pad.pitch_rad
    if ref is not None:
        for names, values in zip(REF_COLUMNS, (ref.pos_ned_m, ref.vel_ned_m_s)):
            for k, x in zip(names, values.tolist()):
                if math.isfinite(x):
                    row[k] = x
    return row


@dataclass(frozen=True, slots=True)
class TickTiming:
    """One control tick as real time saw it (the runner keeps one per tick)."""
    phase: str              # the phase the tick ran in (after its sequencer step)
    gap_s: float | None     # since the previous tick (ground-station clock), None for the first
    late: bool              # missed the pacer's deadline (FreeRunning only)
    sent: bool              # a setpoint (SET_ATTITUDE_TARGET) went out
    compute_s: float        # wall time of the tick itself


def _rates(ticks: Sequence[TickTiming]) -> dict:
    """Setpoint rate (setpoints over the time the ticks cover: each tick covers the gap since the
    one before), deadline misses, the worst gap and the tick's compute time, for ``ticks``."""
    covered = sum(t.gap_s for t in ticks if t.gap_s is not None)
    sent = sum(1 for t in ticks if t.sent and t.gap_s is not None)
    gaps = [t.gap_s for t in ticks if t.gap_s is not None]
    compute = [t.compute_s for t in ticks]
    return {"ticks": len(ticks), "setpoints": sum(1 for t in ticks if t.sent),
            "setpoint_rate_hz": round(sent / covered, 2) if covered > 0 else None,
            "deadline_misses": sum(1 for t in ticks if t.late),
            "worst_gap_ms": round(1e3 * max(gaps), 2) if gaps else None,
            "tick_p50_ms": round(1e3 * float(np.percentile(compute, 50)), 3) if compute else None,
            "tick_p99_ms": round(1e3 * float(np.percentile(compute, 99)), 3) if compute else None,
            "tick_max_ms": round(1e3 * max(compute), 3) if compute else None}


def realtime(ticks: Sequence[TickTiming], deadline_s: float | None, bursts: int,
             log_write_s: Sequence[float] = ()) -> dict:
    """The summary's ``realtime`` section: the whole flight, then each phase entered (in the
    order first entered). ``deadline_s``: the pacer's (None in lockstep: simulated time has no
    deadline); ``bursts``: runs of misses, each logged once (the runner's count);
    ``log_write_s``: each tick's log write after the tick (the runner's ``log_wall_s``)."""
    phases: dict[str, list[TickTiming]] = {}
    for t in ticks:
        phases.setdefault(t.phase, []).append(t)
    ms = lambda q: round(1e3 * float(np.percentile(log_write_s, q)), 3) if len(log_write_s) else None  # noqa: E731
    return {"deadline_ms": None if deadline_s is None else round(1e3 * deadline_s, 3), "miss_bursts": bursts,
            **_rates(ticks), "log_write_p50_ms": ms(50), "log_write_p99_ms": ms(99),
            "phases": {name: _rates(ts) for name, ts in phases.items()}}


def realtime_line(rt: dict) -> str:
    """The console's one line on real time, after the outcome."""
    flare = rt["phases"].get("FLARE")
    hz = lambda v: "-" if v is None else f"{v:.0f} Hz"    # noqa: E731
    line = (f"real time: setpoints {hz(rt['setpoint_rate_hz'])}"
            + ("" if flare is None else f" (FLARE {hz(flare['setpoint_rate_hz'])})"))
    if rt["deadline_ms"] is None:
        line += ", lockstep (simulated time, no deadline)"
    else:
        line += (f", deadline misses {rt['deadline_misses']} in {rt['miss_bursts']} burst"
                 + ("" if rt["miss_bursts"] == 1 else "s")
                 + ("" if rt["worst_gap_ms"] is None else f" (worst gap {rt['worst_gap_ms']:.0f} ms)"))
    if rt["tick_p50_ms"] is not None:
        line += f", tick p50 {rt['tick_p50_ms']:.2f} ms p99 {rt['tick_p99_ms']:.2f} ms max {rt['tick_max_ms']:.2f} ms"
    return line


def summary(*, mission: str, st: SeqState, rec: FlightRecord, sim_time_s: float, wall_time_s: float,
            pad_nominal_pitch_rad: float | None, link_rx: int, link_tx: int, link_bad: int, link_foreign: int,
            straggler_timeouts: int, mocap_received: int | None, mocap_bad: int | None,
            mocap_rejected: int | None, tick_wall_s: Sequence[float], sitl_truth: dict | None,
            pad_rejected: int | None = None, mocap_gaps: int = 0,
            lockstep: dict | None = None, commands: dict | None = None, realtime: dict | None = None,
            approach_heading_rad: float = 0.0) -> dict:
    """The flight summary (``summary.json``); ``log_dir`` is added by the command line. Its
    positions are in the approach frame of heading ``approach_heading_rad``
    (gcs.estimation.approach_frame: the lab's NED for 0)."""
    margin = st.corridor_min_margin_m
    return {
        "mission": mission,
        "outcome": st.outcome or ("failsafe" if st.phase is not Phase.DONE else "aborted"),
        "abort_reason": st.abort_reason.value,
        "sim_time_s": round(sim_time_s, 3),
        "wall_time_s": round(wall_time_s, 3),
        # simulated over wall time: 1 in real time; how fast lockstep flies (docs/performance.md)
        "real_time_factor": round(sim_time_s / wall_time_s, 3) if wall_time_s > 0 else None,
        "hover_error_m": {"rms": rec.hover_rms_m, "max": rec.hover_max_m if rec.hover_n else None},
        "touchdown": None if rec.touchdown is None else rec.touchdown.as_dict(),
        "pad_pitch_deg": None if pad_nominal_pitch_rad is None else round(math.degrees(pad_nominal_pitch_rad), 3),
        "approach_heading_deg": round(math.degrees(approach_heading_rad), 3),
        "corridor": {"max_excursion_m": max(0.0, -margin) if math.isfinite(margin) else 0.0,
                     "min_margin_m": margin if math.isfinite(margin) else None,
                     "violated": bool(math.isfinite(margin) and margin < 0.0)},
        "phases": [{"name": n, "t_start_s": t} for n, t in st.phases],
        "flare": None if st.flare_switch_x_m is None else {
            "switch_x_m": st.flare_switch_x_m, "predicted_contact_s": st.flare_t_contact_s},
        # the response probe (gcs/control/probe.py): the delay it read, and the planner's delay with it
        "probe": None if st.probe_fit is None else {
            "fitted": st.flare_model is not None, "ticks": st.probe_fit.samples,
            "extra_delay_s": st.probe_fit.extra_delay_s if st.flare_model is not None else None,
            "delay_s": None if st.flare_model is None else st.flare_model.delay_s,
            "pitch_rms_deg": (round(math.degrees(st.probe_fit.rms_rad), 3) if math.isfinite(st.probe_fit.rms_rad)
                              else None)},
        "link": {"rx": link_rx, "tx": link_tx, "bad_packets": link_bad, "foreign": link_foreign,
                 "lockstep_straggler_timeouts": straggler_timeouts},
        "mocap": {"received": mocap_received, "bad": mocap_bad, "rejected": mocap_rejected,
                  "pad_rejected": pad_rejected, "gaps": mocap_gaps},
        "commands": commands,
        "preflight_failure": st.preflight_failure,
        "tick_wall_ms": None if not tick_wall_s else {
            "p50": 1e3 * float(np.percentile(tick_wall_s, 50)),
            "p99": 1e3 * float(np.percentile(tick_wall_s, 99)),
            "max": 1e3 * float(np.max(tick_wall_s)), "ticks": len(tick_wall_s)},
        "realtime": realtime,
        "lockstep": lockstep,
        "sitl_truth": sitl_truth,
    }


def _tup(v) -> tuple | None:
    return None if v is None else tuple(float(x) for x in v)


def runup_pct(st: SeqState, now_s: float, armed: bool, runup_s: float | None, cfg: SequencerConfig) -> float | None:
    """How far the autopilot's rotor run-up is, in %, as the sequencer estimates it (ArduPilot
    reports its run-up on no message: ``spool_wait_s`` from its H_RSC_* parameters): 0 before
    the spool-up and when disarmed, rising through SPOOL_UP, 100 once it has passed. None when
    the vehicle's run-up time is not known yet."""
    if not armed or st.phase in (Phase.PREFLIGHT, Phase.ARM):
        return 0.0
    if st.phase is not Phase.SPOOL_UP:
        return 100.0
    wait = spool_wait_s(runup_s, cfg)
    return None if wait is None else 100.0 * min(1.0, max(0.0, (now_s - st.t_phase_s) / wait))


def _ref(ref: Reference | None, field: str) -> tuple | None:
    """A reference vector as plain floats, None when no axis has a command."""
    v = None if ref is None else getattr(ref, field)
    return None if v is None or not np.isfinite(v).any() else tuple(float(x) for x in v)


def snapshot(*, now_s: float, mission: str, st: SeqState, est: Estimate | None, target: AttitudeTarget | None,
             cs: ControlState, pad: PadEstimate | None, vehicle: VehicleStatus, cfg: SequencerConfig,
             tilt_max_rad: float, runup_s: float | None, rpm: float | None, rates_hz: tuple[float, float, float],
             link_rtt_s: float | None, link_bad: int, mocap_rate_hz: float, mocap_bad: int, mocap_gaps: int,
             trend: Sequence[tuple[float, float, float, float, float]], events: Sequence[str],
             ref: Reference | None = None, approach_heading_rad: float = 0.0) -> Snapshot:
    """The dashboard's plain values (gcs/view/dashboard.py). ``rates_hz``: link rx, link tx, mocap;
    ``trend``: (altitude, north speed, pitch, collective, corridor margin) samples, oldest first;
    ``ref``: what the loops tracked this tick (an axis without a command stays NaN: a dash)."""
    pad_d = pad_a = None
    if est is not None and pad is not None:
        pad_d = pad_distance_m(est, pad, cfg)
        pad_a = math.radians(align_deg(est, pad_normal(pad.pitch_rad)))
    coll = None if target is None else float(target.collective)
    tilt_sat = target is not None and max(abs(target.roll_rad), abs(target.pitch_rad)) >= tilt_max_rad - 1e-6 \
        and st.phase is not Phase.FLARE
    texts = tuple(text for _, text in vehicle.statustext)
    return Snapshot(
        mission=mission, t_s=now_s, phase=st.phase.value, phase_t_s=now_s - st.t_phase_s,
        phases=tuple((n, float(t)) for n, t in st.phases), armed=vehicle.armed, mode=vehicle.mode_name,
        runup_pct=runup_pct(st, now_s, vehicle.armed, runup_s, cfg), rpm=rpm, landed_state=LANDED_NAMES.get(vehicle.landed_state, "?"),
        pos_ned_m=_tup(None if est is None else est.pos_ned_m), vel_ned_m_s=_tup(None if est is None else est.vel_ned_m_s),
        euler_rad=None if est is None else tuple(est.euler), omega_frd_rad_s=_tup(None if est is None else est.omega_frd_rad_s),
        cmd_euler_rad=None if target is None else (target.roll_rad, target.pitch_rad, target.yaw_rad), collective=coll,
        collective_saturated=coll is not None and collective_saturated(coll), tilt_saturated=tilt_sat,
        integrators_m_s=(cs.i_u, cs.i_v, cs.i_vz), pos_cmd_ned_m=_ref(ref, "pos_ned_m"), vel_cmd_ned_m_s=_ref(ref, "vel_ned_m_s"),
        pad_pos_ned_m=_tup(None if pad is None else pad.center_ned_m),
        pad_pitch_rad=None if pad is None else pad.pitch_rad, pad_distance_m=pad_d, pad_alignment_rad=pad_a,
        corridor_margin_m=None if est is None else cfg.corridor.margin_m(est.pos_ned_m),
        link_rx_hz=rates_hz[0], link_tx_hz=rates_hz[1], link_rtt_s=link_rtt_s,
        link_bad_packets=link_bad,
        heartbeat_age_s=None if vehicle.heartbeat_t_s is None else now_s - vehicle.heartbeat_t_s,
        mocap_rate_hz=mocap_rate_hz, mocap_age_s=None if est is None else est.age_s(now_s),
        mocap_bad_packets=mocap_bad, mocap_rejected=0 if est is None else est.rejected, mocap_gaps=mocap_gaps,
        statustext=texts[-8:], events=tuple(events),
        trend_alt_m=tuple(x[0] for x in trend), trend_speed_m_s=tuple(x[1] for x in trend),
        trend_pitch_rad=tuple(x[2] for x in trend), trend_collective=tuple(x[3] for x in trend),
        trend_margin_m=tuple(x[4] for x in trend),
        abort_reason=st.abort_reason.value, outcome=st.outcome, approach_heading_deg=math.degrees(approach_heading_rad))


# ground-station aborts that are failsafes (a fault took the decision), as opposed to the landing
# sequence, the operator's abort or a mission check
FAILSAFE_REASONS = frozenset(r.value for r in (AbortReason.CORRIDOR, AbortReason.MOCAP_LOST, AbortReason.LINK_LOST,
                                               AbortReason.LOW_BATTERY, AbortReason.TAKEOFF_TIMEOUT, AbortReason.CRASH))
DECISION_REASONS = frozenset(r.value for r in (AbortReason.NONE, AbortReason.LANDING_SEQUENCE, AbortReason.OPERATOR,
                                               AbortReason.PREFLIGHT, AbortReason.NO_FLARE_SOLUTION,
                                               AbortReason.PAD_CHECK, AbortReason.MISSED))


def truth_line(truth: dict) -> str:
    """The embedded SITL's own verdict, after the flight, for the operator's comparison: its
    first pad contact and the bounces (the ground station never decides from these)."""
    line = f"sitl truth: {truth['verdict']}"
    first = truth.get("first_contact")
    if first:
        line += (f", first contact {first['normal_speed_m_s']:.2f} m/s normal, "
                 f"{first['tangential_speed_m_s']:.2f} m/s tangential, {first['alignment_deg']:.1f} deg")
    bounces = truth.get("bounces")
    if bounces is not None:
        line += f", {bounces} bounce{'' if bounces == 1 else 's'}"
    return line


def exit_report(summary: dict, events: Sequence[str] = (), n_events: int = 6, width: int | None = None) -> list[str]:
    """What stays on the operator's screen when the flight ends (the dashboard is gone by then):
    the outcome and its reason, the first contact as the ground station measured it, the corridor
    margin, the failsafes that fired, refused commands, real time, the SITL's verdict when there
    is one, the last sequencer events (the cause of an abort or a crash) and where the logs are.
    ``summary``: ``summary()``'s dict with ``log_dir``; ``events``: the runner's event lines;
    ``width``: the terminal's columns, to wrap at words with an indent (None: one line each)."""
    rtf = summary.get("real_time_factor")
    lines = [f"outcome: {summary['outcome']} (reason {summary['abort_reason']}), sim {summary['sim_time_s']:.1f} s, "
             f"wall {summary['wall_time_s']:.1f} s" + ("" if rtf is None else f" ({rtf:.1f}x real time)")]
    td = summary.get("touchdown")
    if td is not None:
        first = td.get("first_att_err_deg", td["att_err_deg"])
        line = (f"first contact (ground station): t {td['t_s']:.2f} s, {td['normal_speed_m_s']:.2f} m/s normal, "
                f"{td['tangential_speed_m_s']:.2f} m/s along the plate, {td['pos_err_m']:.2f} m from the "
                f"touchdown point, misalignment {first:.1f} deg")
        if summary["outcome"] == "bonded":
            line += f"; {td['att_err_deg']:.1f} deg once bonded"
        lines.append(line)
    elif summary.get("pad_pitch_deg") is not None:
        lines.append("first contact (ground station): none, the pad was not touched")
    corridor = summary["corridor"]
    if corridor["min_margin_m"] is None:
        lines.append("corridor: never measured (no pose in a watched phase)")
    elif corridor["violated"]:
        lines.append(f"corridor: LEFT, by up to {corridor['max_excursion_m']:.2f} m")
    else:
        lines.append(f"corridor: never left, closest {corridor['min_margin_m']:.2f} m inside")
    fired = [f"{p['name']} at {p['t_start_s']:.2f} s" for p in summary["phases"]
             if p["name"] in ("FAILSAFE_LAND", "LINK_LOST")]
    if summary["abort_reason"] in FAILSAFE_REASONS:
        fired.insert(0, f"abort {summary['abort_reason']}")
    if summary.get("outcome") == "timeout":
        fired.append(f"simulated-time limit {summary.get('max_sim_time_s')} s")
    lines.append("failsafes: " + (", ".join(fired) if fired else "none"))
    commands = summary.get("commands") or {}
    failures = commands.get("failures") or []
    if failures:
        lines.append(f"commands refused or unanswered: {len(failures)} ("
                     + ", ".join(f"{f['command']} {f['result']} at {f['t_sent_s']:.2f} s" for f in failures[:4])
                     + (", ..." if len(failures) > 4 else "") + ")")
    if summary.get("preflight_failure"):
        lines.append(f"preflight: {summary['preflight_failure']}")
    if summary.get("realtime"):
        lines.append(realtime_line(summary["realtime"]))
    if summary.get("sitl_truth") is not None:
        lines.append(truth_line(summary["sitl_truth"]))
    tail = list(events)[-n_events:]
    if tail:
        lines.append("last events:")
        lines.extend(f"  {e}" for e in tail)
    log_dir = summary.get("log_dir")
    if log_dir:
        lines.append(f"logs: {log_dir} (figures: gcs plot {log_dir}; playback: gcs replay {log_dir})")
    if width is None:
        return lines
    indent = lambda line: " " * (len(line) - len(line.lstrip()) + 4)  # noqa: E731
    return [part for line in lines for part in textwrap.wrap(line, max(20, width - 1), subsequent_indent=indent(line),
                                                             break_long_words=False, break_on_hyphens=False)]
