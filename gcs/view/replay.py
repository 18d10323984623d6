"""``gcs replay LOGDIR``: a recorded flight played back through the live dashboard (or as plain
lines when not on a terminal), at 1x or faster, from its ticks.csv."""
from __future__ import annotations

import json
import math
from collections import deque
from pathlib import Path

from gcs.io.clock import monotonic_s, sleep_s
from gcs.view.dashboard import Snapshot, plain_line
from gcs.view.plot import load_ticks


def _f(v) -> float | None:
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def _vec(d, keys, i):
    vals = [_f(d[k][i]) for k in keys]
    return None if any(v is None for v in vals) else tuple(vals)


def _abort_reason(d, i, summary: dict, last: bool) -> str:
    """The abort reason the ground station held at this tick (the log's column); a log from before
    that column shows the summary's at its last tick only."""
    if "abort_reason" in d:
        v = d["abort_reason"][i]
        return "" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
    return summary.get("abort_reason", "") if last else ""


def _saturated(d, i, coll) -> bool:
    """The log's own ``collective_saturated`` flag (the ground station's rule, logged each tick);
    a log from before that column had none to show."""
    flag = _f(d["collective_saturated"][i]) if "collective_saturated" in d else None
    return coll is not None and flag is not None and flag > 0.5


def _ref(d, keys, i):
    """A logged reference (NaN on an axis without a command); None when none is logged (an
    older log has no such columns, or no axis had a command)."""
    if keys[0] not in d:
        return None
    vals = tuple(float(d[k][i]) for k in keys)
    return None if all(math.isnan(v) for v in vals) else vals


def snapshots(log_dir: str | Path, rate_hz: float = 10.0):
    """Yield (t_s, Snapshot) at ``rate_hz`` of flight time."""
    d = load_ticks(log_dir)
    summary_path = Path(log_dir) / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    mission = summary.get("mission", Path(log_dir).name)
    n = len(d["t_s"])
    phases: list[tuple[str, float]] = []
    events: deque = deque(maxlen=12)
    trend: deque = deque(maxlen=300)
    next_t = -1e9
    for i in range(n):
        t = float(d["t_s"][i])
        ph = str(d["phase"][i])
        if not phases or phases[-1][0] != ph:
            phases.append((ph, t))
        if d["event"][i]:
            for e in str(d["event"][i]).split(" | "):
                events.append(f"{t:7.2f} {e}")
        if t < next_t and i != n - 1:
            continue
        next_t = t + 1.0 / rate_hz
        pos = _vec(d, ("x_m", "y_m", "z_m"), i)
        vel = _vec(d, ("vx_m_s", "vy_m_s", "vz_m_s"), i)
        eul = _vec(d, ("roll_rad", "pitch_rad", "yaw_rad"), i)
        coll = _f(d["collective"][i])
        margin = _f(d["corridor_margin_m"][i])
        if pos and vel and eul:
            trend.append((-pos[2], vel[0], eul[1], math.nan if coll is None else coll,
                          math.nan if margin is None else margin))
        last = i == n - 1
        yield t, Snapshot(
            mission=f"{mission} (replay)", t_s=t, phase=ph, phase_t_s=t - phases[-1][1], phases=tuple(phases),
            armed=ph not in ("PREFLIGHT", "DONE"), mode="(replay)", runup_pct=None, landed_state="?",
            pos_ned_m=pos, vel_ned_m_s=vel, euler_rad=eul,
            omega_frd_rad_s=_vec(d, ("p_rad_s", "q_rad_s", "r_rad_s"), i),
            cmd_euler_rad=_vec(d, ("roll_cmd_rad", "pitch_cmd_rad", "yaw_cmd_rad"), i), collective=coll,
            collective_saturated=_saturated(d, i, coll), tilt_saturated=False,
            integrators_m_s=(_f(d["i_u_m_s"][i]) or 0.0, _f(d["i_v_m_s"][i]) or 0.0, _f(d["i_vz_m_s"][i]) or 0.0),
            pos_cmd_ned_m=_ref(d, ("x_cmd_m", "y_cmd_m", "z_cmd_m"), i),
            vel_cmd_ned_m_s=_ref(d, ("vx_cmd_m_s", "vy_cmd_m_s", "vz_cmd_m_s"), i), pad_pos_ned_m=_vec(d, ("pad_x_m", "pad_y_m", "pad_z_m"), i),
            pad_pitch_rad=_f(d["pad_pitch_rad"][i]), pad_distance_m=_f(d["pad_distance_m"][i]) if "pad_distance_m" in d else None, pad_alignment_rad=None,
            corridor_margin_m=margin, link_rx_hz=0.0, link_tx_hz=0.0, link_rtt_s=None,
            link_bad_packets=0, heartbeat_age_s=None, mocap_rate_hz=0.0, mocap_age_s=_f(d["mocap_age_s"][i]),
            mocap_bad_packets=0, mocap_rejected=0, statustext=(), events=tuple(events),
            trend_alt_m=tuple(x[0] for x in trend), trend_speed_m_s=tuple(x[1] for x in trend),
            trend_pitch_rad=tuple(x[2] for x in trend), trend_collective=tuple(x[3] for x in trend),
            trend_margin_m=tuple(x[4] for x in trend),
            abort_reason=_abort_reason(d, i, summary, last),
            outcome=summary.get("outcome") if last else None, keys_hint="replay: Ctrl-C stops")


def replay(log_dir: str | Path, speed: float = 1.0, display=None, out=print) -> int:
    """Play the flight back; ``display`` is a LiveDashboard or None for plain lines."""
    wall0 = monotonic_s()
    t0 = None
    shown = 0
    last_line = -1e9
    for t, snap in snapshots(log_dir):
        t0 = t if t0 is None else t0
        sleep_s(wall0 + (t - t0) / speed - monotonic_s())
        if display is not None:
            display.show(snap)
        elif t - last_line >= 1.0 or snap.outcome is not None:
            out(plain_line(snap))
            last_line = t
        shown += 1
    return shown
