"""``gcs``: the ground-station command line."""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import shutil
import tempfile
from pathlib import Path

from gcs.mission.missionfile import MissionError, load_mission

EXIT_SAFE, EXIT_UNSAFE, EXIT_BAD_INPUT = 0, 1, 2


def _world_args(args, mission) -> list[str]:
    """How the embedded SITL learns its world. With ``--world`` the file goes to the SITL
    untouched: the ground station never opens it; the mission's pad and start go along as
    ``--pad-default``/``--start-default``, which the SITL uses only where the world gives none
    (a randomised lab world has no pad: its true pad is the survey plus a drawn error). Without,
    the default world: the nominal airframe, the pad where the mission's survey says and the
    helicopter at the mission's start."""
    pad_opt, start_opt = ("--pad-default", "--start-default") if args.world else ("--pad", "--start")
    out = ["--world", args.world] if args.world else []
    if mission.has_pad:
        pad = mission.section("pad")
        out += [pad_opt, ",".join(repr(float(v)) for v in (*pad["center_ned_m"], pad["pitch_deg"], pad["size_m"]))]
    start = (*mission.data["start_ned_m"], mission.get("hover", "yaw_deg"))
    return out + [start_opt, ",".join(repr(float(v)) for v in start)]


def _start_sitl(args, mission, mav_port: int, mocap_port: int, lockstep_port: int | None, truth_json: str,
                event_log: str):
    cmd = [sys.executable, "-m", "sitl", "run",
           "--mavlink", f"udpout:127.0.0.1:{mav_port}", "--mocap-out", f"127.0.0.1:{mocap_port}",
           *_world_args(args, mission), "--seed", str(args.seed), "--truth-json", truth_json,
           "--event-log", event_log, "--exit-with-parent"]
    for spec in args.inject or []:
        cmd += ["--inject", spec]
    if args.sitl_signing_key or args.signing_key:
        cmd += ["--signing-key", args.sitl_signing_key or args.signing_key]
    if lockstep_port is not None:
        cmd += ["--lockstep", f"127.0.0.1:{lockstep_port}"]
    else:
        cmd += ["--speedup", str(args.speedup)]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True)


