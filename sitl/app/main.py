"""``sitl run``: the vehicle process. Owns the SITL's scheduling loop and its one clock.

Per 1 ms physics step: onboard attitude loop (its own 400 Hz) -> rotor model -> JSBSim -> contact models;
mocap frames are captured at the mocap rate and delivered after their latency; telemetry
goes out at its rates. In lockstep the loop stops at the end of every 10 ms frame (the
mocap period), sends a FRAME on the lockstep channel and waits for the ground station's
ANSWER and the MAVLink messages it counts (sitl/app/lockstep.py; docs/architecture.md,
"Lockstep protocol"), so simulated time advances only as fast as the ground station thinks
and a seed fixes the whole flight.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import os
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from contract.frames import q_wxyz_from_euler
from contract.links import parse_link
from contract.signing import SigningKeyError, load_key
from sitl.autopilot.emulator import Autopilot
from contract.cli_help import HelpFormatter, fault_kinds_text
from contract.faults import parse_fault
from sitl.app import ardupilot_json
from sitl.app.faults import Schedule
from sitl.app.lockstep import START_WAIT_S, Lockstep, handle_all
from sitl.app.worldfile import WorldError, build_world, load_world, with_overrides
from sitl.io.link import MocapPublisher, VehicleLink
from sitl.io.lockstep import LockstepClient
from contract.ids import BODY_HELI, BODY_PAD
from sitl.sensors.mocap import MocapEmulator
from sitl.physics.pad import PadGeometry
from sitl.physics.world import Verdict, World

GUST_NED_N = np.array([0.0, 5.5, 0.0])     # the injected gust: eastward, 0.43 g on 1.3 kg
MOCAP_JUMP_NED_M = np.array([0.0, 1.5, 0.0])  # the injected mocap outlier
REFUSED_STREAMS = frozenset({"EXTENDED_SYS_STATE"})   # the stream_refused fault: never sent, though ACKed


class _Stop(BaseException):
    pass


def run(args) -> int:
    # The world drawn for this seed (its own stream, sitl/app/randomise.py), then the command
    # line's pad and start, then the drawn pad and start errors on top of those.
    spec = with_overrides(load_world(args.world, args.seed), pad=args.pad, start_ned_m=args.start and args.start[:3],
                          start_yaw_rad=args.start and args.start[3], pad_default=args.pad_default,
                          start_default=args.start_default)
    params = spec.airframe
    world = build_world(spec, np.random.default_rng([args.seed, 2]))   # the wind's own stream
    rng = np.random.default_rng(args.seed)
    faults = Schedule([parse_fault(x) for x in list(spec.faults) + list(args.inject or [])])
    mocap = MocapEmulator(spec.mocap, rng)
    key = load_key(args.signing_key) if args.signing_key else None
    event_log = open(args.event_log, "a", buffering=1) if args.event_log else None
    link = VehicleLink(args.mavlink, signing_key=key, log=lambda text: log(text, "security"))
    mocap_pub = _mocap_out(args, spec.mocap, key)

    def log(text: str, kind: str = "log") -> None:
        rec = {"t_s": round(world.truth.t_s, 4), "kind": kind, "text": text}
        if kind == "security":
            print(f"sitl: {text}", file=sys.stderr, flush=True)
        if event_log:
            event_log.write(json.dumps(rec) + "\n")
        if args.verbose:
            print(f"[sitl {rec['t_s']:8.3f}] {text}", flush=True)

    ap = Autopilot(link.mav, params.hover_collective, params.governed_rpm, log=lambda t: log(t, "statustext"),
                   params=spec.autopilot.params, ekf_ready_s=spec.autopilot.ekf_ready_s)
    lock = None
    if args.lockstep:
        lhost, _, lport = args.lockstep.rpartition(":")
        parent_pid = os.getppid()
        lock = Lockstep(LockstepClient(lhost or "127.0.0.1", int(lport)), link, ap, mocap_pub, log,
                        peer_alive=(lambda: os.getppid() == parent_pid) if args.exit_with_parent else None)

    def stop(*_):
        raise _Stop()
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)

    lockstep = lock is not None
    parent = os.getppid()
    orphan_since: list[float] = []

    def orphan_check(step: int) -> bool:
        """Started by a ground station that has died: fly the failsafe, then exit once safe."""
        if not args.exit_with_parent or step % 1000 or os.getppid() == parent:
            return False
        if not orphan_since:
            orphan_since.append(world.truth.t_s)
            log("parent ground station gone: vehicle failsafe, exit once disarmed")
        return not ap.armed or world.truth.t_s - orphan_since[0] > 120.0

    dt = world.dt_s
    steps_per_frame = max(1, int(round(mocap.period_s / dt)))
    step = 0
    n_events = 0
    wall0 = time.monotonic()
    track: list[list[float]] = []   # true CG position at 10 Hz while armed: [t, n, e, d]
    max_lag_s = 0.0          # free-running, while armed: how far the simulation fell behind the wall clock at worst
    perf = {"physics_s": 0.0, "autopilot_s": 0.0, "handshake_s": 0.0}   # wall time per part (bench/)
    clock = time.perf_counter
    log(f"sitl start: lockstep={args.lockstep} speedup={args.speedup} seed={args.seed} "
        f"pad={'none' if world.pad is None else f'{math.degrees(world.pad.pitch_rad):.0f} deg heading {math.degrees(world.pad.yaw_rad):.0f} deg'}")
    gc.collect()        # the start-up's objects (JSBSim, NumPy, pymavlink) kept out of every later
    gc.freeze()         # collection: a full one over them stalls the free-running loop by 60 ms and more
    loop_wall0 = clock()
    try:
        if lock is not None:
            # Do not start the clock before someone is listening: at t = 0, announce ourselves
            # (HEARTBEAT, as a vehicle does) and the frame-0 FRAME until a ground station answers.
            def announce() -> None:
                ap._next_due.pop("HEARTBEAT", None)   # keep announcing while we wait
                for m in ap.telemetry(0.0, world.truth, 0.0, world.battery, False):
                    link.send(m)
            if not lock.start(announce):
                log(f"lockstep: no answer from a ground station within {START_WAIT_S:g} s, exiting")
                return 1
        while True:
            t = world.truth.t_s
            if args.max_sim_time and t >= args.max_sim_time:
                break
            tr = world.truth
            w0 = clock()
            controls = ap.controls(t, tr.dcm_ned_from_frd, tr.euler_rad, tr.vel_ned_m_s, world.on_ground)
            w1 = clock()
            world.disturbance_ned_n = GUST_NED_N if faults.active("gust", t) else None
            world.step(controls, ap.rotor_running)
            perf["physics_s"] += clock() - w1
            perf["autopilot_s"] += w1 - w0
            step += 1
            t = world.truth.t_s
            if faults.fire_once("battery_low", t):
                world.battery = replace(world.battery, used_mah=0.9 * world.battery.capacity_mah)
                log("fault: battery_low", "fault")
            link.down = faults.active("link_loss", t)
            ap.silent_streams = REFUSED_STREAMS if faults.active("stream_refused", t) else frozenset()
            if world.verdict is Verdict.CRASHED and step % 1000 == 0:
                # keep saying so: a crash report lost on a bad link must not read as a safe end
                link.send(link.mav.statustext_encode(2, b"SITL: crashed (rotor/tail strike or impact)"))
            while n_events < len(world.events):
                ev = world.events[n_events]
                n_events += 1
                faults.saw(ev.kind, ev.t_s)
                log(ev.text, ev.kind)
                link.send(link.mav.statustext_encode(4 if ev.kind == "crash" else 6, f"SITL: {ev.text}".encode()[:50]))
            if step % 100 == 0 and ap.armed:
                track.append([round(t, 3)] + [round(float(v), 3) for v in world.truth.pos_ned_m])
            if step % steps_per_frame == 0:
                _capture_frame(mocap, world, faults, t)
            # Telemetry first, then mocap: without lockstep the ground station ticks on the
            # helicopter pose, and on loopback a datagram is in the receiver's buffer when sendto
            # returns, so it has seen all telemetry up to that step.
            for m in ap.telemetry(t, world.truth, world.rotor.spool, world.battery, world.bonded,
                                  lambda: world.fdm.specific_force_frd_m_s2(world.truth)):
                link.send(m)
            mocap_pub.send_all(mocap.due(t))
            if lock is not None and step % steps_per_frame == 0:
                # The FRAME goes last, counting the frame's telemetry and mocap: the ground
                # station ticks on it once it has them all (docs/architecture.md#lockstep-protocol).
                if lockstep:
                    w0 = clock()
                    answered = lock.end_frame(t)
                    perf["handshake_s"] += clock() - w0
                    if not answered:
                        lockstep = False                   # the ground station is gone: run on alone
                        wall0 = time.monotonic() - t / args.speedup
                elif lock.frame_free(t):
                    lockstep = True                        # it is back: lockstep again
                    log("lockstep: ground station answering again")
            if not lockstep:                               # in lockstep everything is handled at the frame end
                if step % 5 == 0:
                    handle_all(link, ap, link.poll(0.0), t)
                if step % 10 == 0:
                    lag = wall0 + t / args.speedup - time.monotonic()
                    if lag > 0:
                        time.sleep(lag)
                    elif ap.armed:            # start-up costs on the ground are not flight
                        max_lag_s = max(max_lag_s, -lag)
            if orphan_check(step):
                break
    except _Stop:
        log("sitl stop requested")
    finally:
        verdict = world.verdict
        td = world.touchdown

        def contact(td):
            return None if td is None else {
                "normal_speed_m_s": td.normal_speed_m_s, "tangential_speed_m_s": td.tangential_speed_m_s,
                "alignment_deg": math.degrees(td.alignment_rad), "body_rate_rad_s": td.body_rate_rad_s,
                "pos_pad_m": [float(v) for v in td.pos_pad_m],
            }
        truth = {
            "verdict": verdict.value,
            "world": spec.name,
            "sim_time_s": round(world.truth.t_s, 3),
            "events": [{"t_s": round(e.t_s, 4), "kind": e.kind, "text": e.text} for e in world.events],
            "touchdown": contact(td),               # the bonding touch (else the last one)
            "first_contact": contact(world.first_contact),   # the first touch, at its first contact
            "bounces": world.bounces,
            "track_ned_m": track,
            "bad_packets": link.bad_packets,
            "rejected_unsigned": link.rejected_unsigned,
            "rejected_setpoints": ap.rejected_setpoints,
            # VISION_POSITION_ESTIMATE as an ArduPilot EKF3 would have taken them (sitl/autopilot/extnav.py)
            "extnav": ap.extnav.report(),
            "handler_errors": ap.handler_errors,
            "mocap_dropped": mocap.dropped,
            "mocap_frozen": mocap.frozen,
            "mocap_bursts": [[round(t0, 4), round(d, 4)] for t0, d in mocap.bursts],
            # What the world's `randomise` section drew for this seed (flat key -> value); the
            # ground station never sees it.
            "drawn": dict(spec.drawn),
            "lockstep": None if lock is None else lock.stats(),
            # Free-running only: a simulation that falls behind freezes its vehicle while the
            # ground station's clock runs on, so a lag over the mocap timeout is a pose gap no
            # real vehicle would have caused (docs/performance.md, "Real time").
            "realtime_lag_max_s": None if lock is not None else round(max_lag_s, 4),
            "final_pos_ned_m": [float(v) for v in world.truth.pos_ned_m],
            # Where the SITL's wall time went (bench/run.py): the 1 ms physics steps, the onboard
            # autopilot, the lockstep handshake (waiting for the ground station), the rest of the loop.
            "perf": {"steps": step, "loop_wall_s": round(clock() - loop_wall0, 4),
                     **{k: round(v, 4) for k, v in perf.items()}},
            "battery_v": world.battery.voltage_v,
        }
        log(f"sitl end: verdict {verdict.value}", "verdict")
        if args.truth_json:
            tmp = Path(args.truth_json + ".tmp")
            tmp.write_text(json.dumps(truth, indent=1))
            tmp.replace(args.truth_json)
        link.close()
        mocap_pub.close()
        if lock is not None:
            lock.client.close()
        if event_log:
            event_log.close()
    return 0 if verdict is not Verdict.CRASHED else 1


def _mocap_out(args, noise, key):
    """Where the emulator's poses go: ATT_POS_MOCAP datagrams (``--mocap-protocol mavlink``), or a
    lab system's own protocol served to its client (``qualisys``: sitl/io/qualisys.py)."""
    host, _, port = args.mocap_out.rpartition(":")
    if args.mocap_protocol == "mavlink":
        return MocapPublisher(host or "127.0.0.1", int(port), signing_key=key)
    from contract.mocap_axes import lab_frame
    from sitl.io.qualisys import QtmServer
    lab = lab_frame(args.mocap_axes, args.mocap_origin_ned_m, args.mocap_heading_deg)
    return QtmServer(host or "127.0.0.1", int(port), args.mocap_bodies, lab, noise.rate_hz,
                     residual_mm=noise.pos_sigma_m * 1000.0)


