"""Real time under load (issue 11, "Done when": 10 consecutive slope60 flights in real time while
two CPU-bound processes run: all safe, at least 9 bonded).

Each flight is ``gcs run`` free-running (no lockstep) with its embedded SITL, on the truer
default helicopter (the mission's own world: the flare lands it since issue 11's third
session; before, these flights used the idealised worlds/ideal.yaml), each with its own
seed, while two ``python -c "while True: pass"`` processes compete for the machine's cores.
It is a real-time test (``-m realtime``: the serial pass, alone on the machine) and long:
``GCS_RT_LOAD_FLIGHTS`` flights (default 10, about 40 s each). The table it prints (``-s`` or
``-rP``) is the one in docs/performance.md, "Real time under load"; ``GCS_RT_LOAD_ARGS`` adds
``gcs run`` arguments (``--normal-priority`` measures the loop without its raised priority).

As in tests/test_integration.py's real-time flights, a free-running SITL that the machine stalls
freezes its simulated vehicle while the ground station's clock runs on: a pose gap no real vehicle
causes. A flight during which the SITL fell more than half the mocap timeout behind real time
(its ``realtime_lag_max_s``), or so starved before arming that the preflight refused its mocap
or telemetry rate (exit 2, nothing armed), is reported but is not a verdict on the ground
station; the test counts the others, and skips (saying so) if fewer than half are left.
"""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from gcs.app.config import build_config
from gcs.mission.missionfile import load_mission
from procs import MISSIONS, run_gcs

# `load`, not `realtime`: ten real-time flights beside two CPU hogs take minutes and need the
# machine to itself; run them with `pytest -m load tests/test_realtime_load.py -rsP`.
pytestmark = [pytest.mark.integration, pytest.mark.load]

FLIGHTS = int(os.environ.get("GCS_RT_LOAD_FLIGHTS", "10"))
EXTRA = os.environ.get("GCS_RT_LOAD_ARGS", "").split()
HOGS = 2
SAFE = {"landed", "bonded", "aborted"}


def _row(k: int, code: int, s: dict | None) -> dict:
    if s is None:
        return {"seed": k, "code": code, "outcome": None}
    rt, truth = s["realtime"], s.get("sitl_truth") or {}
    flare = rt["phases"].get("FLARE") or {}
    return {"seed": k, "code": code, "outcome": s["outcome"], "reason": s["abort_reason"],
            "truth": truth.get("verdict"), "rate_hz": rt["setpoint_rate_hz"],
            "flare_rate_hz": flare.get("setpoint_rate_hz"), "misses": rt["deadline_misses"],
            "flare_misses": flare.get("deadline_misses"), "bursts": rt["miss_bursts"],
            "worst_gap_ms": rt["worst_gap_ms"], "p50_ms": rt["tick_p50_ms"], "p99_ms": rt["tick_p99_ms"],
            "flare_p99_ms": flare.get("tick_p99_ms"), "sitl_lag_s": truth.get("realtime_lag_max_s")}


def _table(rows: list[dict]) -> str:
    cols = ["seed", "code", "outcome", "truth", "sitl_stalled", "rate_hz", "flare_rate_hz", "misses", "flare_misses", "bursts",
            "worst_gap_ms", "p50_ms", "p99_ms", "flare_p99_ms", "sitl_lag_s"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join("" if r.get(c) is None else str(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def test_slope60_in_real_time_with_two_cpu_hogs(tmp_path):
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL)
            for _ in range(HOGS)]
    rows, logs = [], {}
    try:
        for k in range(FLIGHTS):
            d = tmp_path / f"run{k}"
            d.mkdir()
            code, s, log = run_gcs(d, MISSIONS / "slope60.yaml", "--seed", str(k), "--max-sim-time", "90",
                                   *EXTRA, timeout=300.0)
            rows.append(_row(k, code, s))
            logs[k] = log
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    timeout_s = build_config(load_mission(MISSIONS / "slope60.yaml")).mocap_timeout_s
    for r in rows:
        # stalled in flight, or starved before it: the preflight refused a mocap or telemetry
        # rate the SITL could not keep up (exit 2, nothing armed)
        r["sitl_stalled"] = ((r.get("sitl_lag_s") is not None and r["sitl_lag_s"] >= 0.5 * timeout_s)
                             or (r.get("reason") == "preflight" and r["code"] == 2))
    print(f"\nslope60, real time, the default world, {HOGS} CPU hogs, {FLIGHTS} flights {' '.join(EXTRA)}\n"
          + _table(rows))
    judged = [r for r in rows if not r["sitl_stalled"]]
    if len(judged) < FLIGHTS / 2:
        pytest.skip(f"machine too busy for real time: the SITL stalled past half the mocap timeout in "
                    f"{FLIGHTS - len(judged)} of {FLIGHTS} flights\n{_table(rows)}")
    for r in rows:
        k = r["seed"]
        assert r["outcome"] is not None, f"seed {k} left no summary:\n{logs[k]}"
        # measured and reported, and consistent: every burst holds at least one miss
        assert r["rate_hz"] is not None and r["rate_hz"] > 0 and r["misses"] >= r["bursts"], r
        assert "real time: setpoints" in logs[k]
        if r["misses"]:
            assert "real time: deadline missed" in logs[k], r        # never silent
        if not r["sitl_stalled"]:
            assert r["code"] == 0 and r["outcome"] in SAFE and r["truth"] != "crashed", f"{r}\n{logs[k]}"
    bonded = sum(r["outcome"] == "bonded" for r in judged)
    assert bonded >= len(judged) - max(1, len(judged) // 10), _table(rows)
