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
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gcs.control.flare import FlareModel  # noqa: E402
from gcs.control.response_fit import fit_response, rms, segment as response_segment  # noqa: E402
from gcs.app.config import planner_shaping  # noqa: E402
from gcs.mission.vehiclefile import load_vehicle  # noqa: E402


def segment(ticks: Path) -> dict[str, np.ndarray] | None:
    """The approach and flare ticks up to the first pad contact, as arrays."""
    t_contact = math.inf
    events = ticks.parent / "sitl_events.jsonl"
    if events.exists():
        for line in events.open():
            e = json.loads(line)
            if e["kind"] == "pad_contact":
                t_contact = float(e["t_s"])
                break
    return response_segment(list(csv.DictReader(ticks.open())), ("APPROACH", "FLARE"), t_contact)


def fit(segs, m0, window, stride, delays_s):
    r = fit_response(segs, m0, window, stride, delays_s)
    return r.rms_rad, r.delay_s, (r.gain_per_s, r.rate_lag_s, r.pitch_rate_max_rad_s)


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
    base = rms(segs, m0, window, stride)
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