def _capture_frame(mocap: MocapEmulator, world: World, faults: Schedule, t: float) -> None:
    """One mocap frame, with the world's dropout bursts and the scheduled faults applied."""
    if mocap.begin_frame(t):
        return
    if faults.active("mocap_dropout", t):
        mocap.dropped += 1
        return
    frozen = faults.active("mocap_freeze", t)
    if world.pad is not None and not faults.active("pad_hidden", t):
        mocap.capture(t, BODY_PAD, world.pad.center_ned_m, world.pad.q_wxyz, frozen=frozen)
    pos = world.truth.pos_ned_m
    if faults.fire_once("mocap_jump", t):
        pos = pos + MOCAP_JUMP_NED_M
    mocap.capture(t, BODY_HELI, pos, q_wxyz_from_euler(*world.truth.euler_rad), frozen=frozen)


def _floats(text: str, n_min: int, n_max: int, form: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if not n_min <= len(vals) <= n_max or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"{text!r} is not {form}")
    return vals


def _pad_arg(text: str) -> PadGeometry:
    v = _floats(text, 4, 6, "N,E,D,PITCH_DEG[,SIZE_M[,YAW_DEG]]")
    if not 0.0 <= v[3] <= 90.0:
        raise argparse.ArgumentTypeError(f"pad pitch {v[3]:g} deg is outside [0, 90]")
    if len(v) > 4 and not 0.3 <= v[4] <= 5.0:
        raise argparse.ArgumentTypeError(f"pad size {v[4]:g} m is outside [0.3, 5]")
    if len(v) > 5 and not -180.0 <= v[5] <= 180.0:
        raise argparse.ArgumentTypeError(f"pad heading {v[5]:g} deg is outside [-180, 180]")
    return PadGeometry(np.array(v[:3]), math.radians(v[3]), *v[4:5], *(math.radians(y) for y in v[5:6]))


