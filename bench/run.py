"""The performance benchmark: one table from one run, each project figure beside its floor.

    .venv/bin/python bench/run.py              # the whole table (about 3 minutes on 2 cores)
    .venv/bin/python bench/run.py --quick      # fewer repetitions and campaign runs
    .venv/bin/python bench/run.py --json out.json

Floors: a bare JSBSim step of the project's aircraft (``FGFDMExec.run``) and a bare loopback
UDP round trip between two processes. Project figures: the SITL's physics step with each
effect on and off, the vehicle's per-step cost inside a real lockstep flight (from the SITL's
``perf`` record), the ground station's tick percentiles with and without the flare planner
(from the flight's summary), the lockstep real-time factor of the hover and slope60 missions
(the same ``gcs run --lockstep`` two-process path as a user's), and campaign landings per
minute (``gcs campaign``). A benchmark, not a test: it asserts nothing and never runs in CI.
The latest table and the history of what changed it: docs/performance.md.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if "--root" in sys.argv:             # measure another checkout (an older commit): its code, this script
    ROOT = Path(sys.argv[sys.argv.index("--root") + 1]).resolve()
sys.path.insert(0, str(ROOT))

from sitl.app.worldfile import build_world, load_world  # noqa: E402
from sitl.physics.fdm import Fdm  # noqa: E402
from sitl.physics.pad import PadGeometry  # noqa: E402
from sitl.physics.rotor import RotorControls, RotorState  # noqa: E402

FRAME_S = 0.01            # the lockstep frame (the mocap period): 10 physics steps
WORLD = ROOT / "worlds" / "lab.yaml"
SEED = 1000               # a lab draw that bonds on slope60


def _time_per_call(fn, n: int) -> float:
    """Mean wall seconds per call of ``fn`` over ``n`` calls (after a short warm-up)."""
    for _ in range(min(200, n)):
        fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


# ------------------------------------------------------------------ floors
def bare_fdm_step_s(n: int) -> float:
    """``FGFDMExec.run()`` of the project's aircraft, hovering on a constant wrench."""
    spec = load_world(str(WORLD), SEED)
    fdm = Fdm(spec.airframe, start_ned_m=(0.0, 0.0, -2.0))
    weight = spec.airframe.mass_kg * 9.80665
    fdm.set_wrench(np.array([0.0, 0.0, -weight]), np.zeros(3))
    return _time_per_call(fdm._f.run, n)


def _echo(port_q) -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port_q.put(s.getsockname()[1])
    while True:
        data, addr = s.recvfrom(2048)
        if data == b"stop":
            return
        s.sendto(data, addr)


def udp_round_trip_s(n: int) -> float:
    """A 28-byte datagram (the lockstep FRAME's size) to another process on loopback and back."""
    q = multiprocessing.Queue()
    p = multiprocessing.Process(target=_echo, args=(q,), daemon=True)
    p.start()
    addr = ("127.0.0.1", q.get(timeout=10))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.settimeout(5.0)
    msg = bytes(28)

    def rtt():
        s.sendto(msg, addr)
        s.recvfrom(2048)
    try:
        return _time_per_call(rtt, n)
    finally:
        s.sendto(b"stop", addr)
        p.join(timeout=5)
        s.close()


# ------------------------------------------------------------------ the SITL's physics step
EFFECTS = {
    # name: how to switch it off in the world spec
    "servo dynamics": lambda spec: replace(spec, airframe=replace(
        spec.airframe, servo_delay_s=0.0, servo_wn_rad_s=0.0, tail_servo_delay_s=0.0, tail_servo_time_constant_s=0.0)),
    "flybar": lambda spec: replace(spec, airframe=replace(spec.airframe, flybar_time_constant_s=0.0)),
    "ground effect": lambda spec: replace(spec, airframe=replace(spec.airframe, ground_effect_gain=0.0)),
    "wind": lambda spec: replace(spec, wind=replace(spec.wind, mean_ned_m_s=(0.0, 0.0, 0.0), turbulence_sigma_m_s=0.0,
                                                    gust_m_s=0.0)),
    "pad contact": lambda spec: replace(spec, pad=None),
}


