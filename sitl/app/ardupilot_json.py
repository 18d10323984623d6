"""``sitl ardupilot-json``: the project's helicopter as the physics of a real ArduPilot SITL.

ArduPilot (``--model JSON:ADDR``) sends a frame of servo outputs; this program applies them to
the world (helicopter, pad, Velcro, wind: ``sitl/physics``) for one frame of ArduPilot's time
step and answers with the vehicle's state (docs/real-lab.md, "ArduPilot SITL with our
physics"; the wire: sitl/io/ardupilot_json.py). Physics time advances only when a new frame
comes, by 1/frame_rate each: lockstep with ArduPilot by construction, however fast either
runs. The emulated autopilot (sitl/autopilot) is not used; the mocap emulator is, and its
poses go out as ``ATT_POS_MOCAP`` on the same path as ``sitl run``'s, so a ground station flies
the vehicle through ArduPilot's MAVLink port with mocap from here.

Owns this mode's loop and its one clock (the wall clock, read only for the idle timeout and
the answer-time figures):

* a datagram that is not a servo packet is dropped and counted (``bad_packets``);
* the frame answered last, again (ArduPilot resends a frame it had no answer to): the same
  answer again, no step (``repeated_frames``);
* a frame count lower than the last (ArduPilot restarted): a new world from the start
  (``resets``), then the frame;
* a gap in the count: counted (``skipped_frames``), one frame stepped (the time step is what
  ArduPilot's clock advances by on the answer);
* no packet for ``IDLE_LOG_S``: logged once, and the world waits where it is; the program exits
  only after ``--exit-after-idle S`` (0, the default: never) or on SIGTERM / Ctrl-C.
"""
from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np

from contract.frames import q_wxyz_from_euler
from contract.ids import BODY_HELI, BODY_PAD
from sitl.app.worldfile import WorldSpec, build_world, load_world, with_overrides
from sitl.io.ardupilot_json import JsonPort, ServoPacket, decode_servo, encode_state
from sitl.io.link import MocapPublisher
from sitl.physics.pwm import ServoMap, ServoRail
from sitl.physics.world import World
from sitl.sensors.mocap import MocapEmulator

MIN_PHYSICS_HZ = 1000.0   # a frame rate under this is stepped in equal sub-steps (at most 1 ms each)
IDLE_LOG_S = 2.0          # ArduPilot resends within 1 s; this long without a packet is worth a line


class _Stop(BaseException):
    pass


class Session:
    """One ArduPilot run: the world from its start, stepped one ArduPilot frame at a time."""

    def __init__(self, spec: WorldSpec, seed: int, frame_rate_hz: int, servo_map: ServoMap, publish, log):
        sub = max(1, math.ceil(MIN_PHYSICS_HZ / frame_rate_hz))
        self.world: World = build_world(spec, np.random.default_rng([seed, 2]), dt_s=1.0 / (frame_rate_hz * sub))
        self.rail = ServoRail(servo_map, spec.airframe.collective_for_thrust(0.0))
        self.mocap = MocapEmulator(spec.mocap, np.random.default_rng(seed))
        self._publish = publish
        self._log = log
        self.target_s = 0.0                      # ArduPilot's time: the sum of its frames' steps
        self._next_capture_s = self.mocap.period_s
        self._n_events = 0
        self.last_frame: int | None = None
        self.reply: bytes = self._state()       # the start state, until a frame is stepped

    def advance(self, pkt: ServoPacket) -> bytes:
        """Apply the frame's servo outputs for 1/frame_rate, then the state line to answer."""
        controls, running = self.rail.controls(pkt.pwm_us)
        w = self.world
        self.target_s += 1.0 / pkt.frame_rate_hz
        while w.truth.t_s < self.target_s - 0.5 * w.dt_s:
            w.step(controls, running)
            t = w.truth.t_s
            if t >= self._next_capture_s - 1e-9:
                self._next_capture_s += self.mocap.period_s
                self._capture(t)
            for smp in self.mocap.due(t):
                self._publish(smp)
        while self._n_events < len(w.events):
            ev = w.events[self._n_events]
            self._n_events += 1
            self._log(ev.text, ev.kind)
        self.last_frame = pkt.frame_count
        self.reply = self._state()
        return self.reply

    def _capture(self, t: float) -> None:
        w, m = self.world, self.mocap
        if m.begin_frame(t):
            return
        if w.pad is not None:
            m.capture(t, BODY_PAD, w.pad.center_ned_m, w.pad.q_wxyz)
        m.capture(t, BODY_HELI, w.truth.pos_ned_m, q_wxyz_from_euler(*w.truth.euler_rad))

    def _state(self) -> bytes:
        w = self.world
        tr = w.truth
        return encode_state(tr.t_s, tr.omega_frd_rad_s, w.fdm.specific_force_frd_m_s2(tr), tr.pos_ned_m,
                            tr.vel_ned_m_s, q_wxyz_from_euler(*tr.euler_rad), tr.euler_rad)