def _start_arg(text: str) -> tuple[float, float, float, float]:
    v = _floats(text, 3, 4, "N,E,D[,YAW_DEG]")
    return v[0], v[1], v[2], math.radians(v[3] if len(v) == 4 else 0.0)


def _vec3_arg(text: str) -> tuple[float, float, float]:
    return tuple(_floats(text, 3, 3, "N,E,D"))


def _names_arg(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(","))
    if len(names) != 2 or not all(names) or len(set(names)) != 2:
        raise argparse.ArgumentTypeError(f"{text!r}: two different rigid-body names, HELI,PAD")
    return names


_Help = HelpFormatter


# the fault kinds from the parser's own lists (contract/faults.py), so a new kind shows up here by itself
RUN_EPILOG = f"""\
exit status:
  0  the run ended (SIGTERM or Ctrl-C, --max-sim-time, or, with --exit-with-parent, the
     ground station gone and the vehicle disarmed, or 120 s after) and the vehicle did not
     crash
  1  the vehicle crashed; or, in lockstep, no ground station answered within {START_WAIT_S:g} s; or an
     unexpected error (a traceback)
  2  bad input, nothing simulated: a usage error (a bad --pad, --start, --lockstep,
     --inject or --mavlink URI, a --speedup not positive), a world file refused, an
     unreadable signing key, a --mavlink link that cannot be opened (a port in use, a
     serial device missing, a refused TCP connect)

""" + fault_kinds_text() + "\n"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sitl", description="JSBSim helicopter SITL speaking MAVLink",
                                 epilog="Exit status 2 is bad input; sitl run --help lists the others.")
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="CMD", title="commands",
                            help="sitl CMD --help: the command's options, their defaults, its exit statuses")
    r = sub.add_parser("run", help="run the vehicle", description="Run the simulated vehicle: MAVLink in, mocap and "
                       "telemetry out, until stopped.", epilog=RUN_EPILOG, formatter_class=_Help)
    r.add_argument("--mavlink", default="udpout:127.0.0.1:14550", metavar="URI",
                   help="MAVLink link: udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT (the ground station "
                        "connects with tcp:HOST:PORT), tcp:HOST:PORT, or a serial device DEVICE[:BAUD] such as "
                        "/dev/pts/3:57600 (docs/architecture.md, \"Links\")")
    r.add_argument("--mocap-out", default="127.0.0.1:14570", metavar="HOST:PORT",
                   help="mavlink: where to send ATT_POS_MOCAP (gcs run --connect listens on 127.0.0.1:14570 by "
                        "default); qualisys: the QTM base port, the RT protocol served on PORT + 1 as QTM does "
                        "(e.g. 127.0.0.1:22222)")
    r.add_argument("--mocap-protocol", choices=("mavlink", "qualisys"), default="mavlink",
                   help="how the emulated mocap is served: ATT_POS_MOCAP datagrams, or Qualisys Track Manager's "
                        "real-time protocol (TCP, data frames by UDP to the port the client names)")
    r.add_argument("--mocap-bodies", type=_names_arg, default=("heli", "pad"), metavar="HELI,PAD",
                   help="qualisys: the rigid bodies' names (the mission's mocap_lab.heli_body and pad_body)")
    r.add_argument("--mocap-axes", choices=("z_up", "y_up", "enu", "ned"), default="z_up",
                   help="qualisys: the lab's axes the poses are served in (contract/mocap_axes.py; QTM: z_up)")
    r.add_argument("--mocap-heading-deg", type=float, default=0.0, metavar="DEG",
                   help="qualisys: the lab's axes turned clockwise from north by this")
    r.add_argument("--mocap-origin-ned-m", type=_vec3_arg, default=(0.0, 0.0, 0.0), metavar="N,E,D",
                   help="qualisys: the lab's origin, NED m")
    r.add_argument("--world", metavar="FILE",
                   help="world file (worlds/*.yaml): true airframe, pad, start, mocap noise, faults "
                        "(default: the nominal airframe, no pad, start at the origin)")
    r.add_argument("--pad", type=_pad_arg, metavar="N,E,D,PITCH_DEG[,SIZE_M[,YAW_DEG]]",
                   help="put the pad here instead of where the world file says (NED m, pitch deg, size m, "
                        "heading deg: the approach's) "
                        "(default: the world's pad)")
    r.add_argument("--start", type=_start_arg, metavar="N,E,D[,YAW_DEG]",
                   help="start the helicopter here instead of where the world file says (NED m, yaw deg, 0 if "
                        "left out) (default: the world's start)")
    r.add_argument("--pad-default", type=_pad_arg, metavar="N,E,D,PITCH_DEG[,SIZE_M[,YAW_DEG]]",
                   help="the pad if the world file has none (gcs run --world: the mission's survey); "
                        "the world's pad errors are added to it (default: none)")
    r.add_argument("--start-default", type=_start_arg, metavar="N,E,D[,YAW_DEG]",
                   help="the start if the world file gives none (gcs run --world: the mission's start) "
                        "(default: none)")
    r.add_argument("--lockstep", metavar="HOST:PORT",
                   help="lockstep with the ground station whose lockstep channel is at HOST:PORT: "
                        "advance only when it answers (docs/architecture.md, 'Lockstep protocol') "
                        "(default: free-running, paced by --speedup)")
    r.add_argument("--speedup", type=float, default=1.0, metavar="FACTOR",
                   help="when not in lockstep: simulated seconds per wall second")
    r.add_argument("--seed", type=int, default=0, metavar="N", help="seed for every noise source")
    r.add_argument("--max-sim-time", type=float, default=0.0, metavar="S",
                   help="stop after this many simulated seconds (default: 0, no limit)")
    r.add_argument("--event-log", metavar="FILE", help="append JSON-lines events here (default: none)")
    r.add_argument("--truth-json", metavar="FILE", help="write the SITL's verdict here on exit (default: none)")
    r.add_argument("--inject", action="append", metavar="KIND@T[:D]",
                   help="inject a fault, e.g. mocap_dropout@12.5s:0.5s or gust@liftoff+7.3s:1s; repeatable; kinds "
                        "listed below (default: none, only the world's faults list)")
    r.add_argument("--exit-with-parent", action="store_true",
                   help="when the parent process dies, fly the failsafe and exit once disarmed")
    r.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing: sign everything, ignore unsigned/wrongly signed/replayed input "
                        "(default: no signing)")
    r.add_argument("-v", "--verbose", action="store_true",
                   help="print every event (log lines, status texts, faults, contacts, the verdict) on stdout, "
                        "stamped with the simulated time")
    ardupilot_json.add_parser(sub, _Help, _pad_arg, _start_arg)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.cmd == "ardupilot-json":
        ardupilot_json.check(ap, args)
        try:
            return ardupilot_json.run(args)
        except WorldError as e:
            print(f"sitl: {e}", file=sys.stderr)
            return 2
    if args.speedup <= 0:
        ap.error("--speedup must be positive")
    if args.lockstep is not None:
        _, _, lport = args.lockstep.rpartition(":")
        if not lport.isdigit() or not 0 < int(lport) < 65536:
            ap.error(f"--lockstep: {args.lockstep!r} is not HOST:PORT")
    for spec in args.inject or []:
        try:
            parse_fault(spec)
        except ValueError as e:
            ap.error(f"--inject: {e}")
    try:
        parse_link(args.mavlink)
    except ValueError as e:
        ap.error(f"--mavlink: {e}")
    try:
        return run(args)
    except (WorldError, SigningKeyError) as e:
        print(f"sitl: {e}", file=sys.stderr)
        return 2
    except OSError as e:          # the link (or the mocap socket) cannot be opened
        print(f"sitl: cannot open {args.mavlink}: {e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
