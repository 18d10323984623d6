"""Identify a vehicle's pitch response from flight logs: the vehicle file's ``attitude_response``.

A lab finds these numbers the way this tool does: fly, log the attitude targets sent and the
attitude mocap saw, and fit the flare planner's own pitch model (gcs/control/flare.py,
``pitch_path``: the vehicle's shaping, an onboard P loop with the target rate fed forward, a
rate limit, a first-order rate lag and a transport delay) to the record. Each log is a
``ticks.csv`` of ``gcs run --log-dir``; the fit uses the approach and flare up to the first pad
contact (from the SITL's event log when there is one, else the end of FLARE), in windows of
``--window`` seconds started from the measured pitch and pitch rate, as the planner starts its
predictions. Delay is fitted on a grid of whole control ticks, the rest by least squares.

    python tools/identify_attitude.py logs/*/ticks.csv --vehicle vehicles/eolo-pro.yaml
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gcs.control.flare import FlareModel, _pitch_step, delay_steps  # noqa: E402
from gcs.app.config import planner_shaping  # noqa: E402
from gcs.mission.vehiclefile import load_vehicle  # noqa: E402


def segment(ticks: Path) -> dict[str, np.ndarray] | None:
    """The approach and flare ticks up to the first pad contact, as arrays."""
    rows = list(csv.DictReader(ticks.open()))
    t_contact = math.inf
    events = ticks.parent / "sitl_events.jsonl"
    if events.exists():
        for line in events.open():
            e = json.loads(line)
            if e["kind"] == "pad_contact":
                t_contact = float(e["t_s"])
                break
    keep = [r for r in rows if r["phase"] in ("APPROACH", "FLARE") and r["pitch_rad"] and float(r["t_s"]) < t_contact]
    if len(keep) < 50:
        return None
    return {k: np.array([float(r[k]) for r in keep]) for k in ("t_s", "pitch_rad", "q_rad_s", "pitch_cmd_rad")}


def residuals(seg: dict[str, np.ndarray], m: FlareModel, window: int, stride: int) -> np.ndarray:
    th, q, cmd = seg["pitch_rad"], seg["q_rad_s"], seg["pitch_cmd_rad"]
    n = len(th)
    out = []
    for i0 in range(20, n - window, stride):
        hist = list(cmd[max(0, i0 - 20):i0])
        path = _replay(th[i0], q[i0], hist, cmd[i0:i0 + window], m)
        out.append(np.asarray(path) - th[i0 + 1:i0 + 1 + window])
    return np.concatenate(out) if out else np.zeros(0)


def _replay(th0: float, q0: float, hist: list[float], cmds: np.ndarray, m: FlareModel) -> list[float]:
    """The model's pitch after each recorded command (the vehicle acts on each ``m.delay_s``
    late), started from the measured pitch and rate, its shaped target on the body."""
    n = delay_steps(m)
    queue = ([hist[0] if hist else th0] * n + list(hist))[-n:] if n else []
    aq = 1.0 - math.exp(-m.dt_s / m.rate_lag_s)
    th, q, tt, wt, out = th0, q0, th0, q0, []
    for c in cmds:
        queue.append(float(c))
        th, q, tt, wt = _pitch_step(th, q, tt, wt, queue.pop(0), m, aq)
        out.append(th)
    return out


def fit(segs: list[dict], m0: FlareModel, window: int, stride: int, delays_s: list[float]):
    best = None
    for d in delays_s:
        def f(x, d=d):
            m = replace(m0, attitude_gain_per_s=x[0], rate_lag_s=x[1], pitch_rate_max_rad_s=x[2], delay_s=d)
            return np.concatenate([residuals(s, m, window, stride) for s in segs])
        r = least_squares(f, [m0.attitude_gain_per_s, m0.rate_lag_s, m0.pitch_rate_max_rad_s],
                          bounds=([1.0, 0.005, 1.0], [60.0, 0.5, 20.0]), x_scale=[5.0, 0.02, 1.0])
        rms = float(np.sqrt(np.mean(r.fun ** 2)))
        if best is None or rms < best[0]:
            best = (rms, d, r.x)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ticks", nargs="+", type=Path)
    ap.add_argument("--vehicle", type=Path, default=Path("vehicles/eolo-pro.yaml"))
    ap.add_argument("--window", type=float, default=0.4, help="prediction window, s")
    ap.add_argument("--per-log", action="store_true", help="fit each log on its own as well")
    a = ap.parse_args(argv)
    v = load_vehicle(a.vehicle)
    m0 = FlareModel(v.mass_kg, v.thrust_max_n, 0.05, v.attitude_gain_per_s, v.rate_lag_s, v.pitch_rate_max_rad_s,
                    v.drag_per_s, shaping=planner_shaping(v.autopilot_params))
    segs = [s for s in (segment(p) for p in a.ticks) if s is not None]
    if not segs:
        print("no usable log (an approach and flare before contact)", file=sys.stderr)
        return 2
    window, stride = int(round(a.window / m0.dt_s)), 5
    delays = [i * m0.dt_s for i in range(0, 13)]
    base = float(np.sqrt(np.mean(np.concatenate([residuals(s, m0, window, stride) for s in segs]) ** 2)))
    rms, d, x = fit(segs, m0, window, stride, delays)
    print(f"{len(segs)} logs; vehicle file's model: pitch rms {math.degrees(base):.2f} deg over {a.window:.2f} s windows")
    print(f"fit: gain_per_s {x[0]:.2f}, rate_lag_s {x[1]:.3f}, pitch_rate_max_rad_s {x[2]:.2f}, delay_s {d:.3f}: "
          f"pitch rms {math.degrees(rms):.2f} deg")
    if a.per_log:
        for p, s in zip(a.ticks, segs):
            r1, d1, x1 = fit([s], m0, window, stride, delays)
            print(f"  {p}: gain {x1[0]:.2f} lag {x1[1]:.3f} rate_max {x1[2]:.2f} delay {d1:.3f} rms {math.degrees(r1):.2f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
