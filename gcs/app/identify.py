"""``gcs identify``: fit a vehicle file's constants to logged identification flights.

Reads each log's ``ticks.csv`` (gcs/io/recorder.py) and its EXCITE phase (missions/identify.yaml,
gcs/control/excitation.py), fits the collective map and heave damping and the quadratic drags
(gcs/estimation/identify.py) and the attitude response (gcs/control/response_fit.py), and
writes a vehicle file: the base file's text with the fitted keys' values replaced and each
marked with its standard error, every other key as the base has it, plus a sidecar JSON
(``VEHICLE.identify.json``) with the fits, their standard errors, residuals and delays.
docs/control.md, "Identification: gcs identify".
"""
from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np

from contract.schema import parse_yaml
from gcs.app.config import flare_model
from gcs.control.response_fit import fit_response, rms as response_rms, segment as response_segment
from gcs.estimation.identify import Record, fit_drag, fit_heave, resample, smooth
from gcs.mission.vehiclefile import load_vehicle

PHASE = "EXCITE"
ATTITUDE_STEPS = ("excite: pitch doublet", "excite: pitch doublet: hold")
WINDOW_S = 0.4        # the attitude fit's prediction windows, as tools/identify_attitude.py
# The attitude response is written only when its fit reaches no bound of its search and
# predicts the pitch over the windows to this rms: the level the approach-and-flare
# identification reached (2.1 deg, vehicles/eolo-pro.yaml) with a margin. On the EXCITE phase
# the planner's model does not reach it (5.8 to 10 deg, docs/control.md): the base is kept.
ATTITUDE_RMS_MAX_DEG = 3.0


class IdentifyError(ValueError):
    pass


def read_ticks(log_dir: Path) -> list[dict]:
    p = Path(log_dir) / "ticks.csv"
    if not p.exists():
        raise IdentifyError(f"{log_dir}: no ticks.csv (a `gcs run --log-dir` directory)")
    with p.open() as f:
        rows = list(csv.DictReader(f))
    rows = [r for r in rows if r["phase"] == PHASE and r["x_m"]]
    if len(rows) < 500:
        raise IdentifyError(f"{log_dir}: {len(rows)} ticks of {PHASE}; fly an identification mission "
                            "(missions/identify.yaml) to completion")
    return rows


def with_steps(rows: list[dict]) -> list[dict]:
    """Each row with ``step``: the excitation step it belongs to (from the ``excite: ...`` events)."""
    step = ""
    out = []
    for r in rows:
        for e in (r.get("event") or "").split(";"):
            if e.strip().startswith("excite: "):
                step = e.strip()
        out.append({**r, "step": step})
    return out


