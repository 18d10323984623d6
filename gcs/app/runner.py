"""The ground station's scheduling loop: the only place that waits on sockets.

Once per control tick (each new helicopter pose, or 50 Hz without mocap):
mocap -> estimator -> sequencer -> guidance/cascade -> SET_ATTITUDE_TARGET, then a
snapshot for the progress output. Everything it calls is a pure function or a small I/O
adapter; time comes from the injected clock.
"""
from __future__ import annotations

import json
import math
import os
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from gcs.app.config import StationConfig
from gcs.control.cascade import ControlState
from gcs.view.dashboard import Snapshot, plain_line
from gcs.estimation.estimator import Estimate, EstimatorConfig, PadEstimate, estimate_step, pad_step
from contract.frames import q_wxyz_from_rotation
from gcs.control.guidance import guide
from contract.ids import GUIDED_NOGPS, LAND
from gcs.io.link import VehicleLink
from gcs.io.mocap import wait_readable
from gcs.mission.sequencer import Inputs, Phase, Request, SeqState, step
from gcs.estimation.pad_frame import touchdown_point

@dataclass
class FlightRecord:
    """What the summary needs, accumulated tick by tick."""
    hover_errors: list = field(default_factory=list)
    touchdown: dict | None = None
    prev_est: Estimate | None = None


