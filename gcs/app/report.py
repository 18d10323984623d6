"""What a flight leaves behind, as pure functions of plain values: the per-tick record the
summary needs, one ``ticks.csv`` row, the summary (``summary.json``) and the dashboard
``Snapshot``. No I/O and no clock: the runner passes everything in (docs/architecture.md,
"Summary JSON", lists the summary's keys)."""
from __future__ import annotations

import math
from types import MappingProxyType
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from contract.ids import LANDED_IN_AIR, LANDED_ON_GROUND
from gcs.control.cascade import ControlState
from gcs.control.guidance import AttitudeTarget, Reference
from gcs.estimation.estimator import Estimate, PadEstimate
from gcs.io.vehicle_events import VehicleStatus
from gcs.estimation.pad_frame import alignment_rad, pad_normal, touchdown_point
from gcs.mission.sequencer import Phase, SeqState, SequencerConfig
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

    def as_dict(self) -> dict:
        return {"t_s": self.t_s, "pos_err_m": self.pos_err_m, "normal_speed_m_s": self.normal_speed_m_s,
                "tangential_speed_m_s": self.tangential_speed_m_s, "att_err_deg": self.att_err_deg}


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
    return math.degrees(alignment_rad(est.rot, n))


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
            rec = replace(rec, touchdown=Touchdown(
                round(now_s, 3), float(np.linalg.norm(d - (d @ n) * n)), vn, float(np.linalg.norm(v + vn * n)),
                align_deg(est, n)))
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
    return float(np.linalg.norm(est.pos_ned_m - p_td))


REF_COLUMNS = (("x_cmd_m", "y_cmd_m", "z_cmd_m"), ("vx_cmd_m_s", "vy_cmd_m_s", "vz_cmd_m_s"))


def tick_row(now_s: float, phase: Phase, events: Sequence[str], est: Estimate | None, target: AttitudeTarget | None,
             cs: ControlState, pad: PadEstimate | None, cfg: SequencerConfig, ref: Reference | None = None) -> dict:
    """One ``ticks.csv`` row (columns: ``gcs.io.recorder.TICK_COLUMNS``). ``ref``: what the
    loops tracked (``gcs.control.guidance.Reference``); an axis without one is left empty."""
    row = {"t_s": now_s, "phase": phase.value, "event": " | ".join(events)}
    if est is not None:
        row.update(zip(("x_m", "y_m", "z_m"), map(float, est.pos_ned_m)))
        row.update(zip(("vx_m_s", "vy_m_s", "vz_m_s"), map(float, est.vel_ned_m_s)))
        row.update(zip(("roll_rad", "pitch_rad", "yaw_rad"), est.euler))
        row.update(zip(("p_rad_s", "q_rad_s", "r_rad_s"), map(float, est.omega_frd_rad_s)))
        row["corridor_margin_m"] = cfg.corridor.margin_m(est.pos_ned_m)
        row["mocap_age_s"] = est.age_s(now_s)
        if pad is not None:
            row["pad_distance_m"] = pad_distance_m(est, pad, cfg)
    if target is not None:
        row.update(roll_cmd_rad=target.roll_rad, pitch_cmd_rad=target.pitch_rad, yaw_cmd_rad=target.yaw_rad,
                   collective=target.collective, collective_saturated=int(collective_saturated(target.collective)))
    row.update(i_u_m_s=cs.i_u, i_v_m_s=cs.i_v, i_vz_m_s=cs.i_vz)
    if pad is not None:
        row.update(zip(("pad_x_m", "pad_y_m", "pad_z_m"), map(float, pad.center_ned_m)))
        row["pad_pitch_rad"] = pad.pitch_rad
    if ref is not None:
        for names, values in zip(REF_COLUMNS, (ref.pos_ned_m, ref.vel_ned_m_s)):
            row.update((k, float(v)) for k, v in zip(names, values) if math.isfinite(v))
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


