"""``gcs``: the ground-station command line."""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import shutil
import socket
import tempfile
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

from contract.cli_help import HelpFormatter, fault_kinds_text
from gcs.mission.missionfile import MissionError, load_mission

EXIT_SAFE, EXIT_UNSAFE, EXIT_BAD_INPUT = 0, 1, 2
EXIT_TIMEOUT = 3      # the simulated-time limit (--max-sim-time) ended a flight that had not finished
EXIT_INTERRUPTED = 130  # gcs replay stopped with Ctrl-C (128 + SIGINT, the shell's convention)
# --connect without --mocap: where the ground station listens for ATT_POS_MOCAP (where a separate
# `sitl run` sends by default, its --mocap-out); the embedded SITL is told a free port instead
CONNECT_MOCAP = "mavlink-udp://127.0.0.1:14570"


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
        values = (*pad["center_ned_m"], pad["pitch_deg"], pad["size_m"], pad["yaw_deg"])
        out.append(f"{pad_opt}={','.join(repr(float(v)) for v in values)}")    # '=': a value may start with '-'
    start = (*mission.data["start_ned_m"], math.degrees(mission.hover_yaw_rad))
    return out + [f"{start_opt}={','.join(repr(float(v)) for v in start)}"]


CONNECT_WAIT_S = 10.0        # --connect: how long a lab system's client tries to connect
SITL_SERVER_WAIT_S = 60.0    # embedded: how long for the SITL to start serving its lab protocol


@dataclass(frozen=True, slots=True)
class _Served:
    scheme: str
    port: int                # the protocol's base port (QTM: the RT protocol on port + 1)


_UNSERVED = object()


def _served_mocap(uri: str):
    """For the embedded SITL: None (it sends ATT_POS_MOCAP to our port), the lab protocol it
    is to serve and on which base port (a free one if the URI names none), or ``_UNSERVED``."""
    u = urlparse(uri if "://" in uri else f"mavlink-udp://{uri}")
    if u.scheme == "mavlink-udp":
        return None
    if u.scheme != "qualisys" or (u.hostname or "127.0.0.1") not in ("127.0.0.1", "localhost"):
        return _UNSERVED
    if u.port:
        return _Served("qualisys", u.port)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:   # a free port for the RT protocol
        s.bind(("127.0.0.1", 0))
        return _Served("qualisys", s.getsockname()[1] - 1)


def _start_sitl(args, mission, mav_port: int, mocap_port: int, lockstep_port: int | None, truth_json: str,
                event_log: str, served: _Served | None = None, lab=None):
    cmd = [sys.executable, "-m", "sitl", "run",
           "--mavlink", f"udpout:127.0.0.1:{mav_port}", "--mocap-out", f"127.0.0.1:{mocap_port}",
           *_world_args(args, mission), "--seed", str(args.seed), "--truth-json", truth_json,
           "--event-log", event_log, "--exit-with-parent"]
    if served is not None:
        # the lab as the mission describes it: the SITL serves its truth in those axes
        frame = lab.frame(served.scheme)
        cmd += ["--mocap-protocol", served.scheme, "--mocap-bodies", f"{lab.heli_body},{lab.pad_body}",
                "--mocap-axes", frame.axes, f"--mocap-heading-deg={lab.heading_offset_deg!r}",
                "--mocap-origin-ned-m=" + ",".join(repr(float(v)) for v in lab.origin_ned_m)]
    for spec in args.inject or []:
        cmd += ["--inject", spec]
    if args.sitl_signing_key or args.signing_key:
        cmd += ["--signing-key", args.sitl_signing_key or args.signing_key]
    if lockstep_port is not None:
        cmd += ["--lockstep", f"127.0.0.1:{lockstep_port}"]
    else:
        cmd += ["--speedup", str(args.speedup)]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True)


RT_NICE = -10     # free-running: the ground station and its embedded SITL ask for this niceness