class Runner:
    def __init__(self, config: StationConfig, link: VehicleLink, mocap, clock, lockstep: bool, out=print,
                 child=None, operator=None, recorder=None, display=None):
        self.config = config
        self.cfg, self.model, self.gains = config.seq, config.model, config.gains
        self.link = link
        self.mocap = mocap
        self.clock = clock
        self.lockstep = lockstep
        self.out = out
        self.child = child
        self.operator = operator
        self.est: Estimate | None = None
        self.pad: PadEstimate | None = None
        self.seq = SeqState()
        self.cs = ControlState()
        self.rec = FlightRecord()
        self.crash_reported = False
        self.child_died = False
        self._heli_rx_times: list[float] = []
        self.est_cfg = EstimatorConfig()
        self._last_tick_s = None
        self._last_progress_s = -1e9
        self._seen_text = 0
        self.wall_start = clock.wall()
        self.target = None
        self.recorder = recorder
        self._answer = None
        self._announced = False
        self._marker_counts = (0, 0)
        self._lost = (0, 0)                      # datagrams written off as lost (mocap, link)
        self.stragglers_timed_out = 0
        self.display = display                  # a LiveDashboard, or None for plain lines
        self._events: deque = deque(maxlen=12)
        self._trend: deque = deque(maxlen=300)  # (alt, vx, pitch) at 10 Hz: 30 s
        self._last_snapshot_s = -1e9
        self._rate_marks = (0.0, 0, 0, 0)       # t, rx, tx, mocap count at the last snapshot
        self._rates = (0.0, 0.0, 0.0)
        self.tick_wall_s: list[float] = []      # wall time of each tick (performance figures)
        self._events_this_tick: list[str] = []
        if recorder is not None:
            recorder.write_text("mission.yaml", config.mission_text)
            link.on_frame = lambda buf: recorder.mavlink(buf, self.clock.now())

    # --------------------------------------------------------------- inputs
    def _on_link_messages(self, msgs) -> bool:
        """Returns True if a lockstep frame marker (the vehicle's SYSTEM_TIME) arrived."""
        marker = False
        for m in msgs:
            if m.get_type() == "SYSTEM_TIME":
                marker = True
                self._marker_counts = (int(m.time_unix_usec) >> 32, int(m.time_unix_usec) & 0xFFFFFFFF)
            if self.lockstep and m.get_type() in ("ATTITUDE", "SYSTEM_TIME"):
                self.clock.observe(m.time_boot_ms / 1000.0)
            if m.get_type() == "STATUSTEXT":
                text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
                if self.display is None:
                    self.out(f"[vehicle] {text}")
                if text.startswith("SITL: ") and ("strike" in text or "impact" in text or "crashed" in text):
                    self.crash_reported = True
        return marker

    def _inputs(self, now: float, dt: float, operator_abort: bool) -> Inputs:
        s = self.link.status
        fresh = self.est is not None and self.est.age_s(now) <= self.config.mocap_timeout_s
        link_ok = s.heartbeat_t_s is not None and now - s.heartbeat_t_s <= self.cfg.link_timeout_s and not self.child_died
        return Inputs(t_s=now, est=self.est, est_fresh=fresh, pad=self.pad, link_ok=link_ok, armed=s.armed,
                      guided=s.mode == GUIDED_NOGPS, spool_ok=s.rpm >= 0.97 * self.config.governed_rpm,
                      landed=s.landed_state == 1, operator_abort=operator_abort,
                      crash_reported=self.crash_reported,
                      battery_low=s.battery_v is not None and s.battery_v < self.config.battery_reserve_v, dt_s=dt,
                      mocap_rate_ok=self._mocap_rate_hz(now) >= self.config.mocap_min_rate_hz,
                      params_ok=all(abs(s.params.get(k, math.nan) - v) < 1e-3 for k, v in self.config.vehicle_params.items()),
                      link_fresh=s.last_rx_t_s is not None and now - s.last_rx_t_s <= self.config.link_stale_s)

    def _await_stragglers(self, max_wall_s: float = 0.05) -> bool:
        """Lockstep: before ticking, wait (briefly) until every mocap datagram and MAVLink message
        the marker says was sent before it has arrived: loopback datagrams sent from different
        CPUs can overtake each other. Returns True if a new helicopter pose arrived. A datagram
        that is really lost (a flooded buffer) costs ``max_wall_s`` once: it is then written
        off, so that later frames do not wait for it again."""
        want_mocap, want_link = self._marker_counts
        want_mocap -= self._lost[0]
        want_link -= self._lost[1]
        got_pose = False
        deadline = self.clock.wall() + max_wall_s
        while True:
            # the marker itself is one of the link messages received, not one sent before it
            missing_mocap = (want_mocap - self.mocap.received) % (1 << 32) if hasattr(self.mocap, "received") else 0
            missing_link = (want_link - (self.link.rx_from_vehicle - 1)) % (1 << 32)
            missing_mocap = 0 if missing_mocap > 1 << 31 else missing_mocap
            missing_link = 0 if missing_link > 1 << 31 else missing_link
            if missing_mocap == 0 and missing_link == 0:
                return got_pose
            if self.clock.wall() >= deadline:
                self.stragglers_timed_out += 1
                self._lost = (self._lost[0] + missing_mocap, self._lost[1] + missing_link)
                return got_pose
            wait_readable([self.mocap.fileno(), self.link.fileno()], 0.005)
            for s in self.mocap.poll(self.clock.now()):
                self.clock.observe(s.t_s)
                s = type(s)(s.body, s.t_s, s.pos_ned_m, s.q_wxyz, s.t_s)   # lockstep: the mocap clock is ours
                if s.body == "heli":
                    self.est = estimate_step(self.est, s, self.est_cfg)
                    self._heli_rx_times.append(s.t_rx_s)
                    got_pose = True
                elif s.body == "pad":
                    self.pad = pad_step(self.pad, s)
            self._on_link_messages(self.link.poll(self.clock.now()))

    def _repeat_answer(self) -> None:
        """Send this tick's answer: the setpoint, or (Silent, lockstep) SYSTEM_TIME so that
        simulated time goes on without commanding anything."""
        if self._answer is None:
            return
        ms, sp = self._answer
        if sp is not None:
            self.link.attitude_target(ms, sp[0], sp[1])
        elif self.lockstep:
            self.link.system_time(ms)

    def _mocap_rate_hz(self, now: float) -> float:
        """Helicopter poses received in the last second of ground-station time."""
        return float(sum(1 for t in self._heli_rx_times if now - t <= 1.0))

    def _requests(self, reqs, now: float) -> None:
        for r in reqs:
            if r is Request.MODE_GUIDED:
                self.link.set_mode(GUIDED_NOGPS, now)
            elif r is Request.MODE_LAND:
                self.link.set_mode(LAND, now)
            elif r is Request.ARM:
                self.link.arm(True, now)
            elif r is Request.DISARM:
                self.link.arm(False, now)
            elif r is Request.FORCE_DISARM:
                self.link.arm(False, now, force=True)
            elif r is Request.INTERLOCK_HIGH:
                self.link.motor_interlock(True, now)
            elif r is Request.INTERLOCK_LOW:
                self.link.motor_interlock(False, now)
            elif r is Request.SET_PARAMS:
                for name, value in self.config.vehicle_params.items():
                    self.link.param_set(name, value)

    # --------------------------------------------------------------- one tick
    def tick(self, now: float, dt: float) -> None:
        w0 = self.clock.wall()
        abort = self.operator.abort_requested() if self.operator else False
        inp = self._inputs(now, dt, abort)
        prev_phase = self.seq.phase
        self.seq, out = step(self.seq, inp, self.cfg)
        for e in out.events:
            self.out(f"[{now:8.2f}] {e}")
            self._events.append(f"{now:7.2f} {e}")
        self._events_this_tick = list(out.events)
        if self.seq.phase is not prev_phase:
            self.out(f"[{now:8.2f}] phase {prev_phase.value} -> {self.seq.phase.value}")
        self._requests(out.requests, now)
        target, self.cs = guide(out.guidance, self.est, self.cs, self.model, self.gains, dt)
        self.link.service(now)      # heartbeat and retries before the answer: in lockstep the
        self._answer = (int(round(now * 1000)), None if target is None else   # answer is the
                        (q_wxyz_from_rotation(target.rot_cmd), target.collective))  # tick's last word
        self._repeat_answer()
        self.target = target
        self._record(now)
        self._log_tick(now)
        self.tick_wall_s.append(self.clock.wall() - w0)
        if now - self._last_snapshot_s >= 0.1:
            self._last_snapshot_s = now
            snap = self.snapshot(now)
            if self.display is not None:
                self.display.show(snap)

    def _log_tick(self, now: float) -> None:
        if self.recorder is None:
            return
        row = {"t_s": now, "phase": self.seq.phase.value, "event": " | ".join(self._events_this_tick)}
        est, tgt = self.est, self.target
        if est is not None:
            row.update(zip(("x_m", "y_m", "z_m"), map(float, est.pos_ned_m)))
            row.update(zip(("vx_m_s", "vy_m_s", "vz_m_s"), map(float, est.vel_ned_m_s)))
            row.update(zip(("roll_rad", "pitch_rad", "yaw_rad"), est.euler))
            row.update(zip(("p_rad_s", "q_rad_s", "r_rad_s"), map(float, est.omega_frd_rad_s)))
            row["corridor_margin_m"] = self.cfg.corridor.margin_m(est.pos_ned_m)
            row["mocap_age_s"] = est.age_s(now)
        if tgt is not None:
            row.update(roll_cmd_rad=tgt.roll_rad, pitch_cmd_rad=tgt.pitch_rad, yaw_cmd_rad=tgt.yaw_rad,
                       collective=tgt.collective)
        row.update(i_u_m_s=self.cs.i_u, i_v_m_s=self.cs.i_v, i_vz_m_s=self.cs.i_vz)
        if self.pad is not None:
            row.update(zip(("pad_x_m", "pad_y_m", "pad_z_m"), map(float, self.pad.center_ned_m)))
            row["pad_pitch_rad"] = self.pad.pitch_rad
        self.recorder.tick(row, now)

    def _record(self, now: float) -> None:
        st, est = self.seq, self.est
        if est is None:
            return
        if st.phase is Phase.HOVER and not st.after_abort:
            self.rec.hover_errors.append(float(np.linalg.norm(est.pos_ned_m - self.cfg.hover_pos_ned_m)))
        if self.cfg.has_pad and st.phase in (Phase.FLARE, Phase.ABORT) and self.rec.touchdown is None and self.pad is not None:
            center, pitch = self.pad.center_ned_m, self.pad.pitch_rad
            p_td, n = touchdown_point(center, pitch, self.cfg)
            h = float((est.pos_ned_m - p_td) @ n)
            if h < 0.02:
                ref = self.rec.prev_est or est
                v = ref.vel_ned_m_s
                vn = float(-(v @ n))
                vt = float(np.linalg.norm(v + vn * n))
                d = est.pos_ned_m - p_td
                self.rec.touchdown = {"t_s": round(now, 3), "pos_err_m": float(np.linalg.norm(d - (d @ n) * n)),
                                      "normal_speed_m_s": vn, "tangential_speed_m_s": vt,
                                      "att_err_deg": self._align_deg(est, n)}
        if st.phase in (Phase.BONDED,) and self.rec.touchdown is not None:
            n = self.pad.normal_ned if self.pad is not None else None
            if n is not None:
                p_td, n = touchdown_point(self.pad.center_ned_m, self.pad.pitch_rad, self.cfg)
                self.rec.touchdown["att_err_deg"] = self._align_deg(est, n)
        self.rec.prev_est = est

    @staticmethod
    def _align_deg(est: Estimate, n: np.ndarray) -> float:
        z_body = est.rot.apply([0.0, 0.0, 1.0])
        return math.degrees(math.acos(max(-1.0, min(1.0, float(-n @ z_body)))))

    # --------------------------------------------------------------- loop
    def run(self, max_wall_s: float = 600.0) -> SeqState:
        fds = [self.mocap.fileno(), self.link.fileno()]
        if self.operator is not None and hasattr(self.operator, "fileno"):
            fds.append(self.operator.fileno())
        while True:
            wall = self.clock.wall()
            if wall - self.wall_start > max_wall_s:
                self.out("ground station: wall-time limit reached, stopping")
                break
            wait_readable(fds, 0.5 if self.lockstep else 0.01)
            # Mocap first, then the link: in lockstep the SITL ends each frame with a marker on
            # the link, after that frame's telemetry and mocap, so reading in this order means a
            # tick has seen everything up to its frame (determinism, docs/architecture.md).
            now = self.clock.now()
            heli_new = False
            for s in self.mocap.poll(now):
                if self.lockstep:
                    self.clock.observe(s.t_s)
                    s = type(s)(s.body, s.t_s, s.pos_ned_m, s.q_wxyz, s.t_s)   # lockstep: the mocap clock is ours
                if s.body == "heli":
                    self.est = estimate_step(self.est, s, self.est_cfg)
                    heli_new = True
                    self._heli_rx_times.append(s.t_rx_s)
                    if len(self._heli_rx_times) > 400:
                        del self._heli_rx_times[:200]
                elif s.body == "pad":
                    self.pad = pad_step(self.pad, s)
            marker = self._on_link_messages(self.link.poll(self.clock.now()))
            now = self.clock.now()
            if not self._announced and self.link.status.sysid is not None:
                self._announced = True
                self.out(f"[gcs] link 127.0.0.1:{self.link.local_port} vehicle {self.link.peer} "
                         f"mocap 127.0.0.1:{getattr(self.mocap, 'port', '?')}")
            if not self.lockstep or self._last_tick_s is None:
                self.link.service(now)   # in lockstep, after the first tick, only ticks send
            if self.child is not None and self.child.poll() is not None and not self.child_died:
                self.child_died = True
                self.out(f"[{now:8.2f}] SITL process exited (status {self.child.returncode})")
            if self.lockstep:
                due = marker and (self._last_tick_s is None or now > self._last_tick_s)
                if due:
                    heli_new |= self._await_stragglers()
                    now = self.clock.now()
                if marker and not due:
                    self._repeat_answer()   # a repeated marker: our answer was lost, say it again
            else:
                due = heli_new or self._last_tick_s is None or now - self._last_tick_s >= 0.02
            if self.child_died and self.lockstep:
                due = True
            if due:
                dt = 0.01 if self._last_tick_s is None else min(0.05, max(1e-3, now - self._last_tick_s))
                self._last_tick_s = now
                self.tick(now, dt)
                self._progress(now)
            if self.seq.phase is Phase.DONE:
                break
            if self.operator is not None and self.operator.quit_requested() and self.seq.phase is Phase.PREFLIGHT:
                self.out("operator quit before arming")
                break
            if self.child_died and self.seq.phase is not Phase.DONE and self.lockstep:
                # nothing more will arrive; one tick has recorded the failsafe
                self.tick(now + 1.0, 0.01)
                if self.seq.phase is Phase.DONE:
                    break
                self.out("ground station: SITL gone, stopping")
                break
        return self.seq

    def _progress(self, now: float) -> None:
        if self.display is not None or now - self._last_progress_s < 1.0 or self.est is None:
            return
        self._last_progress_s = now
        self.out(plain_line(self.snapshot(now)))

    def snapshot(self, now: float) -> Snapshot:
        """Plain values for the dashboard (gcs/dashboard.py), built at most 10 times a second."""
        st, est, tgt, ls = self.seq, self.est, self.target, self.link.status
        t0, rx0, tx0, mc0 = self._rate_marks
        mc = getattr(self.mocap, "received", 0) or 0
        if now - t0 >= 0.5:
            span = now - t0
            self._rates = ((self.link.rx_count - rx0) / span, (self.link.tx_count - tx0) / span, (mc - mc0) / span)
            self._rate_marks = (now, self.link.rx_count, self.link.tx_count, mc)
        tup = (lambda v: None if v is None else tuple(float(x) for x in v))
        pad_d = pad_a = None
        if est is not None:
            self._trend.append((float(-est.pos_ned_m[2]), float(est.vel_ned_m_s[0]), est.euler[1]))
            if self.pad is not None:
                p_td, n = touchdown_point(self.pad.center_ned_m, self.pad.pitch_rad, self.cfg)
                pad_d = float(np.linalg.norm(est.pos_ned_m - p_td))
                pad_a = math.radians(self._align_deg(est, n))
        coll = None if tgt is None else float(tgt.collective)
        tilt_sat = tgt is not None and max(abs(tgt.roll_rad), abs(tgt.pitch_rad)) >= self.gains.tilt_max_rad - 1e-6 \
            and st.phase.value not in ("FLARE",)
        texts = tuple(text for _, text in ls.statustext)
        return Snapshot(
            mission=self.config.mission_name, t_s=now, phase=st.phase.value, phase_t_s=now - st.t_phase_s,
            phases=tuple((n, float(t)) for n, t in st.phases), armed=ls.armed, mode=ls.mode_name,
            spool_pct=100.0 * ls.rpm / self.config.governed_rpm, landed_state={1: "ON_GROUND", 2: "IN_AIR"}.get(ls.landed_state, "?"),
            pos_ned_m=tup(None if est is None else est.pos_ned_m), vel_ned_m_s=tup(None if est is None else est.vel_ned_m_s),
            euler_rad=None if est is None else tuple(est.euler), omega_frd_rad_s=tup(None if est is None else est.omega_frd_rad_s),
            cmd_euler_rad=None if tgt is None else (tgt.roll_rad, tgt.pitch_rad, tgt.yaw_rad), collective=coll,
            collective_saturated=coll is not None and (coll >= 0.999 or coll <= 0.001), tilt_saturated=tilt_sat,
            integrators_m_s=(self.cs.i_u, self.cs.i_v, self.cs.i_vz), pos_cmd_ned_m=None, vel_cmd_ned_m_s=None,
            pad_pos_ned_m=tup(None if self.pad is None else self.pad.center_ned_m),
            pad_pitch_rad=None if self.pad is None else self.pad.pitch_rad, pad_distance_m=pad_d, pad_alignment_rad=pad_a,
            corridor_margin_m=None if est is None else self.cfg.corridor.margin_m(est.pos_ned_m),
            link_rx_hz=self._rates[0], link_tx_hz=self._rates[1], link_rtt_s=self.link.rtt_s,
            link_lost=self.link.bad_packets, heartbeat_age_s=None if ls.heartbeat_t_s is None else now - ls.heartbeat_t_s,
            mocap_rate_hz=self._mocap_rate_hz(now), mocap_age_s=None if est is None else est.age_s(now),
            mocap_dropouts=getattr(self.mocap, "bad", 0) or 0, mocap_rejected=0 if est is None else est.rejected,
            statustext=texts[-8:], events=tuple(self._events),
            trend_alt_m=tuple(a for a, _, _ in self._trend), trend_speed_m_s=tuple(v for _, v, _ in self._trend),
            trend_pitch_rad=tuple(p for _, _, p in self._trend),
            abort_reason=st.abort_reason.value, outcome=st.outcome)

    # --------------------------------------------------------------- summary
    def summary(self, sitl_truth: dict | None) -> dict:
        st = self.seq
        hov = self.rec.hover_errors
        margin = st.corridor_min_margin_m
        out = {
            "mission": self.config.mission_name,
            "outcome": st.outcome or ("failsafe" if st.phase is not Phase.DONE else "aborted"),
            "abort_reason": st.abort_reason.value,
            "sim_time_s": round(self.clock.now(), 3),
            "wall_time_s": round(self.clock.wall() - self.wall_start, 3),
            "hover_error_m": {"rms": float(np.sqrt(np.mean(np.square(hov)))) if hov else None,
                              "max": float(np.max(hov)) if hov else None},
            "touchdown": self.rec.touchdown,
            "pad_pitch_deg": None if self.cfg.pad_nominal_pitch_rad is None else
            round(math.degrees(self.cfg.pad_nominal_pitch_rad), 3),
            "corridor": {"max_excursion_m": max(0.0, -margin) if math.isfinite(margin) else 0.0,
                         "min_margin_m": margin if math.isfinite(margin) else None,
                         "violated": bool(math.isfinite(margin) and margin < 0.0)},
            "phases": [{"name": n, "t_start_s": t} for n, t in st.phases],
            "flare": None if st.flare_switch_x_m is None else {
                "switch_x_m": st.flare_switch_x_m, "predicted_contact_s": st.flare_t_contact_s},
            "link": {"rx": self.link.rx_count, "tx": self.link.tx_count, "bad_packets": self.link.bad_packets,
                     "foreign": self.link.foreign, "lockstep_straggler_timeouts": self.stragglers_timed_out},
            "mocap": {"received": getattr(self.mocap, "received", None), "bad": getattr(self.mocap, "bad", None),
                      "rejected": None if self.est is None else self.est.rejected},
            "preflight_failure": st.preflight_failure,
            "tick_wall_ms": None if not self.tick_wall_s else {
                "p50": 1e3 * float(np.percentile(self.tick_wall_s, 50)),
                "p99": 1e3 * float(np.percentile(self.tick_wall_s, 99)),
                "max": 1e3 * float(np.max(self.tick_wall_s)), "ticks": len(self.tick_wall_s)},
            "sitl_truth": sitl_truth,
        }
        return out


def write_json(path: str, data: dict) -> None:
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2)
    os.replace(tmp, path)


EXIT_SAFE = {"landed", "bonded", "aborted"}
