"""Mission files: YAML in, a validated, immutable ``Mission`` out.

Every key, its unit and its default are listed in ``SCHEMA`` below and documented in
docs/missions.md. A bad file raises :class:`MissionError` naming the file, the key and the
reason; nothing downstream (no process, no arming) starts before a mission has loaded.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml


class MissionError(ValueError):
    def __init__(self, file: str, key: str, reason: str):
        self.file, self.key, self.reason = file, key, reason
        super().__init__(f"{file}: {key}: {reason}")


@dataclass(frozen=True, slots=True)
class F:
    """One schema field: kind is 'float', 'int', 'str', 'bool', 'vec3' or a tuple of allowed strings."""
    kind: Any
    default: Any = ...
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    doc: str = ""

    @property
    def required(self) -> bool:
        return self.default is ...


SCHEMA: dict[str, Any] = {
    "name": F("str", doc="mission name, used in logs and the summary"),
    "start_ned_m": F("vec3", [0.0, 0.0, 0.0], unit="m", doc="take-off point; z = 0 starts on the ground (negative: in the air)"),
    "vehicle": {
        "mass_kg": F("float", 1.3, 0.1, 20.0, "kg", "mass used by the dynamic inversion"),
        "collective_zero_thrust": F("float", 0.2, 0.0, 0.9, "", "collective (0..1) giving zero thrust"),
        "thrust_per_collective_n": F("float", 35.06, 1.0, 1000.0, "N", "k_coll: thrust per unit collective above zero thrust"),
        "drag_u_n_s2_m2": F("float", 0.012, 0.0, 10.0, "N s^2/m^2", "k_du: forward drag |u|u coefficient"),
        "drag_v_n_s2_m2": F("float", 0.036, 0.0, 10.0, "N s^2/m^2", "k_dv: lateral drag |v|v coefficient"),
        "heave_damping_n_s_m": F("float", 0.78, 0.0, 100.0, "N s/m", "k_zdot: vertical damping"),
    },
    "hover": {
        "position_ned_m": F("vec3", unit="m", doc="hover point, NED; z negative is up"),
        "yaw_deg": F("float", 0.0, -180.0, 180.0, "deg", "heading while hovering"),
        "hold_s": F("float", 5.0, 0.0, 600.0, "s", "time to hold the hover point before the next phase"),
        "tolerance_m": F("float", 0.15, 0.01, 2.0, "m", "distance that counts as arrived"),
    },
    "pad": {
        "center_ned_m": F("vec3", unit="m", doc="nominal pad centre, NED (mocap measures the real one)"),
        "pitch_deg": F("float", lo=0.0, hi=90.0, unit="deg", doc="pad pitch, facing the approach"),
        "size_m": F("float", 1.2, 0.3, 5.0, "m", "side of the square plate"),
    },
    "corridor": {
        "x_min_m": F("float", -1.0, -100.0, 100.0, "m", "corridor start (north)"),
        "x_max_m": F("float", 5.0, -100.0, 100.0, "m", "corridor end (north)"),
        "half_width_start_m": F("float", 0.5, 0.05, 50.0, "m", "half width at x_min (paper: 1 m wide)"),
        "half_width_end_m": F("float", 1.5, 0.05, 50.0, "m", "half width at x_max (paper: > 3 m wide)"),
        "ceiling_m": F("float", 3.0, 0.5, 100.0, "m", "maximum altitude above the ground"),
    },
    "approach": {
        "speed_m_s": F("float", 1.5, 0.1, 5.0, "m/s", "forward speed during the approach"),
        "x_switch_m": F("float", None, -100.0, 100.0, "m", "fixed flare switch (open loop); omit for the online switch"),
        "glide_deg": F("float", None, 0.0, 80.0, "deg", "approach path angle below the horizon; default min(90 - pad pitch, 45)"),
    },
    "flare": {
        "mode": F(("closed_loop", "open_loop"), "closed_loop", doc="closed_loop uses the measured pad pose online"),
        "pitch_time_constant_s": F("float", 0.12, 0.02, 2.0, "s", "first-order low-pass on the pitch step"),
        "max_duration_s": F("float", 1.5, 0.2, 10.0, "s", "flare time after which the abort runs anyway"),
    },
    "abort": {
        "recover_position_ned_m": F("vec3", None, unit="m", doc="recovery hover point (default: the hover point)"),
    },
    "gains": {
        "lambda_p": F("float", 1.2, 0.01, 20.0, "1/s", "position loop bandwidth (x, y)"),
        "lambda_z": F("float", 1.5, 0.01, 20.0, "1/s", "position loop bandwidth (z)"),
        "v_max_m_s": F("float", 1.0, 0.05, 10.0, "m/s", "horizontal speed saturation"),
        "vz_max_m_s": F("float", 0.8, 0.05, 10.0, "m/s", "vertical speed saturation"),
        "lambda_u": F("float", 2.5, 0.01, 50.0, "1/s", "forward velocity loop"),
        "lambda_v": F("float", 2.5, 0.01, 50.0, "1/s", "lateral velocity loop"),
        "ki_u": F("float", 0.6, 0.0, 50.0, "1/s", "forward velocity integrator"),
        "ki_v": F("float", 0.6, 0.0, 50.0, "1/s", "lateral velocity integrator"),
        "lambda_vz": F("float", 3.0, 0.01, 50.0, "1/s", "vertical velocity loop"),
        "ki_vz": F("float", 1.0, 0.0, 50.0, "1/s", "vertical velocity integrator"),
    },
    "limits": {
        "tilt_max_deg": F("float", 30.0, 1.0, 60.0, "deg", "roll/pitch command limit outside the flare"),
        "integrator_max_m_s": F("float", 1.0, 0.0, 10.0, "m/s", "velocity integrator clamp"),
        "takeoff_timeout_s": F("float", 20.0, 1.0, 600.0, "s", "time allowed to reach the hover point"),
        "preflight_timeout_s": F("float", 30.0, 1.0, 600.0, "s", "time allowed for the preflight checks to pass"),
        "mocap_timeout_s": F("float", 0.1, 0.01, 5.0, "s", "age after which the vehicle pose is stale"),
        "mocap_min_rate_hz": F("float", 50.0, 1.0, 1000.0, "Hz", "preflight: the vehicle pose must arrive at least this often"),
        "battery_reserve_v": F("float", 10.8, 0.0, 100.0, "V", "no landing attempt, and abort, below this battery voltage"),
    },
    "sim": {
        "pad_offset_m": F("vec3", [0.0, 0.0, 0.0], unit="m", doc="where the real pad is, relative to pad.center_ned_m (SITL only)"),
        "mocap_rate_hz": F("float", 100.0, 10.0, 1000.0, "Hz", "mocap frame rate"),
        "mocap_pos_sigma_m": F("float", 0.0005, 0.0, 0.1, "m", "mocap position noise (1 sigma)"),
        "mocap_att_sigma_deg": F("float", 0.1, 0.0, 10.0, "deg", "mocap attitude noise (1 sigma)"),
        "mocap_latency_s": F("float", 0.008, 0.0, 0.5, "s", "mocap latency"),
        "mocap_dropout_prob": F("float", 0.0, 0.0, 0.5, "", "probability that a frame is lost"),
        "inject": F("faults", [], doc="faults to inject, each KIND@START[:DURATION] (docs/reliability.md)"),
    },
}

OPTIONAL_SECTIONS = ("pad",)


def _check(file: str, key: str, f: F, value: Any) -> Any:
    if value is None and f.default is None:
        return None
    if isinstance(f.kind, tuple):
        if value not in f.kind:
            raise MissionError(file, key, f"must be one of {', '.join(f.kind)} (got {value!r})")
        return value
    if f.kind == "str":
        if not isinstance(value, str) or not value:
            raise MissionError(file, key, f"must be a non-empty string (got {value!r})")
        return value
    if f.kind == "faults":
        from contract.faults import parse_fault   # the one parser of fault specs
        if not isinstance(value, list):
            raise MissionError(file, key, f"must be a list of KIND@START[:DURATION] strings (got {value!r})")
        for i, spec in enumerate(value):
            try:
                parse_fault(str(spec))
            except ValueError as e:
                raise MissionError(file, f"{key}[{i}]", str(e)) from None
        return tuple(str(v) for v in value)
    if f.kind == "bool":
        if not isinstance(value, bool):
            raise MissionError(file, key, f"must be true or false (got {value!r})")
        return value
    if f.kind == "vec3":
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise MissionError(file, key, f"must be a list of 3 numbers [north, east, down] in {f.unit} (got {value!r})")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MissionError(file, f"{key}[{i}]", f"must be a finite number (got {v!r})")
            out.append(float(v))
        return tuple(out)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionError(file, key, f"must be a number in {f.unit or 'no unit'} (got {value!r})")
    value = float(value) if f.kind == "float" else value
    if not math.isfinite(value):
        raise MissionError(file, key, f"must be finite (got {value!r})")
    if f.lo is not None and value < f.lo:
        raise MissionError(file, key, f"must be >= {f.lo:g} {f.unit}".rstrip() + f" (got {value:g})")
    if f.hi is not None and value > f.hi:
        raise MissionError(file, key, f"must be <= {f.hi:g} {f.unit}".rstrip() + f" (got {value:g})")
    return value


def _section(file: str, prefix: str, spec: dict, data: Any) -> dict:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise MissionError(file, prefix.rstrip(".") or "<top>", f"must be a mapping (got {type(data).__name__})")
    unknown = sorted(set(data) - set(spec))
    if unknown:
        raise MissionError(file, f"{prefix}{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(spec))})")
    out = {}
    for key, f in spec.items():
        full = f"{prefix}{key}"
        if isinstance(f, dict):
            if key in OPTIONAL_SECTIONS and key not in data:
                out[key] = None
                continue
            out[key] = _section(file, f"{full}.", f, data.get(key))
        elif key in data:
            out[key] = _check(file, full, f, data[key])
        elif f.required:
            raise MissionError(file, full, f"missing required key ({f.doc})")
        else:
            out[key] = tuple(f.default) if isinstance(f.default, list) else f.default
    return out


@dataclass(frozen=True, slots=True)
class Mission:
    file: str
    raw_text: str
    data: MappingProxyType

    @property
    def name(self) -> str:
        return self.data["name"]

    def get(self, section: str, key: str):
        return self.data[section][key]

    def section(self, name: str):
        return self.data[name]

    @property
    def has_pad(self) -> bool:
        return self.data["pad"] is not None


def _freeze(d: dict) -> MappingProxyType:
    return MappingProxyType({k: _freeze(v) if isinstance(v, dict) else v for k, v in d.items()})


def _physics(file: str, d: dict) -> None:
    """Cross-field checks: things that are each in range but impossible together."""
    c = d["corridor"]
    if c["x_max_m"] <= c["x_min_m"]:
        raise MissionError(file, "corridor.x_max_m", "must be greater than corridor.x_min_m")
    v = d["vehicle"]
    t_max = v["thrust_per_collective_n"] * (1.0 - v["collective_zero_thrust"])
    if t_max < 1.05 * v["mass_kg"] * 9.80665:
        raise MissionError(file, "vehicle.thrust_per_collective_n",
                           f"full collective gives {t_max:.1f} N, less than the weight; the vehicle cannot hover")

    def inside(p, key, margin=0.0):
        x, y, z = p
        if not (c["x_min_m"] <= x <= c["x_max_m"]):
            raise MissionError(file, key, f"x = {x:g} m is outside the corridor [{c['x_min_m']:g}, {c['x_max_m']:g}] m")
        frac = (x - c["x_min_m"]) / (c["x_max_m"] - c["x_min_m"])
        half = c["half_width_start_m"] + frac * (c["half_width_end_m"] - c["half_width_start_m"])
        if abs(y) > half - margin:
            raise MissionError(file, key, f"y = {y:g} m is outside the corridor half width {half:g} m at x = {x:g} m")
        if not (-c["ceiling_m"] <= z <= 0.0):
            raise MissionError(file, key, f"altitude {-z:g} m is outside the corridor [0, {c['ceiling_m']:g}] m")

    inside(d["hover"]["position_ned_m"], "hover.position_ned_m")
    if d["abort"]["recover_position_ned_m"] is not None:
        inside(d["abort"]["recover_position_ned_m"], "abort.recover_position_ned_m")
    if d["hover"]["position_ned_m"][2] > -0.3:
        raise MissionError(file, "hover.position_ned_m", "hover altitude must be at least 0.3 m")
    if d["pad"] is not None:
        p = d["pad"]
        inside(p["center_ned_m"], "pad.center_ned_m")
        a = math.radians(p["pitch_deg"])
        low_edge_alt = -p["center_ned_m"][2] - 0.5 * p["size_m"] * math.sin(a)
        if low_edge_alt < 0.0:
            raise MissionError(file, "pad.center_ned_m",
                               f"the pad's lower edge would be {-low_edge_alt:.2f} m below the ground")
        if p["center_ned_m"][0] <= d["hover"]["position_ned_m"][0]:
            raise MissionError(file, "pad.center_ned_m", "the pad must be ahead (north) of the hover point")


def load_mission(path: str | Path) -> Mission:
    file = str(path)
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise MissionError(file, "<file>", f"cannot read: {e.strerror or e}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "<yaml>"
        raise MissionError(file, where, f"YAML syntax error: {getattr(e, 'problem', e)}") from None
    if not isinstance(raw, dict):
        raise MissionError(file, "<top>", "a mission must be a YAML mapping")
    d = _section(file, "", SCHEMA, raw)
    _physics(file, d)
    return Mission(file=file, raw_text=text, data=_freeze(d))


def vec(v) -> np.ndarray:
    return np.array(v, dtype=float)