def _stop(child) -> None:
    if child is None or child.poll() is not None:
        return
    child.send_signal(signal.SIGTERM)
    try:
        child.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def cmd_run(args) -> int:
    from gcs.io.clock import SimClock, WallClock, local_stamp, sleep_s, unix_time_s
    from gcs.io.link import VehicleLink
    from gcs.io.lockstep import LockstepPort
    from gcs.io.mocap import open_mocap
    from gcs.app.config import build_config
    from gcs.app.runner import EXIT_SAFE as SAFE_OUTCOMES, Runner, write_json

    try:
        mission = load_mission(args.mission)
    except MissionError as e:
        print(f"gcs: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.lockstep and args.connect:
        print("gcs: --lockstep needs the embedded SITL (no --connect)", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.world and args.connect:
        print("gcs: --world describes the embedded SITL's world (no --connect: start `sitl run --world` yourself)",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    from contract.faults import parse_fault
    for spec in args.inject or []:
        try:
            parse_fault(spec)
        except ValueError as e:
            print(f"gcs: --inject: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
    clock = SimClock() if args.lockstep else WallClock()
    embedded = args.connect is None
    from contract.signing import SigningKeyError, load_key
    try:
        key = load_key(args.signing_key) if args.signing_key else None
    except SigningKeyError as e:
        print(f"gcs: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        link = VehicleLink(args.connect or "udpin:127.0.0.1:0", signing_key=key)
        mocap = open_mocap(args.mocap or ("mavlink-udp://127.0.0.1:0" if embedded else "mavlink-udp://127.0.0.1:14570"),
                           clock, signing_key=key)
        lockstep = LockstepPort("127.0.0.1", 0) if args.lockstep else None   # the SITL is told its port
    except (OSError, ValueError) as e:
        print(f"gcs: cannot open link/mocap: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    child = None
    tmpdir = tempfile.mkdtemp(prefix=f"gcs-{Path(args.mission).stem}-")   # names the SITL command line too
    truth_json = os.path.join(tmpdir, "sitl_truth.json")
    if embedded:
        child = _start_sitl(args, mission, link.local_port, mocap.port,
                            None if lockstep is None else lockstep.port, truth_json,
                            os.path.join(tmpdir, "sitl_events.jsonl"))
    from gcs.io.recorder import Recorder
    from gcs.view.terminal import Keyboard, LiveDashboard, interactive
    display = keyboard = None
    if interactive() and not args.no_dashboard and not args.quiet:
        keyboard = Keyboard()
        display = LiveDashboard()
    out = (lambda s: None) if (args.quiet or display is not None) else (lambda s: print(s, flush=True))
    log_dir = args.log_dir or os.path.join("logs", f"{local_stamp()}-{mission.name}")
    recorder = Recorder(log_dir, epoch_us=int(unix_time_s() * 1e6))
    runner = Runner(build_config(mission), link, mocap, clock, lockstep, out=out, child=child, recorder=recorder,
                    operator=keyboard, display=display)
    try:
        runner.run(max_wall_s=args.max_wall_time)
    except KeyboardInterrupt:
        out("gcs: interrupted")
    finally:
        if display is not None:
            sleep_s(0.3)           # let the operator see the final state
            display.close()
        if keyboard is not None:
            keyboard.close()
        _stop(child)
        link.close()
        mocap.close()
        if lockstep is not None:
            lockstep.close()
    if display is not None and not args.quiet:
        out = lambda s: print(s, flush=True)  # noqa: E731
    if child is not None and child.returncode == EXIT_BAD_INPUT and "ARM" not in {n for n, _ in runner.seq.phases}:
        print("gcs: the SITL refused its input (its message is above); nothing was flown", file=sys.stderr)
        recorder.close()
        shutil.rmtree(log_dir, ignore_errors=True)      # nothing flew: no flight log
        shutil.rmtree(tmpdir, ignore_errors=True)
        return EXIT_BAD_INPUT
    truth = None
    if embedded and os.path.exists(truth_json):
        truth = json.loads(Path(truth_json).read_text())
    summary = runner.summary(truth)
    summary["log_dir"] = log_dir
    recorder.close()
    write_json(os.path.join(log_dir, "summary.json"), summary)
    if embedded and os.path.exists(os.path.join(tmpdir, "sitl_events.jsonl")):
        shutil.copy(os.path.join(tmpdir, "sitl_events.jsonl"), os.path.join(log_dir, "sitl_events.jsonl"))
    shutil.rmtree(tmpdir, ignore_errors=True)
    if args.summary_json:
        write_json(args.summary_json, summary)
    out(f"outcome: {summary['outcome']} (reason {summary['abort_reason']}), sim {summary['sim_time_s']:.1f} s, "
        f"wall {summary['wall_time_s']:.1f} s")
    if summary["abort_reason"] == "preflight":
        # the vehicle or the lab is not fit to fly as set up (a parameter that cannot be set, a
        # stream that never comes, no pad in mocap): refused, nothing was armed
        print(f"gcs: preflight refused: {summary['preflight_failure']}; nothing was armed", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_SAFE if summary["outcome"] in SAFE_OUTCOMES else EXIT_UNSAFE


def cmd_replay(args) -> int:
    from gcs.view.replay import replay
    from gcs.view.terminal import LiveDashboard, interactive
    if args.speed <= 0:
        print("gcs replay: --speed must be positive", file=sys.stderr)
        return EXIT_BAD_INPUT
    display = LiveDashboard() if interactive() and not args.no_dashboard else None
    try:
        n = replay(args.log_dir, args.speed, display)
    except (OSError, ValueError, KeyError) as e:
        print(f"gcs replay: {args.log_dir}: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        n = 0
    finally:
        if display is not None:
            display.close()
    return 0 if n else EXIT_BAD_INPUT


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gcs", description="Ground-station autopilot for helicopter landings on inclined pads")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="fly a mission")
    r.add_argument("--mission", required=True, help="mission YAML file")
    r.add_argument("--world", metavar="FILE",
                   help="world file for the embedded SITL (worlds/*.yaml): the truth the ground station does not "
                        "know; it is handed to the SITL unread (default: pad and start as the mission says, "
                        "nominal airframe)")
    r.add_argument("--connect", help="vehicle MAVLink URI (udpin:, udpout:, serial device); default: start the SITL")
    r.add_argument("--mocap", help="mocap URI (mavlink-udp://HOST:PORT, vicon://HOST, ...)")
    r.add_argument("--lockstep", action="store_true", help="embedded SITL in lockstep (fast, repeatable)")
    r.add_argument("--speedup", type=float, default=1.0, help="embedded SITL real-time factor")
    r.add_argument("--seed", type=int, default=0, help="seed for every noise source")
    r.add_argument("--no-dashboard", action="store_true", help="plain line output")
    r.add_argument("--summary-json", help="write the outcome summary here")
    r.add_argument("--log-dir", help="flight log directory (default logs/<timestamp>-<mission>/)")
    r.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key (64 hex digits or a passphrase; docs/security.md)")
    r.add_argument("--sitl-signing-key", metavar="FILE", help=argparse.SUPPRESS)  # tests: a different key
    r.add_argument("--inject", action="append", metavar="KIND@T[:D]",
                   help="embedded SITL: inject a fault, e.g. mocap_dropout@12.5s:0.5s or gust@liftoff+7.3s:1s (docs/reliability.md)")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.add_argument("--max-wall-time", type=float, default=900.0, help="give up after this many wall seconds")
    pl = sub.add_parser("plot", help="write the paper's figures for a recorded flight")
    pl.add_argument("log_dir")
    pl.add_argument("--out", help="output directory (default: the log directory)")
    rp = sub.add_parser("replay", help="play a recorded flight back through the dashboard")
    rp.add_argument("log_dir")
    rp.add_argument("--speed", type=float, default=1.0, help="playback speed factor (1 = real time)")
    rp.add_argument("--no-dashboard", action="store_true", help="plain lines")
    args = ap.parse_args(argv)
    if args.cmd == "run":
        return cmd_run(args)
    if args.cmd == "replay":
        return cmd_replay(args)
    if args.cmd == "plot":
        from gcs.view.plot import plot
        try:
            files = plot(args.log_dir, args.out)
        except (OSError, ValueError) as e:
            print(f"gcs plot: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        for f in files:
            print(f)
        return 0
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
