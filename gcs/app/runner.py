"""The ground station's scheduling loop: ``Runner.run`` is the only place that waits on sockets.

Once per control tick (when the pacer says so: ``gcs.app.pacer``):
mocap -> estimator -> sequencer -> guidance/cascade -> SET_ATTITUDE_TARGET, then the tick's
record, its ticks.csv row and, with a dashboard, at most 10 times a second, its snapshot
(``gcs.app.report`` builds all three from plain values). Inputs arrive as pose samples and
typed vehicle events (``gcs.io.vehicle_events``); time comes from the injected clock.

Real time: every tick's timing is kept (``report.TickTiming``: its gap since the last tick,
whether it missed the pacer's deadline, whether it sent a setpoint, its compute time) for the
summary's ``realtime`` section. A missed deadline is never silent: the first miss of a burst
(misses less than ``MISS_BURST_S`` apart) is said on the console, in the dashboard's events and
in the tick's ticks.csv row; the rest of the burst is counted. The late tick itself is one
ordinary tick at the current time, on the newest pose (``gcs.app.pacer.FreeRunning``).

The garbage collector: a full collection scans every tracked object, and after the imports
and the planner's warm-up (NumPy, SciPy, numba, pymavlink) that is about 150 000 of them, 65 ms
and more on a busy machine: a missed deadline in the middle of a flare (seen in CI: 90 ms in
FLARE, a miss). ``loop`` therefore collects once and freezes what is left (``gc.freeze``) before
the first tick; until the loop ends, collections scan only what the flight itself allocates.
"""
from __future__ import annotations

import gc
import json
import math
import os
from collections import deque
from contextlib import contextmanager
from dataclasses import replace

from contract.ids import GUIDED_NOGPS, LAND
from gcs.app import report
from gcs.app.config import StationConfig
from gcs.app.pacer import FreeRunning, Lockstep
from gcs.control.cascade import ControlState
from gcs.control import flare, probe
from gcs.control.guidance import NO_REFERENCE, guide
from gcs.estimation.estimator import coasted, Estimate, EstimatorConfig, PadEstimate, estimate_step, pad_step
from gcs.estimation.extnav import ForwardState, forward_step
from gcs.estimation.motion import warm_up as motion_warm_up
from gcs.estimation.impact import NO_IMPACT, ImpactFlags, ImpactState, ImpactVerdict, impact_step
from gcs.estimation.impact import warm_up as impact_warm_up
from gcs.io.link import VehicleLink
from gcs.io.mocap import wait_readable
from gcs.io.streams import RateWindow
from gcs.io.vehicle_events import CommandResult, StatusText, VehicleStatus, fold_all
from gcs.mission.params import actions as param_actions, problems as param_problems, runup_estimate_s
from gcs.mission.sequencer import IMPACT_WATCHED, LEVEL_FLIGHT, Inputs, Phase, Request, SeqState, step
from gcs.view.dashboard import plain_line


MOCAP_GAP_S = 0.1      # no helicopter pose for longer than this: one mocap gap (the dashboard's count)
MISS_BURST_S = 1.0     # deadline misses closer together than this are one burst, logged once


