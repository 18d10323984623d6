"""Run every injected fault of docs/reliability.md over several seeds and print the table.

    python tools/reliability_sweep.py --seeds 0 1 2 > /tmp/table.md

Each run is a real `gcs run --lockstep` with the embedded SITL (two processes, MAVLink over
loopback UDP). Prints one markdown row per fault: runs, outcomes, SITL verdicts, crashes,
corridor violations and the worst corridor margin.
"""
from __future__ import annotations

import argparse
import collections
import concurrent.futures
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
FAULTS = [
    ("none", None),
    ("mocap dropout 1 s, hover", "mocap_dropout@liftoff+5.1s:1s"),
    ("mocap dropout 1 s, approach 1.5 m from the pad", "mocap_dropout@liftoff+7.9s:1s"),
    ("mocap frozen 0.5 s (repeated timestamps), approach", "mocap_freeze@liftoff+7.8s:0.5s"),
    ("mocap outlier 1.5 m, approach", "mocap_jump@liftoff+7.6s"),
    ("link loss 1 s, hover", "link_loss@liftoff+5.1s:1s"),
    ("link loss 5 s, hover", "link_loss@liftoff+5.1s:5s"),
    ("link loss 1 s, last second of the approach", "link_loss@liftoff+7.7s:1s"),
    ("battery below reserve, hover", "battery_low@liftoff+6.6s"),
    ("battery below reserve, approach", "battery_low@liftoff+7.4s"),
    ("gust 0.43 g, 1 s, approach", "gust@liftoff+7.3s:1s"),
    ("gust 0.43 g, 2 s, hover (narrow end)", "gust@liftoff+5.1s:2s"),
    ("pad not seen by mocap", "pad_hidden@0s"),
]


def run(fault: str | None, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "gcs", "run", "--mission", str(ROOT / "missions" / "slope60.yaml"),
               "--lockstep", "--no-dashboard", "--quiet", "--seed", str(seed), "--summary-json", f"{d}/s.json",
               "--log-dir", f"{d}/log"]
        if fault:
            cmd += ["--inject", fault]
        code = subprocess.run(cmd, cwd=ROOT, capture_output=True, timeout=600).returncode
        s = json.loads(Path(f"{d}/s.json").read_text())
        s["exit"] = code
        return s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args()
    from gcs.control.corridor import Corridor
    from gcs.mission.missionfile import load_mission
    c = load_mission(ROOT / "missions" / "slope60.yaml").section("corridor")
    corridor = Corridor(c["x_min_m"], c["x_max_m"], c["half_width_start_m"], c["half_width_end_m"], c["ceiling_m"])
    print("| fault (slope60) | runs | ground station outcome (reason) | SITL verdict | crashes | corridor violated "
          "(seen by the GCS) | worst margin seen (m) | final position margin, truth (m) |")
    print("|---|---|---|---|---|---|---|---|")
    # two flights at a time: each is two processes taking turns (lockstep), so two fill two cores
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        flights = {(f, seed): pool.submit(run, f, seed) for _, f in FAULTS for seed in args.seeds}
    for label, fault in FAULTS:
        outs, verdicts = collections.Counter(), collections.Counter()
        crashes = violated = 0
        worst = float("inf")
        final = float("inf")
        for seed in args.seeds:
            s = flights[(fault, seed)].result()
            final = min(final, corridor.margin_m(s["sitl_truth"]["final_pos_ned_m"]))
            outs[f"{s['outcome']} ({s['abort_reason']})"] += 1
            verdicts[s["sitl_truth"]["verdict"]] += 1
            crashes += s["sitl_truth"]["verdict"] == "crashed"
            violated += bool(s["corridor"]["violated"])
            if s["corridor"]["min_margin_m"] is not None:
                worst = min(worst, s["corridor"]["min_margin_m"])
        fmt = lambda c: ", ".join(f"{k} ×{v}" for k, v in c.most_common())  # noqa: E731
        print(f"| {label} (`{fault or '-'}`) | {len(args.seeds)} | {fmt(outs)} | {fmt(verdicts)} | {crashes} | "
              f"{violated} | {'-' if worst == float('inf') else f'{worst:+.2f}'} | {final:+.2f} |", flush=True)


if __name__ == "__main__":
    main()