def _bench_spec():
    """The lab draw, turbulent, with the pad 1 m ahead of the hovering vehicle (the approach:
    the contact test runs every step), the vehicle 1.5 m up."""
    spec = load_world(str(WORLD), SEED)
    wind = replace(spec.wind, turbulence_sigma_m_s=max(spec.wind.turbulence_sigma_m_s, 0.2))
    pad = PadGeometry(np.array([1.0, 0.0, -1.5]), math.radians(60.0))
    return replace(spec, wind=wind, pad=pad, start_ned_m=(0.0, 0.0, -1.5))


def physics_step_s(spec, n: int) -> float:
    """``World.step`` at hover collective with the rotor at speed (the autopilot not included)."""
    world = build_world(spec, np.random.default_rng([SEED, 2]))
    world.rotor = RotorState(spool=1.0)
    u = RotorControls(collective=spec.airframe.hover_collective)
    return _time_per_call(lambda: world.step(u, True), n)


# ------------------------------------------------------------------ whole flights
def fly(mission: str, out_dir: Path) -> dict:
    """One ``gcs run --lockstep`` in the lab world; its summary, with the command's own wall time."""
    summary = out_dir / f"{Path(mission).stem}.json"
    cmd = [sys.executable, "-m", "gcs", "run", "--mission", mission, "--world", str(WORLD), "--seed", str(SEED),
           "--lockstep", "--no-dashboard", "--quiet", "--summary-json", str(summary),
           "--log-dir", str(out_dir / Path(mission).stem)]
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, check=False, env=_env())
    wall = time.perf_counter() - t0
    s = json.loads(summary.read_text())
    s["command_wall_s"] = wall
    return s


def campaign(runs: int, out_dir: Path) -> dict:
    out = out_dir / "campaign"
    cmd = [sys.executable, "-m", "gcs", "campaign", "--mission", "missions/slope60.yaml", "--world", str(WORLD),
           "--runs", str(runs), "--seed", str(SEED), "--workers", "2", "--max-sim-time", "60",
           "--out", str(out), "--no-progress"]
    subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, check=False, env=_env())
    return json.loads((out / "report.json").read_text())


def _env() -> dict:
    """The flights import the measured checkout's code."""
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