def realtime(ticks: Sequence[TickTiming], deadline_s: float | None, bursts: int) -> dict:
    """The summary's ``realtime`` section: the whole flight, then each phase entered (in the
    order first entered). ``deadline_s``: the pacer's (None in lockstep: simulated time has no
    deadline); ``bursts``: runs of misses, each logged once (the runner's count)."""
    phases: dict[str, list[TickTiming]] = {}
    for t in ticks:
        phases.setdefault(t.phase, []).append(t)
    return {"deadline_ms": None if deadline_s is None else round(1e3 * deadline_s, 3), "miss_bursts": bursts,
            **_rates(ticks), "phases": {name: _rates(ts) for name, ts in phases.items()}}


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
            pad_rejected: int | None = None,
            lockstep: dict | None = None, commands: dict | None = None, realtime: dict | None = None) -> dict:
    """The flight summary (``summary.json``); ``log_dir`` is added by the command line."""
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
        "corridor": {"max_excursion_m": max(0.0, -margin) if math.isfinite(margin) else 0.0,
                     "min_margin_m": margin if math.isfinite(margin) else None,
                     "violated": bool(math.isfinite(margin) and margin < 0.0)},
        "phases": [{"name": n, "t_start_s": t} for n, t in st.phases],
        "flare": None if st.flare_switch_x_m is None else {
            "switch_x_m": st.flare_switch_x_m, "predicted_contact_s": st.flare_t_contact_s},
        "link": {"rx": link_rx, "tx": link_tx, "bad_packets": link_bad, "foreign": link_foreign,
                 "lockstep_straggler_timeouts": straggler_timeouts},
        "mocap": {"received": mocap_received, "bad": mocap_bad, "rejected": mocap_rejected,
                  "pad_rejected": pad_rejected},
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


def snapshot(*, now_s: float, mission: str, st: SeqState, est: Estimate | None, target: AttitudeTarget | None,
             cs: ControlState, pad: PadEstimate | None, vehicle: VehicleStatus, cfg: SequencerConfig,
             tilt_max_rad: float, governed_rpm: float, rates_hz: tuple[float, float, float],
             link_rtt_s: float | None, link_bad: int, mocap_rate_hz: float, mocap_bad: int,
             trend: Sequence[tuple[float, float, float]], events: Sequence[str]) -> Snapshot:
    """The dashboard's plain values (gcs/view/dashboard.py). ``rates_hz``: link rx, link tx, mocap;
    ``trend``: (altitude, north speed, pitch) samples, oldest first."""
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
        spool_pct=100.0 * vehicle.rpm / governed_rpm, landed_state=LANDED_NAMES.get(vehicle.landed_state, "?"),
        pos_ned_m=_tup(None if est is None else est.pos_ned_m), vel_ned_m_s=_tup(None if est is None else est.vel_ned_m_s),
        euler_rad=None if est is None else tuple(est.euler), omega_frd_rad_s=_tup(None if est is None else est.omega_frd_rad_s),
        cmd_euler_rad=None if target is None else (target.roll_rad, target.pitch_rad, target.yaw_rad), collective=coll,
        collective_saturated=coll is not None and collective_saturated(coll), tilt_saturated=tilt_sat,
        integrators_m_s=(cs.i_u, cs.i_v, cs.i_vz), pos_cmd_ned_m=None, vel_cmd_ned_m_s=None,
        pad_pos_ned_m=_tup(None if pad is None else pad.center_ned_m),
        pad_pitch_rad=None if pad is None else pad.pitch_rad, pad_distance_m=pad_d, pad_alignment_rad=pad_a,
        corridor_margin_m=None if est is None else cfg.corridor.margin_m(est.pos_ned_m),
        link_rx_hz=rates_hz[0], link_tx_hz=rates_hz[1], link_rtt_s=link_rtt_s,
        link_lost=link_bad, heartbeat_age_s=None if vehicle.heartbeat_t_s is None else now_s - vehicle.heartbeat_t_s,
        mocap_rate_hz=mocap_rate_hz, mocap_age_s=None if est is None else est.age_s(now_s),
        mocap_dropouts=mocap_bad, mocap_rejected=0 if est is None else est.rejected,
        statustext=texts[-8:], events=tuple(events),
        trend_alt_m=tuple(a for a, _, _ in trend), trend_speed_m_s=tuple(v for _, v, _ in trend),
        trend_pitch_rad=tuple(p for _, _, p in trend),
        abort_reason=st.abort_reason.value, outcome=st.outcome)
