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

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gcs.control.response_fit import fit_response, rate_rms, rms, segment as response_segment  # noqa: E402
from gcs.app.config import flare_model  # noqa: E402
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


def fit(segs, m0, window, stride, delays_s, tail=None, rate_weight_s=0.0):
    r = fit_response(segs, m0, window, stride, delays_s, fit_ff=True, tail=tail, rate_weight_s=rate_weight_s)
    return r.rms_rad, r.delay_s, (r.gain_per_s, r.rate_lag_s, r.pitch_rate_max_rad_s, r.rate_ff_gain)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ticks", nargs="+", type=Path)
    ap.add_argument("--vehicle", type=Path, default=Path("vehicles/eolo-pro.yaml"))
    ap.add_argument("--window", type=float, default=0.4, help="prediction window, s")
    ap.add_argument("--tail", type=float, default=None,
                    help="fit only the windows starting in the last TAIL seconds before contact (the flare's end)")
    ap.add_argument("--stride", type=int, default=5, help="ticks between window starts")
    ap.add_argument("--rate-weight", type=float, default=0.0,
                    help="fit the pitch rate too: its error times this weight (s) joins the pitch's")
    ap.add_argument("--per-log", action="store_true", help="fit each log on its own as well")
    a = ap.parse_args(argv)
    v = load_vehicle(a.vehicle)
    m0 = flare_model(v, 0.05)
    segs = [s for s in (segment(p) for p in a.ticks) if s is not None]
    if not segs:
        print("no usable log (an approach and flare before contact)", file=sys.stderr)
        return 2
    window, stride = int(round(a.window / m0.dt_s)), a.stride
    tail = None if a.tail is None else int(round(a.tail / m0.dt_s))
    delays = [i * m0.dt_s for i in range(0, 16)]
    base, base_q = rms(segs, m0, window, stride, tail), rate_rms(segs, m0, window, stride, tail)
    _, d, x = fit(segs, m0, window, stride, delays, tail, a.rate_weight)
    fitted = replace(m0, attitude_gain_per_s=x[0], rate_lag_s=x[1], pitch_rate_max_rad_s=x[2], rate_ff_gain=x[3],
                     delay_s=d)
    where = "" if tail is None else f", starting in the last {a.tail:.2f} s before contact"
    print(f"{len(segs)} logs; vehicle file's model: pitch rms {math.degrees(base):.2f} deg, pitch rate rms "
          f"{base_q:.2f} rad/s over {a.window:.2f} s windows{where}")
    print(f"fit: gain_per_s {x[0]:.2f}, rate_lag_s {x[1]:.3f}, pitch_rate_max_rad_s {x[2]:.2f}, rate_ff_gain {x[3]:.2f}, "
          f"delay_s {d:.3f}: pitch rms {math.degrees(rms(segs, fitted, window, stride, tail)):.2f} deg, pitch rate rms "
          f"{rate_rms(segs, fitted, window, stride, tail):.2f} rad/s")
    if a.per_log:
        for p, s in zip(a.ticks, segs):
            r1, d1, x1 = fit([s], m0, window, stride, delays, tail)
            print(f"  {p}: gain {x1[0]:.2f} lag {x1[1]:.3f} rate_max {x1[2]:.2f} ff {x1[3]:.2f} delay {d1:.3f} "
                  f"rms {math.degrees(r1):.2f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