# ------------------------------------------------------------------ the table
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, a 4-run campaign")
    ap.add_argument("--campaign-runs", type=int, help="campaign landings to fly (default 20; --quick 4)")
    ap.add_argument("--json", help="write the figures here too")
    ap.add_argument("--root", help="measure the checkout at this path (e.g. an older commit) instead of this one")
    args = ap.parse_args(argv)
    n = 5_000 if args.quick else 20_000
    runs = args.campaign_runs or (4 if args.quick else 20)
    rows: list[tuple[str, str, str]] = []     # (figure, value, ratio to its floor)
    fig: dict = {}

    fdm_s = bare_fdm_step_s(n)
    rtt_s = udp_round_trip_s(n // 4)
    floor_rtf = FRAME_S / (10 * fdm_s + rtt_s)
    fig.update(fdm_step_us=1e6 * fdm_s, udp_rtt_us=1e6 * rtt_s, floor_real_time_factor=floor_rtf)
    rows += [("bare JSBSim step, FGFDMExec.run()", f"{1e6 * fdm_s:.1f} us", "floor"),
             ("bare loopback UDP round trip (2 processes)", f"{1e6 * rtt_s:.1f} us", "floor"),
             ("lockstep floor: 10 bare steps + 1 round trip per 10 ms frame", f"{floor_rtf:.0f}x real time", "floor")]

    spec = _bench_spec()
    all_on = physics_step_s(spec, n)
    fig["physics_step_us"] = {"all effects": 1e6 * all_on}
    rows.append(("SITL physics step, every effect on", f"{1e6 * all_on:.1f} us", f"{all_on / fdm_s:.1f}x"))
    for name, off in EFFECTS.items():
        t = physics_step_s(off(spec), n)
        fig["physics_step_us"][f"{name} off"] = 1e6 * t
        rows.append((f"  ... {name} off", f"{1e6 * t:.1f} us", f"{t / fdm_s:.1f}x"))
    bare = spec
    for off in EFFECTS.values():
        bare = off(bare)
    t = physics_step_s(bare, n)
    fig["physics_step_us"]["all off"] = 1e6 * t
    rows.append(("  ... every effect off", f"{1e6 * t:.1f} us", f"{t / fdm_s:.1f}x"))

    with tempfile.TemporaryDirectory(prefix="bench-") as tmp:
        tmpd = Path(tmp)
        flights = {m: fly(f"missions/{m}.yaml", tmpd) for m in ("hover", "slope60")}
        for m, s in flights.items():
            truth = s.get("sitl_truth") or {}
            perf = truth.get("perf") or {}
            steps = max(1, perf.get("steps", 0))
            rtf = s["sim_time_s"] / s["command_wall_s"]
            fig[m] = {"outcome": s["outcome"], "sitl_verdict": truth.get("verdict"), "sim_s": s["sim_time_s"],
                      "command_wall_s": s["command_wall_s"], "real_time_factor": rtf,
                      "sitl_perf": perf, "tick_ms": {k: s["realtime"].get(k) for k in ("tick_p50_ms", "tick_p99_ms",
                                                                                        "tick_max_ms")}}
            rows.append((f"lockstep {m}, whole mission ({s['sim_time_s']:.0f} s simulated, "
                         f"{truth.get('verdict')})", f"{rtf:.1f}x real time", f"{rtf / floor_rtf:.2f} of floor"))
            if perf:
                busy = perf["loop_wall_s"] - perf["handshake_s"]
                rows.append((f"  SITL per 1 ms step in flight: physics / autopilot / whole loop",
                             f"{1e6 * perf['physics_s'] / steps:.0f} / {1e6 * perf['autopilot_s'] / steps:.0f} / "
                             f"{1e6 * busy / steps:.0f} us", f"{busy / steps / fdm_s:.1f}x"))
        rt = flights["slope60"]["realtime"]
        ph = rt["phases"]
        flare_max = max(ph.get(p, {}).get("tick_max_ms") or math.nan for p in ("APPROACH", "FLARE"))
        flare_p99 = max(ph.get(p, {}).get("tick_p99_ms") or 0.0 for p in ("APPROACH", "FLARE"))
        hov = ph.get("HOVER", {})
        tmax = flights["slope60"]["tick_wall_ms"]["max"]
        rows.append(("ground-station tick, slope60, all ticks: p50 / p99 / max",
                     f"{rt['tick_p50_ms']:.2f} / {rt['tick_p99_ms']:.2f} / {tmax:.2f} ms", ""))
        rows.append(("  ... APPROACH and FLARE (flare planner): p99 / max", f"{flare_p99:.2f} / {flare_max:.2f} ms", ""))
        rows.append(("  ... HOVER (no planner): p50 / p99 / max",
                     f"{hov.get('tick_p50_ms', math.nan):.2f} / {hov.get('tick_p99_ms', math.nan):.2f} / "
                     f"{hov.get('tick_max_ms') or math.nan:.2f} ms", ""))
        rep = campaign(runs, tmpd)
        fig["campaign"] = {"runs": runs, "runs_per_min": rep["runs_per_min"], "wall_s": rep["wall_time_s"]}
        per_min = rep["runs_per_min"]
        rows.append((f"campaign, slope60 lab, {runs} runs, 2 workers", f"{per_min:.1f} landings/min",
                     f"100 in {100 / per_min:.1f} min"))

    w = max(len(r[0]) for r in rows)
    v = max(len(r[1]) for r in rows)
    print(f"| {'figure':<{w}} | {'value':<{v}} | ratio |\n|{'-' * (w + 2)}|{'-' * (v + 2)}|---|")
    for name, val, ratio in rows:
        print(f"| {name:<{w}} | {val:<{v}} | {ratio} |")
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