def run(args) -> int:
    spec = with_overrides(load_world(args.world, args.seed), pad=args.pad, start_ned_m=args.start and args.start[:3],
                          start_yaw_rad=args.start and args.start[3])
    servo_map = ServoMap(rsc_governed_us=args.rsc_governed_pwm, tail_gyro=args.tail == "gyro")
    try:
        port = JsonPort(args.bind, args.port)
    except OSError as e:
        print(f"sitl: cannot listen on {args.bind}:{args.port}: {e}", file=sys.stderr)
        return 2
    event_log = open(args.event_log, "a", buffering=1) if args.event_log else None
    host, _, mport = args.mocap_out.rpartition(":")
    mocap_pub = MocapPublisher(host or "127.0.0.1", int(mport))
    session: Session | None = None
    stats = {"frames": 0, "repeated_frames": 0, "resets": 0, "skipped_frames": 0, "bad_packets": 0,
             "sessions": 0, "idle_spells": 0}
    answer_us: list[float] = []              # receive to answer, per stepped frame (wall)

    def log(text: str, kind: str = "log") -> None:
        t = round(session.world.truth.t_s, 4) if session is not None else 0.0
        if event_log:
            event_log.write(json.dumps({"t_s": t, "kind": kind, "text": text}) + "\n")
        if args.verbose or kind in ("log", "crash", "bonded"):
            print(f"[sitl {t:8.3f}] {text}", flush=True)

    def stop(*_):
        raise _Stop()
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    if spec.faults:
        log(f"the world's faults are not applied under ArduPilot: {', '.join(spec.faults)}")
    h, p = port.address
    print(f"sitl ardupilot-json: listening on {h}:{p}, mocap to {args.mocap_out}", flush=True)
    last_rx = time.monotonic()
    idle_logged = False
    try:
        while True:
            got = port.recv(0.5)
            now = time.monotonic()
            if got is None:
                idle = now - last_rx
                if idle >= IDLE_LOG_S and not idle_logged:
                    idle_logged = True
                    stats["idle_spells"] += 1
                    log(f"no servo packet for {IDLE_LOG_S:g} s: waiting for ArduPilot, the world held where it is")
                if args.exit_after_idle and idle >= args.exit_after_idle:
                    log(f"no servo packet for {args.exit_after_idle:g} s: exiting (--exit-after-idle)")
                    break
                continue
            data, addr = got
            pkt = decode_servo(data)
            if pkt is None:
                stats["bad_packets"] += 1
                continue
            if idle_logged:
                log(f"servo packets again after {now - last_rx:.1f} s")
                idle_logged = False
            last_rx = now
            if session is not None and pkt.frame_count == session.last_frame:
                stats["repeated_frames"] += 1
                port.send(session.reply, addr)
                continue
            if session is None or session.last_frame is not None and pkt.frame_count < session.last_frame:
                if session is not None:
                    stats["resets"] += 1
                    log(f"frame count {pkt.frame_count} after {session.last_frame}: ArduPilot restarted, "
                        f"the world starts again")
                session = Session(spec, args.seed, pkt.frame_rate_hz, servo_map, mocap_pub.send, log)
                stats["sessions"] += 1
                log(f"ArduPilot at {addr[0]}:{addr[1]}: {len(pkt.pwm_us)} channels, {pkt.frame_rate_hz} Hz, "
                    f"physics step {session.world.dt_s * 1e3:.3f} ms")
            elif pkt.frame_count > session.last_frame + 1:
                stats["skipped_frames"] += pkt.frame_count - session.last_frame - 1
            reply = session.advance(pkt)
            port.send(reply, addr)
            stats["frames"] += 1
            answer_us.append((time.monotonic() - now) * 1e6)
            if len(answer_us) > 200000:
                del answer_us[:100000]
    except _Stop:
        log("stop requested")
    finally:
        w = session.world if session is not None else None
        lat = np.array(answer_us) if answer_us else None
        truth = {
            **stats,
            "world": spec.name,
            "verdict": None if w is None else w.verdict.value,
            "sim_time_s": None if w is None else round(w.truth.t_s, 4),
            "final_pos_ned_m": None if w is None else [float(v) for v in w.truth.pos_ned_m],
            "events": [] if w is None else [{"t_s": round(e.t_s, 4), "kind": e.kind, "text": e.text}
                                            for e in w.events],
            "mocap_sent": mocap_pub.sent,
            "answer_us": None if lat is None else {"p50": round(float(np.percentile(lat, 50)), 1),
                                                   "p99": round(float(np.percentile(lat, 99)), 1),
                                                   "max": round(float(lat.max()), 1)},
        }
        log("end: " + ", ".join(f"{k} {v}" for k, v in stats.items()))
        if args.truth_json:
            tmp = Path(args.truth_json + ".tmp")
            tmp.write_text(json.dumps(truth, indent=1))
            tmp.replace(args.truth_json)
        port.close()
        mocap_pub.close()
        if event_log:
            event_log.close()
    return 0