def _raise_priority(pids: list[int], nice: int) -> dict:
    """Free-running flights on a busy machine: ask the scheduler to favour the control loop (and
    the embedded SITL, whose stalls no real vehicle has) with a lower niceness. An operator
    without the right (CAP_SYS_NICE) flies at the priority it has, told so once; the summary's
    ``realtime.priority`` says which it was."""
    done, refused = [], None
    for pid in pids:
        try:
            os.setpriority(os.PRIO_PROCESS, pid, nice)
            done.append(pid)
        except OSError as e:         # PermissionError without the right; ProcessLookupError if gone
            refused = refused or f"{e.strerror or e}"
    return {"nice": nice if done else None, "processes": len(done), "refused": refused}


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
    from gcs.io.mocap import LabConfig, open_mocap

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
    if args.max_sim_time is not None and (args.connect or not args.max_sim_time > 0):
        print("gcs: --max-sim-time needs the embedded SITL (no --connect) and a positive limit", file=sys.stderr)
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
    uri = args.mocap or ("mavlink-udp://127.0.0.1:0" if embedded else CONNECT_MOCAP)
    lab = LabConfig.from_section(mission.section("mocap_lab"))
    served = _served_mocap(uri) if embedded else None      # a lab protocol the embedded SITL serves
    if served is _UNSERVED:
        print(f"gcs: --mocap {uri}: the embedded SITL serves mavlink-udp:// and qualisys://127.0.0.1 "
              f"(a real system: --connect)", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        link = VehicleLink(args.connect or "udpin:127.0.0.1:0", signing_key=key)
        # a lab system's client connects to its server: the embedded SITL's once it is started
        mocap = None if served else open_mocap(uri, signing_key=key, lab=lab, connect_wait_s=CONNECT_WAIT_S,
                                               realtime=not args.lockstep)
        lockstep = LockstepPort("127.0.0.1", 0) if args.lockstep else None   # the SITL is told its port
    except (OSError, ValueError, RuntimeError) as e:
        print(f"gcs: cannot open link/mocap: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if link.spec.kind == "serial":
        # a radio that cannot carry the setpoints, the forwarded poses and the streams: refused
        # before anything is armed, naming the rates to lower (docs/architecture.md, "Bandwidth")
        from gcs.app.check import bandwidth_item
        from gcs.app.config import build_config
        item = bandwidth_item(link.spec, build_config(mission), signing=key is not None)   # gcs check's rule
        if not item.ok:
            link.close()
            if mocap is not None:
                mocap.close()
            print(f"gcs: --connect {args.connect}: {item.detail}; nothing was armed", file=sys.stderr)
            return EXIT_BAD_INPUT
    child = None
    tmpdir = tempfile.mkdtemp(prefix=f"gcs-{Path(args.mission).stem}-")   # names the SITL command line too
    truth_json = os.path.join(tmpdir, "sitl_truth.json")
    if embedded:
        child = _start_sitl(args, mission, link.local_port, served.port if served else mocap.port,
                            None if lockstep is None else lockstep.port, truth_json,
                            os.path.join(tmpdir, "sitl_events.jsonl"), served=served, lab=lab)
    # the heavier imports (the planner's numba kernels among them) once the SITL is starting
    from gcs.app.config import build_config
    from gcs.app.report import exit_report
    from gcs.app.runner import EXIT_SAFE as SAFE_OUTCOMES, Runner, write_json
    from gcs.io.recorder import Recorder
    from gcs.view.terminal import Keyboard, LiveDashboard, interactive
    if mocap is None:
        try:
            mocap = open_mocap(f"{served.scheme}://127.0.0.1:{served.port}", lab=lab,
                               connect_wait_s=SITL_SERVER_WAIT_S, alive=lambda: child.poll() is None,
                               realtime=not args.lockstep)
        except (OSError, ValueError, RuntimeError) as e:
            print(f"gcs: cannot connect to the SITL's {served.scheme} server: {e}", file=sys.stderr)
            _stop(child)
            link.close()
            if lockstep is not None:
                lockstep.close()
            shutil.rmtree(tmpdir, ignore_errors=True)
            return EXIT_BAD_INPUT
    display = keyboard = None
    if interactive() and not args.no_dashboard and not args.quiet:
        keyboard = Keyboard()
        display = LiveDashboard()
    out = (lambda s: None) if (args.quiet or display is not None) else (lambda s: print(s, flush=True))
    priority = None               # after the dashboard's process started: it keeps normal priority
    if not args.lockstep and args.nice is not None:
        priority = _raise_priority([os.getpid()] + ([child.pid] if child is not None else []), args.nice)
        if priority["refused"]:
            print(f"gcs: could not raise the control loop's priority to nice {args.nice} ({priority['refused']}); "
                  f"flying at normal priority", file=sys.stderr)
    log_dir = args.log_dir or os.path.join("logs", f"{local_stamp()}-{mission.name}")
    recorder = Recorder(log_dir, epoch_us=int(unix_time_s() * 1e6))
    runner = Runner(build_config(mission), link, mocap, clock, lockstep, out=out, child=child, recorder=recorder,
                    operator=keyboard, display=display, max_sim_s=args.max_sim_time)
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
        # the mocap first: a lab client whose server went away first never returns from its wait
        mocap.close()
        _stop(child)
        link.close()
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
    summary["realtime"]["priority"] = priority
    summary["log_dir"] = log_dir
    summary["seed"] = args.seed if embedded else None     # the embedded SITL's: gcs plot's titles
    recorder.close()
    write_json(os.path.join(log_dir, "summary.json"), summary)
    if embedded and os.path.exists(os.path.join(tmpdir, "sitl_events.jsonl")):
        shutil.copy(os.path.join(tmpdir, "sitl_events.jsonl"), os.path.join(log_dir, "sitl_events.jsonl"))
    shutil.rmtree(tmpdir, ignore_errors=True)
    if args.summary_json:
        write_json(args.summary_json, summary)
    width = shutil.get_terminal_size().columns if sys.stdout.isatty() else None
    for line in exit_report(summary, runner.events, width=width):
        out(line)
    if summary["abort_reason"] == "preflight":
        # the vehicle or the lab is not fit to fly as set up (a parameter that cannot be set, a
        # stream that never comes, no pad in mocap): refused, nothing was armed
        print(f"gcs: preflight refused: {summary['preflight_failure']}; nothing was armed", file=sys.stderr)
        return EXIT_BAD_INPUT
    if summary["outcome"] == "timeout":
        return EXIT_TIMEOUT
    return EXIT_SAFE if summary["outcome"] in SAFE_OUTCOMES else EXIT_UNSAFE


def cmd_check(args) -> int:
    """``gcs check``: the preflight alone, against --connect (or the embedded SITL), never arming."""
    from gcs.io.clock import WallClock, unix_time_s
    from gcs.io.link import VehicleLink
    from gcs.io.mocap import open_mocap

    try:
        mission = load_mission(args.mission)
    except MissionError as e:
        print(f"gcs: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.connect and (args.world or args.inject):
        print("gcs: --world and --inject describe the embedded SITL (no --connect)", file=sys.stderr)
        return EXIT_BAD_INPUT
    from contract.faults import parse_fault
    from contract.signing import SigningKeyError, load_key
    try:
        for spec in args.inject or []:
            parse_fault(spec)
        key = load_key(args.signing_key) if args.signing_key else None
    except (ValueError, SigningKeyError) as e:
        print(f"gcs: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    clock = WallClock()
    embedded = args.connect is None
    uri = args.mocap or ("mavlink-udp://127.0.0.1:0" if embedded else CONNECT_MOCAP)
    if embedded and not uri.startswith("mavlink-udp://") and "://" in uri:
        print(f"gcs check: --mocap {uri}: the embedded SITL's check reads mavlink-udp:// (a lab system: "
              f"--connect the vehicle)", file=sys.stderr)
        return EXIT_BAD_INPUT
    from gcs.io.mocap import LabConfig
    try:
        link = VehicleLink(args.connect or "udpin:127.0.0.1:0", signing_key=key)
        # the mission's lab frame and body names, as gcs run reads them: the pad is checked in it
        mocap = open_mocap(uri, signing_key=key, lab=LabConfig.from_section(mission.section("mocap_lab")))
    except (OSError, ValueError, RuntimeError) as e:
        print(f"gcs: cannot open link/mocap: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    child, tmpdir = None, tempfile.mkdtemp(prefix=f"gcs-check-{Path(args.mission).stem}-")
    if embedded:
        child = _start_sitl(args, mission, link.local_port, mocap.port, None, os.path.join(tmpdir, "truth.json"),
                            os.path.join(tmpdir, "sitl_events.jsonl"))
    from gcs.app.check import Check, MocapTap
    from gcs.app.config import build_config
    from gcs.app.runner import Runner, write_json
    tap = MocapTap(mocap)
    log: list[str] = []
    config = build_config(mission)
    runner = Runner(config, link, tap, clock, out=log.append, child=child)
    check = Check(runner, tap, args.timeout if args.timeout is not None else config.seq.preflight_timeout_s)
    try:
        runner.loop(args.timeout + 60.0 if args.timeout is not None else 900.0, check.tick, check.done)
    except KeyboardInterrupt:
        print("gcs check: interrupted", file=sys.stderr)
    finally:
        _stop(child)
        link.close()
        mocap.close()
        shutil.rmtree(tmpdir, ignore_errors=True)
    items = check.items
    width = max((len(i.name) for i in items), default=10)
    print(f"gcs check: {mission.name} against {link.spec if not embedded else 'the embedded SITL'}, "
          f"{clock.now():.1f} s")
    for i in items:
        print(i.line(width))
    failed = [i for i in items if not i.ok]
    print(f"{len(items) - len(failed)}/{len(items)} passed" + ("" if failed else ": ready to fly (nothing was armed)"))
    if args.summary_json:
        write_json(args.summary_json, {
            "mission": mission.name, "link": str(link.spec), "baud": link.baud, "passed": not failed and bool(items),
            "items": [{"name": i.name, "ok": i.ok, "detail": i.detail, "fix": i.fix} for i in items],
            "commands": runner.link.commands.summary(), "sent": _kinds_sent(runner.link.commands),
            "wall_time_s": clock.now(), "vehicle_log": log[-50:]})
    return EXIT_SAFE if items and not failed else EXIT_BAD_INPUT


def _kinds_sent(book) -> list[str]:
    """Every command kind that went out (settled or still waiting for its ACK)."""
    return sorted({r.kind for r in book.results} | {i.kind for slot in book.slots.values() for i in slot})


def _fan_out_args(p) -> None:
    p.add_argument("--mission", required=True, metavar="FILE", help="mission YAML file")
    p.add_argument("--world", metavar="FILE", help="world file to draw from; the mission's pad and start where it has "
                                                   "none (default: worlds/lab.yaml, the realistic lab set)")
    p.add_argument("--seed", type=int, default=0, metavar="SEED", help="run k flies seed SEED+k")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="local flights at a time; ignored with --scheduler (default: the CPU count, here %(default)s)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this dask.distributed scheduler's workers (default: local processes, --workers)")
    p.add_argument("--max-sim-time", type=float, default=None, metavar="S",
                   help="each run's simulated-time limit in s, as gcs run --max-sim-time (default: 180 s)")
    p.add_argument("--run-wall-limit", type=float, default=None, metavar="S",
                   help="a run still going after this many wall seconds is killed and counted as a hang "
                        "(default: 600 s)")
    p.add_argument("--no-progress", action="store_true", help="one plain line per run instead of the progress bar")


def _fan_out_kw(args, argv) -> dict:
    from gcs.app.campaign import DEFAULT_MAX_SIM_S, DEFAULT_RUN_WALL_S
    return dict(mission=args.mission, world=args.world, seed=args.seed, out=args.out, workers=args.workers,
                scheduler=args.scheduler, plain=args.no_progress,
                max_sim_s=DEFAULT_MAX_SIM_S if args.max_sim_time is None else args.max_sim_time,
                wall_limit_s=DEFAULT_RUN_WALL_S if args.run_wall_limit is None else args.run_wall_limit,
                command=["gcs", *argv])


def cmd_campaign(args, argv) -> int:
    from gcs.app.campaign import CampaignError, run_campaign
    try:
        rep = run_campaign(runs=args.runs, **_fan_out_kw(args, argv))
    except CampaignError as e:
        print(f"gcs campaign: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    lo, hi = rep["success_ci95"]
    print(f"{rep['runs']} runs: success {rep['successes']}/{rep['runs']} = {rep['success_rate']:.2f} "
          f"(95 % {lo:.2f}-{hi:.2f}), crashes {rep['crashes']}, timeouts {rep['timeouts']}, hangs {rep['hangs']}, "
          f"disagreements {rep['truth_disagreements']['runs']}, corridor {rep['corridor_violations']['runs']}; "
          f"{rep['wall_time_s']:.0f} s wall, {rep['runs_per_min']:.1f} runs/min; {args.out}/report.json")
    _say_errors(rep["errors"], args.out)
    return EXIT_SAFE


def _say_errors(errors: int, out: str) -> None:
    if errors:
        print(f"gcs campaign: {errors} run(s) left no summary (a world the SITL refused, a worker that could not "
              f"run gcs): see {out}/runs/NNN/output.txt", file=sys.stderr)


def cmd_sweep(args, argv) -> int:
    from gcs.app.campaign import CampaignError, parse_values, run_sweep
    try:
        res = run_sweep(param=args.param, values=parse_values(args.values), runs_per_value=args.runs_per_value,
                        **_fan_out_kw(args, argv))
    except CampaignError as e:
        print(f"gcs sweep: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for p in res["points"]:
        lo, hi = p["success_ci95"]
        print(f"{args.param} = {p['value']:g}: success {p['successes']}/{p['runs']} (95 % {lo:.2f}-{hi:.2f})")
        _say_errors(p["errors"], f"{args.out}/values/NN")
    print(f"{args.out}/sweep.json")
    return EXIT_SAFE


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
        return EXIT_INTERRUPTED         # stopped by the operator: not bad input
    finally:
        if display is not None:
            display.close()
    return 0 if n else EXIT_BAD_INPUT


_Help = HelpFormatter
FAULT_KINDS = fault_kinds_text()

RUN_EPILOG = f"""\
exit status:
  0  the vehicle ended safe: outcome landed, bonded or aborted (landed after an abort)
  1  it did not: outcome crashed or failsafe; also a flight stopped unfinished (Ctrl-C,
     --max-wall-time, q before arming), which the summary reports as failsafe, and an
     unexpected error (a traceback)
  2  bad input, nothing armed: a usage error, a mission or vehicle file refused, a bad
     --inject or signing key, conflicting options, a link or mocap port that cannot be opened,
     a world the SITL refused, or a refused preflight (a parameter that cannot be set, a
     stream that never comes, no pad in mocap)
  3  outcome timeout: --max-sim-time ended the flight

keys (the live dashboard: an interactive terminal, without --no-dashboard or --quiet):
  a  abort now: in the hover, land; on the approach or in the flare, abort and recover
     (pressed earlier, it acts once the hover is reached)
  q  abort as a, then quit once safe (before arming: quit at once)

mocap:
  embedded SITL (no --connect): the SITL sends ATT_POS_MOCAP to a free local port it is
    told; with --mocap mavlink-udp://HOST:PORT the ground station listens on HOST:PORT and
    the SITL is told 127.0.0.1:PORT
  --connect without --mocap: listens for ATT_POS_MOCAP at {CONNECT_MOCAP}, where a
    separate `sitl run` sends by default (loopback only: a mocap bridge on another machine
    needs --mocap mavlink-udp://0.0.0.0:PORT)
  embedded SITL with --mocap qualisys://127.0.0.1[:BASE_PORT]: the SITL serves its poses in
    Qualisys Track Manager's RT protocol (on BASE_PORT + 1, a free one if none is given) and
    the ground station reads them through the motioncapture client a lab flight uses
  --connect with --mocap: that source: mavlink-udp://HOST:PORT listens on HOST:PORT,
    vicon://HOST, optitrack://HOST, qualisys://HOST[:BASE_PORT], vrpn://HOST read a real
    system (the motioncapture library, gcs[lab]; rigid bodies and lab axes: the mission's
    mocap_lab section, docs/missions.md)

{FAULT_KINDS}
"""

CHECK_EPILOG = f"""\
exit status:
  0  every item passed: the vehicle, the link and the mocap are ready for this mission
  2  an item failed (each FAIL line names its fix), or bad input (a usage error, a mission
     refused, a link or mocap port that cannot be opened, a bad --inject or signing key)

It never arms and never raises the motor interlock: it asks for the streams and writes the
parameters as gcs run's preflight does, and commands the interlock low. The mocap URIs are
those of gcs run (its --help, "mocap"); without --connect, the embedded SITL in real time.
"""

FAN_OUT_EPILOG = """\
exit status:
  0  the flights were flown and judged, whatever their outcomes (runs that left no summary
     are counted as errors and named on stderr)
  2  bad input, nothing flown: a usage error, a mission or world that cannot be used, a
     bad count or limit, a dask scheduler that cannot be reached
"""

REPLAY_EPILOG = """\
exit status:
  0  the flight was played back
  2  a usage error, --speed not positive, a log that cannot be read or holds nothing to
     play
  130  stopped with Ctrl-C
"""


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="gcs",
                                 description="Ground-station autopilot for helicopter landings on inclined pads",
                                 epilog="Exit status 2 is bad input for every command (nothing armed, nothing "
                                        "flown); each command's --help lists the others.")
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="CMD", title="commands",
                            help="gcs CMD --help: the command's options, their defaults, its exit statuses")
    r = sub.add_parser("run", help="fly a mission", description="Fly a mission: with the embedded SITL (the default) "
                       "or a vehicle at --connect.", epilog=RUN_EPILOG, formatter_class=_Help)
    r.add_argument("--mission", required=True, metavar="FILE", help="mission YAML file")
    r.add_argument("--world", metavar="FILE",
                   help="world file for the embedded SITL (worlds/*.yaml): the truth the ground station does not "
                        "know; it is handed to the SITL unread (default: pad and start as the mission says, "
                        "nominal airframe)")
    r.add_argument("--connect", metavar="URI",
                   help="vehicle MAVLink link: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, "
                        "or a serial radio or USB device DEVICE[:BAUD] (DEVICE,BAUD too; baud default 57600), "
                        "e.g. /dev/ttyUSB0:57600 (default: start the embedded SITL)")
    r.add_argument("--mocap", metavar="URI",
                   help="mocap source (mavlink-udp://HOST:PORT, vicon://HOST, ...; see 'mocap' below) (default: the "
                        f"embedded SITL's own stream; with --connect, {CONNECT_MOCAP})")
    r.add_argument("--lockstep", action="store_true",
                   help="embedded SITL in lockstep: simulated time, as fast as the ground station thinks, repeatable")
    r.add_argument("--speedup", type=float, default=1.0, metavar="FACTOR",
                   help="free-running embedded SITL: simulated seconds per wall second")
    r.add_argument("--seed", type=int, default=0, metavar="N", help="seed for every noise source")
    r.add_argument("--no-dashboard", action="store_true", help="plain progress lines instead of the live dashboard")
    r.add_argument("--summary-json", metavar="FILE",
                   help="write the outcome summary here too (default: only LOG_DIR/summary.json)")
    r.add_argument("--log-dir", metavar="DIR", help="flight log directory (default: logs/<timestamp>-<mission name>/)")
    r.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key file: 64 hex digits or a passphrase (docs/security.md) "
                        "(default: unsigned)")
    r.add_argument("--sitl-signing-key", metavar="FILE", help=argparse.SUPPRESS)  # tests: a different key
    r.add_argument("--inject", action="append", metavar="KIND@T[:D]",
                   help="embedded SITL: inject a fault, e.g. mocap_dropout@12.5s:0.5s or gust@liftoff+7.3s:1s; "
                        "repeatable; kinds listed below (default: none, only the world's faults list)")
    r.add_argument("--nice", type=int, default=RT_NICE, metavar="N",
                   help="free-running: the niceness asked for the ground station and its embedded SITL; needs "
                        "CAP_SYS_NICE, else it flies at normal priority")
    r.add_argument("--normal-priority", dest="nice", action="store_const", const=None,
                   help="free-running: leave the processes' priority as it is")
    r.add_argument("--quiet", action="store_true", help="no progress output and no dashboard")
    r.add_argument("--max-wall-time", type=float, default=900.0, metavar="S",
                   help="give up after this many wall seconds (the flight ends unfinished: exit 1)")
    r.add_argument("--max-sim-time", type=float, default=None, metavar="S",
                   help="embedded SITL: end a flight not finished after S s of simulated time as outcome timeout "
                        "(exit 3; default: no limit)")
    ck = sub.add_parser("check", help="the preflight against a vehicle and a mocap system, without arming",
                        description="The whole preflight against the vehicle at --connect (or the embedded SITL) and "
                                    "a mocap system,\nwithout arming: one PASS/FAIL line per item, the fix named on a "
                                    "FAIL.", epilog=CHECK_EPILOG, formatter_class=_Help)
    ck.add_argument("--mission", required=True, metavar="FILE", help="mission YAML file")
    ck.add_argument("--connect", metavar="URI",
                    help="vehicle MAVLink link, as gcs run --connect: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                         "tcpin:HOST:PORT or DEVICE[:BAUD] (default: start the embedded SITL)")
    ck.add_argument("--mocap", metavar="URI",
                    help="mocap source, as gcs run --mocap (default: the embedded SITL's own stream; with --connect, "
                         f"{CONNECT_MOCAP})")
    ck.add_argument("--world", metavar="FILE", help="embedded SITL: its world file, as gcs run --world (default: pad "
                                                    "and start as the mission says, nominal airframe)")
    ck.add_argument("--inject", action="append", metavar="KIND@T[:D]",
                    help="embedded SITL: inject a fault, as gcs run --inject (default: none)")
    ck.add_argument("--seed", type=int, default=0, metavar="N", help="embedded SITL: seed for every noise source")
    ck.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file, as gcs run (default: unsigned)")
    ck.add_argument("--timeout", type=float, default=None, metavar="S",
                    help="give up on the items still failing after S s (default: the mission's "
                         "limits.preflight_timeout_s)")
    ck.add_argument("--summary-json", metavar="FILE", help="write the checklist here too (default: none)")
    ck.set_defaults(speedup=1.0, sitl_signing_key=None)
    c = sub.add_parser("campaign", help="fly many seeded lockstep landings and judge them against the SITL's truth",
                       description="Fly many seeded lockstep landings in a (randomised) world and judge each by\n"
                                   "the SITL's truth (docs/campaign.md).", epilog=FAN_OUT_EPILOG, formatter_class=_Help)
    _fan_out_args(c)
    c.add_argument("--runs", type=int, default=10, metavar="N", help="number of runs")
    sw = sub.add_parser("sweep", help="a small campaign per value of one world key; success rate against it",
                        description="A small campaign per value of one world key, and the success rate against\n"
                                    "it (docs/campaign.md).", epilog=FAN_OUT_EPILOG, formatter_class=_Help)
    _fan_out_args(sw)
    sw.add_argument("--param", required=True, metavar="KEY",
                    help="world key path, e.g. airframe.servo_delay_s, mocap.att_sigma_deg; pad.pitch_deg moves the "
                         "mission's survey too")
    sw.add_argument("--values", required=True, metavar="A:B:STEP|v1,v2,...",
                    help="the values, in the key's unit: A to B in steps of STEP, or a list")
    sw.add_argument("--runs-per-value", type=int, default=5, help="runs at each value (default 5)")
    pl = sub.add_parser(
        "plot", help="draw a recorded flight's figures, or redraw a campaign's",
        description="Draw a flight's figures from its log: trajectory, position, velocity, attitude, collective\n"
                    "and margins (docs/plots.md). Or redraw a campaign's or a sweep's figures from its output.",
        epilog="exit status:\n"
               "  0  figures written (their paths on stdout)\n"
               "  2  bad input: DIR missing, neither a flight log nor a campaign/sweep output, or\n"
               "     unreadable; --phase with a phase the flight never entered, or with a campaign",
        formatter_class=_Help)
    pl.add_argument("log_dir", metavar="DIR",
                    help="a flight's log directory (gcs run --log-dir: ticks.csv, summary.json), or the --out "
                         "directory of gcs campaign (report.json, runs.csv) or gcs sweep (sweep.json)")
    pl.add_argument("--out", metavar="OUTDIR", help="where the PNG files go (default: DIR itself)")
    pl.add_argument("--phase", metavar="NAME[,NAME]",
                    help="a flight only: restrict every figure to these phases plus 0.5 s either side, e.g. "
                         "APPROACH,FLARE; files get a _approach-flare suffix (default: the whole flight)")
    rp = sub.add_parser("replay", help="play a recorded flight back through the dashboard")
    rp.formatter_class, rp.epilog = _Help, REPLAY_EPILOG     # set here: the line above is left as the plot's neighbour
    rp.add_argument("log_dir", help="a flight's log directory (logs/<timestamp>-<mission name>/)")
    rp.add_argument("--speed", type=float, default=1.0, metavar="FACTOR", help="playback speed (1 = real time)")
    rp.add_argument("--no-dashboard", action="store_true", help="plain lines instead of the dashboard")
    ident = sub.add_parser(
        "identify", help="fit a vehicle file's constants to logged identification flights",
        description="Fit the collective map, heave damping, drags and attitude response to the EXCITE phase of\n"
                    "logged flights of an identification mission (missions/identify.yaml) and write a vehicle\n"
                    "file (docs/control.md, \"Identification: gcs identify\").",
        epilog="exit status:\n"
               "  0  the vehicle file and its .identify.json sidecar written\n"
               "  2  bad input: a log without an EXCITE phase, a base vehicle file that cannot be read",
        formatter_class=_Help)
    ident.add_argument("log_dirs", nargs="+", metavar="LOGDIR", help="flight log directories (gcs run --log-dir)")
    ident.add_argument("--out", required=True, metavar="VEHICLE.yaml", help="the vehicle file to write")
    ident.add_argument("--base", metavar="FILE",
                       help="vehicle file whose other keys are kept (default: the logged mission's vehicle file)")
    ident.add_argument("--mass-kg", type=float, metavar="KG",
                       help="the weighed mass: not identifiable from a flight, it scales the fitted forces "
                            "(default: the base file's)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    if args.cmd == "run":
        return cmd_run(args)
    if args.cmd == "check":
        return cmd_check(args)
    if args.cmd == "campaign":
        return cmd_campaign(args, argv)
    if args.cmd == "sweep":
        return cmd_sweep(args, argv)
    if args.cmd == "replay":
        return cmd_replay(args)
    if args.cmd == "identify":
        from gcs.app.identify import IdentifyError, default_base, identify, write
        from contract.schema import FileError
        try:
            base = Path(args.base) if args.base else default_base(Path(args.log_dirs[0]))
            result = identify([Path(d) for d in args.log_dirs], base, args.mass_kg)
            side = write(result, base, Path(args.out))
        except (IdentifyError, FileError, OSError) as e:
            print(f"gcs identify: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        for k, f in result["fitted"].items():
            print(f"{k}: {f['value']:.4g} +- {f['se']:.2g}")
        print(f"{args.out}, {side}")
        return EXIT_SAFE
    if args.cmd == "plot":
        from gcs.app.plot import PlotError, plot_dir
        try:
            files = plot_dir(args.log_dir, args.out, args.phase)
        except PlotError as e:
            print(f"gcs plot: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        for f in files:
            print(f)
        return EXIT_SAFE
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