@contextmanager
def startup_frozen():
    """Collect the garbage once, then keep every object alive now out of the collector's scans
    (``gc.freeze``) until the block ends (module docstring: a full collection over the start-up's
    objects is a 65-90 ms stall)."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


class Runner:
    def __init__(self, config: StationConfig, link: VehicleLink, mocap, clock, lockstep=None, out=print,
                 child=None, operator=None, recorder=None, display=None, max_sim_s: float | None = None):
        """``lockstep``: the ground station's ``gcs.io.lockstep.LockstepPort`` (the clock must then be
        a SimClock), or None to run free on the wall clock. ``max_sim_s``: the simulated-time limit
        (``gcs run --max-sim-time``): past it the loop ends and the summary's outcome is ``timeout``."""
        self.config = config
        self.cfg, self.model, self.gains = config.seq, config.model, config.gains
        # the compiled kernels (the planner's, the probe's fit, the motion fit, the impact
        # detector's geometry), before any tick
        flare.warm_up(self.cfg.flare_model)
        probe.warm_up(self.cfg.flare_model)
        motion_warm_up()
        impact_warm_up()
        self.link = link
        self.mocap = mocap
        self.clock = clock
        self.out = out
        self.child = child
        self.operator = operator
        self.recorder = recorder
        self.display = display                  # a LiveDashboard, or None for plain lines
        self.lockstep = lockstep is not None
        data_fds = [mocap.fileno(), link.fileno()]
        if lockstep is not None:
            self.pacer = Lockstep(clock, link, lockstep, data_fds, self._read,
                                  lambda: (getattr(mocap, "received", None), link.rx_from_vehicle))
        else:
            self.pacer = FreeRunning(clock, link, data_fds, self._read)
        self.est: Estimate | None = None
        self._pose_phase: Phase | None = None      # the sequencer's phase when the newest accepted heli pose arrived
        self.pad: PadEstimate | None = None
        self.vehicle = VehicleStatus()
        self.impact = ImpactState()
        self.crash: ImpactVerdict = NO_IMPACT
        self._bits_written: dict[str, float] = {}     # bitmask parameter -> the value last written
        self.seq = SeqState()
        self.cs = ControlState()
        self.rec = report.FlightRecord()
        self.target = None
        self.ref = NO_REFERENCE                   # what the loops tracked (the log's *_cmd_* columns)
        self.child_died = False
        self.est_cfg = EstimatorConfig()
        self.extnav = ForwardState()            # the pose forwarded to the autopilot's estimator
        self.wall_start = clock.wall()
        self._heli_rate = RateWindow(1.0)           # helicopter poses, for the preflight mocap-rate check
        self._announced = False
        self._last_progress_s = -1e9
        self._events: deque = deque(maxlen=40)      # the large dashboard shows up to ~40
        self._trend: deque = deque(maxlen=300)  # (alt, vx, pitch, collective, margin) at 10 Hz: 30 s
        self._last_heli_rx_s: float | None = None
        self.mocap_gaps = 0                     # helicopter poses stopped for longer than MOCAP_GAP_S
        self._last_snapshot_s = -1e9
        self._rate_marks = (0.0, 0, 0, 0)       # t, rx, tx, mocap count at the last rate update
        self._rates = (0.0, 0.0, 0.0)
        self.tick_wall_s: list[float] = []      # wall time of each tick (performance figures)
        self.timing: list[report.TickTiming] = []   # every tick's real-time record
        self.log_wall_s: list[float] = []       # wall time of each tick's log write, after the tick
        self.miss_bursts = 0
        self._last_miss_s: float | None = None
        self.max_sim_s = max_sim_s
        self.sim_limit_reached = False
        if recorder is not None:
            recorder.write_text("mission.yaml", config.mission_text)
            link.on_frame = lambda buf: recorder.mavlink(buf, self.clock.now())

    # --------------------------------------------------------------- inputs
    def _read(self, now: float) -> bool:
        """Everything the mocap and the link hold now, received at ``now`` (never waits). Mocap
        first, then the link: the SITL sends a step's telemetry before its mocap, so a tick has
        seen all telemetry up to its pose. Returns True if a new helicopter pose arrived."""
        heli_new = False
        frame = self.config.frame
        for s in self.mocap.poll(now):
            s = frame.sample_in(s)       # the ground station flies in the approach frame
            if s.body == "heli":
                before = self.est
                self.est = estimate_step(self.est, s, self.est_cfg)
                if self.est is not None and (before is None or self.est.t_s != before.t_s):   # accepted
                    self._pose_phase = self.seq.phase
                self._heli_rate.received(s.t_rx_s)
                if self._last_heli_rx_s is not None and s.t_rx_s - self._last_heli_rx_s > MOCAP_GAP_S:
                    self.mocap_gaps += 1
                self._last_heli_rx_s = s.t_rx_s
                heli_new = True
            elif s.body == "pad":
                self.pad = pad_step(self.pad, s)
        events = self.link.poll(now)
        if events:
            self.vehicle = fold_all(self.vehicle, events, now)
            for ev in events:
                if isinstance(ev, StatusText) and self.display is None:
                    self.out(f"[vehicle] {ev.text}")
                elif isinstance(ev, CommandResult) and ev.failed:
                    # refused or unanswered: said at once, whatever the vehicle's own STATUSTEXT says
                    self.out(f"[{now:8.2f}] {ev.text}")
                    self._events.append(f"{now:7.2f} {ev.text}")
        return heli_new

    def _inputs(self, now: float, dt: float, operator_abort: bool) -> Inputs:
        s, c = self.vehicle, self.config
        watching = self.seq.phase in IMPACT_WATCHED
        self.impact, self.crash = impact_step(self.impact, self.est, self.pad,
                                              ImpactFlags(watching, self.seq.bonded or self.seq.phase is Phase.BONDED),
                                              c.impact)
        fresh = self.est is not None and self.est.age_s(now) <= c.mocap_timeout_s
        preflight = self.seq.phase is Phase.PREFLIGHT       # parameters and streams are checked before arming
        params_missing = (param_problems(s.params, s.param_types, c.vehicle_params, c.vehicle_bits, c.vehicle_checks)
                          if preflight else ())
        # an RPM sensor is streaming: its reading must confirm the governed speed
        rpm_ok = s.rpm >= 0.97 * c.governed_rpm if self.link.streams.rate_hz("RPM", now) > 0.0 else None
        link_ok = s.heartbeat_t_s is not None and now - s.heartbeat_t_s <= self.cfg.link_timeout_s and not self.child_died
        # a pose late by more than a frame and a half: the controller flies the dead-reckoned
        # state until mocap is back or mocap_timeout_s has passed
        # the last pose's phase says how the vehicle flew while mocap has been silent since
        est = coasted(self.est, now, 1.5 / c.mocap_min_rate_hz, level_flight=self._pose_phase in LEVEL_FLIGHT)
        return Inputs(t_s=now, est=est, est_fresh=fresh, pad=self.pad, link_ok=link_ok, armed=s.armed,
                      guided=s.mode == GUIDED_NOGPS, runup_s=runup_estimate_s(s.params), rpm_ok=rpm_ok,
                      landed=s.on_ground, operator_abort=operator_abort, crash=self.crash.reason if self.crash else None,
                      battery_low=s.battery_v is not None and s.battery_v < c.battery_reserve_v, dt_s=dt,
                      mocap_rate_ok=self._heli_rate.rate_hz(now) >= c.mocap_min_rate_hz,
                      params_ok=not params_missing, params_missing=params_missing,
                      link_fresh=s.last_rx_t_s is not None and now - s.last_rx_t_s <= c.link_stale_s,
                      streams_missing=self.link.streams.missing(now) if preflight else ())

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
            elif r is Request.REQUEST_STREAMS:
                self.link.request_streams(now, self.link.streams.low(now))
            elif r is Request.SET_PARAMS:
                s, c = self.vehicle, self.config
                for act in param_actions(s.params, s.param_types, c.vehicle_params, c.vehicle_bits, c.vehicle_checks):
                    if act[0] == "read":
                        self.link.param_read(act[1])
                    else:
                        self.link.param_set(*act[1:])

    def _follow_param_reads(self) -> None:
        """Preflight: once a bitmask parameter's read is answered, write ``value | bits`` (and
        read it back) at once, not at the sequencer's next request round."""
        s, c = self.vehicle, self.config
        for act in param_actions(s.params, s.param_types, {}, c.vehicle_bits):
            if act[0] == "set" and self._bits_written.get(act[1]) != act[2]:
                self._bits_written[act[1]] = act[2]
                self.link.param_set(*act[1:])
                self.link.param_read(act[1])

    # --------------------------------------------------------------- one tick
    def _deadline_missed(self, now: float, gap_s: float) -> str | None:
        """Count a missed deadline; the first of a burst returns the line that says so."""
        first = self._last_miss_s is None or now - self._last_miss_s >= MISS_BURST_S
        self._last_miss_s = now
        if not first:
            return None
        self.miss_bursts += 1
        deadline = getattr(self.pacer, "DEADLINE_S", None)
        return (f"real time: deadline missed in {self.seq.phase.value}, tick {1e3 * gap_s:.0f} ms after the last "
                f"(deadline {1e3 * deadline:.0f} ms); the setpoint is computed for now from the newest pose; "
                f"misses within {MISS_BURST_S:g} s are counted, not logged")

    def tick(self, now: float, dt: float, gap_s: float | None = None, late: bool = False) -> None:
        """Sequencer step, link requests, guidance and cascade, then the tick's MAVLink output:
        heartbeat and retries, and the setpoint last (none when the sequencer is Silent).
        ``gap_s``, ``late``: the pacer's measure of this tick (``gcs.app.pacer.Tick``)."""
        w0 = self.clock.wall()
        miss_line = self._deadline_missed(now, gap_s) if late else None
        abort = self.operator.abort_requested() if self.operator else False
        prev_phase = self.seq.phase
        if prev_phase is Phase.PREFLIGHT:
            self._follow_param_reads()
        inp = self._inputs(now, dt, abort)
        self.seq, out = step(self.seq, inp, self.cfg)
        events = out.events if miss_line is None else (*out.events, miss_line)
        for e in events:
            self.out(f"[{now:8.2f}] {e}")
            self._events.append(f"{now:7.2f} {e}")
        if self.seq.phase is not prev_phase:
            self.out(f"[{now:8.2f}] phase {prev_phase.value} -> {self.seq.phase.value}")
        self._requests(out.requests, now)
        # the loops fly the estimate the sequencer decided on: dead-reckoned when a pose is late
        self.target, self.cs, self.ref = guide(out.guidance, inp.est, self.cs, self.model, self.gains, dt)
        self.link.service(now)
        if self.link.vehicle_seen:              # before, a UDP link has nowhere to send
            if self.vehicle.ekf_origin is not None and not self.extnav.origin_confirmed:
                self.extnav = replace(self.extnav, origin_confirmed=True)
            self.extnav, msgs = forward_step(self.extnav, self.config.frame.estimate_out(self.est), self.config.extnav)
            self.link.send_extnav(msgs)
        if self.target is not None:
            self.link.attitude_target(int(round(now * 1000)), self.config.frame.q_out(self.target.q_wxyz),
                                      self.target.collective)
        self.rec = report.record(self.rec, self.seq, self.est, self.pad, now, self.cfg)
        if self.recorder is not None:
            self.recorder.tick(report.tick_row(now, self.seq.phase, events, self.est, self.target, self.cs,
                                               self.pad, self.cfg, self.ref, self.seq.abort_reason.value), now)
        compute_s = self.clock.wall() - w0
        self.tick_wall_s.append(compute_s)
        self.timing.append(report.TickTiming(self.seq.phase.value, gap_s, late, self.target is not None, compute_s))
        if self.display is not None and now - self._last_snapshot_s >= 0.1:
            self._last_snapshot_s = now
            self.display.show(self.snapshot(now))

    # --------------------------------------------------------------- loop
    def run(self, max_wall_s: float = 600.0) -> SeqState:
        self.loop(max_wall_s, self.tick, lambda: self.seq.phase is Phase.DONE)
        return self.seq

    def loop(self, max_wall_s: float, tick, done) -> None:
        """The scheduling loop: wait as the pacer says, read, ``tick(t_s, dt_s, gap_s, late)``
        when it says so, until ``done()`` or a limit. ``run`` ticks the flight; ``gcs check``
        (``gcs.app.check``) ticks the preflight alone. The objects alive before the first tick
        are frozen out of the garbage collector's scans for the loop's duration (module docstring)."""
        with startup_frozen():
            self._loop(max_wall_s, tick, done)

    def _loop(self, max_wall_s: float, tick, done) -> None:
        extra_fds = [self.operator.fileno()] if self.operator is not None and hasattr(self.operator, "fileno") else []
        while True:
            if self.clock.wall() - self.wall_start > max_wall_s:
                self.out("ground station: wall-time limit reached, stopping")
                break
            if self.max_sim_s is not None and self.clock.now() > self.max_sim_s and self.seq.phase is not Phase.DONE:
                # a simulation limit, not a flight event: the flight is ended where it is (the
                # command line then stops the SITL), and it is reported as a hang, `timeout`
                self.sim_limit_reached = True
                self.out(f"[{self.clock.now():8.2f}] ground station: simulated-time limit {self.max_sim_s:g} s "
                         f"reached in {self.seq.phase.value}, stopping")
                break
            fds, timeout_s = self.pacer.waits_on()
            wait_readable(fds + extra_fds, timeout_s)
            due = self.pacer.poll()
            now = self.clock.now()
            self._announce()
            if self.child is not None and self.child.poll() is not None and not self.child_died:
                self.child_died = True
                self.out(f"[{now:8.2f}] SITL process exited (status {self.child.returncode})")
            if due is not None:
                tick(due.t_s, due.dt_s, due.gap_s, due.late)
                self.pacer.ticked(due)
                self._write_log()
                self._progress(due.t_s)
            elif self.child_died and self.lockstep:
                tick(now, 0.01, None, False)       # no more frames will come: tick on what we have
                self._write_log()
            if done():
                break
            if self.operator is not None and self.operator.quit_requested() and self.seq.phase is Phase.PREFLIGHT:
                self.out("operator quit before arming")
                break
            if self.child_died and self.lockstep:
                # nothing more will arrive; one tick has recorded the failsafe
                tick(now + 1.0, 0.01, None, False)
                if not done():
                    self.out("ground station: SITL gone, stopping")
                break

    def _write_log(self) -> None:
        """The tick's ``ticks.csv`` row, written after the tick (``Recorder.drain``): its text
        and the file write are the logger's work, timed apart from the tick (``log_wall_s``,
        the summary's ``realtime.log_write_*``)."""
        if self.recorder is not None:
            w0 = self.clock.wall()
            self.recorder.drain()
            self.log_wall_s.append(self.clock.wall() - w0)

    def _announce(self) -> None:
        if self._announced or self.vehicle.sysid is None:
            return
        self._announced = True
        port = getattr(self.pacer, "port", None)
        serial = getattr(getattr(self.link, "spec", None), "kind", None) == "serial"
        here = self.link.peer if serial else f"127.0.0.1:{self.link.local_port}"
        self.out(f"[gcs] link {here} vehicle {self.link.peer} "
                 f"mocap 127.0.0.1:{getattr(self.mocap, 'port', '?')}"
                 + ("" if port is None else f" lockstep 127.0.0.1:{port.port}"))

    def _progress(self, now: float) -> None:
        if self.display is not None or now - self._last_progress_s < 1.0 or self.est is None:
            return
        self._last_progress_s = now
        self.out(plain_line(self.snapshot(now)))

    def snapshot(self, now: float):
        """The dashboard's Snapshot now; updates the rates (every 0.5 s) and the trend."""
        t0, rx0, tx0, mc0 = self._rate_marks
        mc = getattr(self.mocap, "received", 0) or 0
        if now - t0 >= 0.5:
            span = now - t0
            self._rates = ((self.link.rx_count - rx0) / span, (self.link.tx_count - tx0) / span, (mc - mc0) / span)
            self._rate_marks = (now, self.link.rx_count, self.link.tx_count, mc)
        if self.est is not None:
            self._trend.append((float(-self.est.pos_ned_m[2]), float(self.est.vel_ned_m_s[0]), self.est.euler[1],
                                math.nan if self.target is None else self.target.collective,
                                self.cfg.corridor.margin_m(self.est.pos_ned_m)))
        return report.snapshot(
            now_s=now, mission=self.config.mission_name, st=self.seq, est=self.est, target=self.target, cs=self.cs,
            pad=self.pad, vehicle=self.vehicle, cfg=self.cfg, tilt_max_rad=self.gains.tilt_max_rad,
            runup_s=runup_estimate_s(self.vehicle.params),
            rpm=self.vehicle.rpm if self.link.streams.rate_hz("RPM", now) > 0.0 else None, rates_hz=self._rates, link_rtt_s=self.link.rtt_s,
            link_bad=self.link.bad_packets, mocap_rate_hz=self._heli_rate.rate_hz(now),
            mocap_bad=getattr(self.mocap, "bad", 0) or 0, mocap_gaps=self.mocap_gaps, trend=tuple(self._trend),
            events=tuple(self._events), ref=self.ref, approach_heading_rad=self.config.frame.yaw_rad)

    # --------------------------------------------------------------- summary
    @property
    def events(self) -> tuple[str, ...]:
        """The newest sequencer and command-failure lines, each prefixed with its time."""
        return tuple(self._events)

    def summary(self, sitl_truth: dict | None) -> dict:
        lock = self.pacer.stats()
        out = report.summary(
            mission=self.config.mission_name, st=self.seq, rec=self.rec, sim_time_s=self.clock.now(),
            wall_time_s=self.clock.wall() - self.wall_start, pad_nominal_pitch_rad=self.cfg.pad_nominal_pitch_rad,
            approach_heading_rad=self.config.frame.yaw_rad,
            link_rx=self.link.rx_count, link_tx=self.link.tx_count, link_bad=self.link.bad_packets,
            link_foreign=self.link.foreign, straggler_timeouts=0 if lock is None else lock["straggler_timeouts"],
            mocap_received=getattr(self.mocap, "received", None), mocap_bad=getattr(self.mocap, "bad", None),
            mocap_rejected=None if self.est is None else self.est.rejected, tick_wall_s=self.tick_wall_s,
            pad_rejected=None if self.pad is None else self.pad.rejected, mocap_gaps=self.mocap_gaps,
            sitl_truth=sitl_truth, lockstep=lock, commands=self.link.commands.summary(),
            realtime=report.realtime(self.timing, getattr(self.pacer, "DEADLINE_S", None), self.miss_bursts,
                                     self.log_wall_s))
        health = getattr(self.mocap, "health", None)     # a lab system's client: what its stream did
        if health is not None:
            out["mocap"]["source"] = health()
        if self.sim_limit_reached:
            out["outcome"] = "timeout"
        out["max_sim_time_s"] = self.max_sim_s
        x = self.config.extnav
        out["extnav"] = {"enabled": x.enabled, "rate_hz": x.rate_hz, "sent": self.extnav.sent,
                         "resets": self.extnav.resets, "origin_sent": self.extnav.origin_sent,
                         "origin_confirmed": self.extnav.origin_confirmed}
        return out


def write_json(path: str, data: dict) -> None:
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2)
    os.replace(tmp, path)


EXIT_SAFE = frozenset({"landed", "bonded", "aborted"})