def add_parser(sub, formatter_class, pad_arg, start_arg) -> None:
    """The ``ardupilot-json`` subcommand (sitl/app/main.py builds the others)."""
    r = sub.add_parser(
        "ardupilot-json", help="be the physics of a real ArduPilot SITL (--model JSON)", formatter_class=formatter_class,
        description="The helicopter, pad, Velcro and mocap emulation driven by a real ArduPilot's servo outputs "
                    "over its JSON interface: start this, then ArduPilot with --model JSON:HOST "
                    "(docs/real-lab.md). Runs until stopped.",
        epilog="exit status:\n  0  stopped (SIGTERM, Ctrl-C, or --exit-after-idle)\n"
               "  2  bad input: a world file refused, a usage error, the port cannot be bound\n")
    r.add_argument("--world", metavar="FILE", help="world file (worlds/*.yaml): airframe, pad, start, mocap noise, "
                   "wind (its faults are not applied) (default: the nominal airframe, no pad, start at the origin)")
    r.add_argument("--pad", type=pad_arg, metavar="N,E,D,PITCH_DEG[,SIZE_M[,YAW_DEG]]",
                   help="put the pad here instead of where the world file says (default: the world's pad)")
    r.add_argument("--start", type=start_arg, metavar="N,E,D[,YAW_DEG]",
                   help="start the helicopter here instead of where the world file says (default: the world's start)")
    r.add_argument("--bind", default="127.0.0.1", metavar="HOST",
                   help="address to listen on for ArduPilot's servo packets (0.0.0.0: ArduPilot on another machine)")
    r.add_argument("--port", type=int, default=9002, metavar="PORT",
                   help="UDP port for the servo packets (ArduPilot sends to 9002; 0: any free port, printed)")
    r.add_argument("--mocap-out", default="127.0.0.1:14570", metavar="HOST:PORT",
                   help="where to send ATT_POS_MOCAP (gcs run --connect listens on 127.0.0.1:14570 by default)")
    r.add_argument("--tail", choices=("pitch", "gyro"), default="pitch",
                   help="servo 4 is the tail-rotor pitch (H_TAIL_TYPE 0: ArduPilot's yaw loop) or a yaw-rate demand "
                        "to the onboard heading-hold gyro (H_TAIL_TYPE 1)")
    r.add_argument("--rsc-governed-pwm", type=float, default=1700.0, metavar="US",
                   help="the RSC pulse (servo 8) that asks the governor for full headspeed: 1000 + 10 x H_RSC_SETPOINT")
    r.add_argument("--seed", type=int, default=0, metavar="N", help="seed for the mocap noise and the wind")
    r.add_argument("--exit-after-idle", type=float, default=0.0, metavar="S",
                   help="exit after this many seconds without a servo packet (default: 0, wait for ever)")
    r.add_argument("--event-log", metavar="FILE", help="append JSON-lines events here (default: none)")
    r.add_argument("--truth-json", metavar="FILE",
                   help="write the counters (frames, bad packets, repeats, resets), the verdict and the answer "
                        "times here on exit (default: none)")
    r.add_argument("-v", "--verbose", action="store_true", help="print every event on stdout")


def check(ap, args) -> None:
    """Usage errors of ``ardupilot-json``, before anything is opened (exit 2 through ``ap.error``)."""
    if not 0 <= args.port < 65536:
        ap.error(f"--port {args.port} is not a UDP port")
    _, _, mport = args.mocap_out.rpartition(":")
    if not mport.isdigit() or not 0 < int(mport) < 65536:
        ap.error(f"--mocap-out: {args.mocap_out!r} is not HOST:PORT")
    if not 1050.0 < args.rsc_governed_pwm <= 2000.0:
        ap.error("--rsc-governed-pwm must be in (1050, 2000] us")
    if args.exit_after_idle < 0:
        ap.error("--exit-after-idle must not be negative")