def pose_times(rows: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """(times, row indices) of the distinct mocap poses in ``rows``: each pose at its capture
    time (``mocap_t_s``, the source's clock) moved onto the ground station's clock by the median
    of (tick - capture) over the rows that first carry it, the first row of each. A pose is
    logged on the tick after it arrives, so the ticks' own times put it up to a tick (10 ms in
    the lab: 2 cm at 2 m/s) away from where it was measured, a jitter the second derivative
    turns into accelerations of 0.1 m/s^2 at speed. Logs without the column (before it was
    logged): the ticks' times, every row."""
    t = np.array([float(r["t_s"]) for r in rows])
    if not rows or not rows[0].get("mocap_t_s"):
        return t, np.arange(len(rows))
    tc = np.array([float(r["mocap_t_s"]) if r.get("mocap_t_s") else math.nan for r in rows])
    first = np.flatnonzero(np.isfinite(tc) & np.concatenate([[True], tc[1:] != tc[:-1]]))
    first = first[np.concatenate([[True], np.diff(tc[first]) > 0])]     # increasing only
    offset = float(np.median(t[first] - tc[first]))
    return tc[first] + offset, first


def record(rows_per_log: list[list[dict]], dt_s: float = 0.01) -> Record:
    """The logs' EXCITE ticks, resampled on a uniform grid, one segment per contiguous stretch:
    the poses from their capture times (``pose_times``), the collective from the ticks'."""
    parts, seg0 = [], 0
    for rows in rows_per_log:
        f = lambda k, i=slice(None): np.array([float(r[k]) for r in rows])[i]  # noqa: E731
        tp, i = pose_times(rows)
        cols, seg = resample(tp, {"t": tp, "pos": np.column_stack([f("x_m", i), f("y_m", i), f("z_m", i)]),
                                  "eul": np.column_stack([f("roll_rad", i), f("pitch_rad", i), f("yaw_rad", i)])},
                             dt_s)
        cols["coll"] = np.interp(cols["t"], f("t_s"), f("collective"))
        parts.append((cols, seg + seg0))
        seg0 += int(seg.max()) + 1 if len(seg) else 0
    return Record(dt_s, np.concatenate([c["pos"] for c, _ in parts]), np.concatenate([c["eul"] for c, _ in parts]),
                  np.concatenate([c["coll"] for c, _ in parts]), np.concatenate([s for _, s in parts]))


def default_base(log_dir: Path) -> Path:
    """The vehicle file the logged mission named. The log keeps the mission's text, not its
    path: the ``vehicle`` key is resolved as from a mission in ``missions/`` (the shipped
    layout), then from the log directory."""
    text = (Path(log_dir) / "mission.yaml").read_text()
    name = parse_yaml(text, str(Path(log_dir) / "mission.yaml"))["vehicle"]
    for d in (Path("missions"), Path(log_dir)):
        if (d / name).exists():
            return d / name
    raise IdentifyError(f"{log_dir}: the mission's vehicle file {name} is not found from missions/; give --base")


def identify(log_dirs: list[Path], base: Path, mass_kg: float | None = None) -> dict:
    """The fits as a JSON-ready mapping: ``fitted`` (vehicle-file key -> value, se), the fits'
    residuals and delays, and what was not identified."""
    v = load_vehicle(base)
    m = v.mass_kg if mass_kg is None else mass_kg
    rows = [with_steps(read_ticks(d)) for d in log_dirs]
    rec = record(rows)
    sm = smooth(rec)
    h = fit_heave(rec, m, sm)
    du, dv = fit_drag(rec, m, 0, sm), fit_drag(rec, m, 1, sm)
    m0 = flare_model(v, 0.05)
    segs = [s for s in (response_segment([r for r in rr if r["step"] in ATTITUDE_STEPS], (PHASE,)) for rr in rows)
            if s is not None]
    window = int(round(WINDOW_S / m0.dt_s))
    att = fit_response(segs, m0, window, fit_ff=True) if segs else None
    fitted = {
        "collective.thrust_per_unit_n": h.k_coll_n.as_dict(),
        "collective.zero_thrust": h.zero_thrust.as_dict(),
        "drag.heave_damping_n_s_m": h.k_zdot_n_s_m.as_dict(),
        "drag.u_n_s2_m2": du.k.as_dict(),
        "drag.v_n_s2_m2": dv.k.as_dict(),
    }
    at_bound = att is not None and (att.gain_per_s >= 59.9 or att.gain_per_s <= 1.01 or att.rate_lag_s <= 0.0051
                                    or att.rate_lag_s >= 0.499 or att.pitch_rate_max_rad_s >= 19.9
                                    or att.rate_ff_gain <= 0.001 or att.rate_ff_gain >= 2.999)
    good = att is not None and not at_bound and math.degrees(att.rms_rad) <= ATTITUDE_RMS_MAX_DEG
    if good:
        fitted |= {"attitude_response.gain_per_s": {"value": att.gain_per_s, "se": att.se[0]},
                   "attitude_response.rate_lag_s": {"value": att.rate_lag_s, "se": att.se[1]},
                   "attitude_response.pitch_rate_max_rad_s": {"value": att.pitch_rate_max_rad_s, "se": att.se[2]},
                   "attitude_response.rate_ff_gain": {"value": att.rate_ff_gain, "se": att.se[3]},
                   "attitude_response.delay_s": {"value": att.delay_s, "se": 0.5 * m0.dt_s}}
    return {
        "logs": [str(d) for d in log_dirs], "base": str(base),
        "mass_kg": {"value": m, "source": "vehicle file (not identifiable: weigh it)" if mass_kg is None
                    else "--mass-kg (weighed)"},
        "fitted": fitted,
        "heave": {"delay_s": h.delay_s, "rms_m_s2": h.rms_m_s2, "samples": h.samples},
        "drag_u": {"rms_m_s2": du.rms_m_s2, "samples": du.samples, "speed_max_m_s": du.speed_max_m_s,
                   "bias_n": du.bias_n, "thrust_coeff_kg": du.thrust_coeff_kg},
        "drag_v": {"rms_m_s2": dv.rms_m_s2, "samples": dv.samples, "speed_max_m_s": dv.speed_max_m_s,
                   "bias_n": dv.bias_n, "thrust_coeff_kg": dv.thrust_coeff_kg},
        "attitude": None if att is None else {
            "written": good, "at_bound": at_bound, "rms_max_deg": ATTITUDE_RMS_MAX_DEG,
            "fit": {"gain_per_s": att.gain_per_s, "rate_lag_s": att.rate_lag_s,
                    "pitch_rate_max_rad_s": att.pitch_rate_max_rad_s, "rate_ff_gain": att.rate_ff_gain,
                    "delay_s": att.delay_s, "se": att.se},
            "rms_deg": math.degrees(att.rms_rad), "windows": att.windows, "window_s": WINDOW_S,
            "base_rms_deg": math.degrees(response_rms(segs, m0, window))},
        "not_identified": ([] if good else
                           ["attitude_response (the fit reached a bound of its search or predicts the pitch worse "
                            f"than {ATTITUDE_RMS_MAX_DEG} deg rms: the base file's kept)"]) + ["name", "skid_depth_m", "tail_length_m", "rotor.*", "attitude_response.thrust_delay_s",
                           "attitude_response.drag_per_s", "autopilot_*"] + ([] if mass_kg else ["mass_kg"]),
    }


LIMITS = {"collective.zero_thrust": (0.0, 0.9), "drag.u_n_s2_m2": (0.0, 10.0), "drag.v_n_s2_m2": (0.0, 10.0),
          "drag.heave_damping_n_s_m": (0.0, 100.0)}


def vehicle_text(base_text: str, result: dict) -> str:
    """The base vehicle file's text with each fitted key's value replaced (clipped to the
    schema's range) and its comment saying so; every other line as it was."""
    values = {k: f["value"] for k, f in result["fitted"].items()}
    comments = {k: f"identified: {f['value']:.4g} +- {f['se']:.2g} (gcs identify, {len(result['logs'])} log(s))"
                for k, f in result["fitted"].items()}
    if result["mass_kg"]["source"].startswith("--mass-kg"):
        values["mass_kg"], comments["mass_kg"] = result["mass_kg"]["value"], "weighed (gcs identify --mass-kg)"
    for k, (lo, hi) in LIMITS.items():
        if k in values:
            values[k] = min(hi, max(lo, values[k]))
    out, section, done = [], "", set()
    for line in base_text.splitlines():
        mo = re.match(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*):(\s*)([^#\n]*?)(\s*#.*)?$", line)
        if mo:
            indent, key, _, value, _ = mo.groups()
            if not indent:
                section = key
            full = key if not indent else f"{section}.{key}"
            if full in values and value:
                line = f"{indent}{key}: {values[full]:.4g}".ljust(32) + f"# {comments[full]}"
                done.add(full)
        out.append(line)
    missing = sorted(set(values) - done)
    if missing:
        raise IdentifyError(f"the base vehicle file has no line for {', '.join(missing)}")
    head = (f"# Written by gcs identify from {', '.join(result['logs'])} on the base {result['base']}.\n"
            "# Keys marked 'identified' were fitted (standard errors and residuals in the .identify.json\n"
            "# beside this file); every other key is the base file's.\n")
    return head + "\n".join(out) + "\n"


def write(result: dict, base: Path, out: Path) -> Path:
    out = Path(out)
    out.write_text(vehicle_text(Path(base).read_text(), result))
    load_vehicle(out)                        # the file written must load as a vehicle file
    side = out.with_suffix(".identify.json")
    side.write_text(json.dumps(result, indent=2) + "\n")
    return side
