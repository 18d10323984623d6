"""World files: what is true of the simulated world (``worlds/*.yaml``).

The true airframe (every field of sitl/physics/airframe.py's ``HeliParams``, overridable),
where the pad really is, where the helicopter really starts, the mocap system's noise model
and the faults to inject. The ground station never reads this file: it flies from its
mission and vehicle files and from what the vehicle and the mocap tell it. A mission key in
a world file is refused, naming the file it belongs in.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np

from contract.schema import MISSION_KEYS, F, FileError, check_section, load_yaml
from sitl.autopilot.emulator import EKF_READY_S, PARAM_TYPES, stored_value
from sitl.physics.airframe import HeliParams
from sitl.physics.pad import PadGeometry
from sitl.physics.wind import Wind, WindParams
from sitl.physics.world import World
from sitl.sensors.mocap import MocapNoise


class WorldError(FileError):
    """A world file that cannot be simulated: ``file: key: reason``."""


def _unit(name: str) -> str:
    for suffix, unit in (("_kg_m2", "kg m^2"), ("_n_per_rad_s", "N s/rad"), ("_rad_s", "rad/s"), ("_n_per_rad", "N/rad"),
                         ("_per_s2", "1/s^2"), ("_per_s", "1/s"), ("_rad_per_m_s", "rad s/m"), ("_n_s_m", "N s/m"),
                         ("_n_m", "N/m"), ("_kg", "kg"), ("_m2", "m^2"), ("_rad", "rad"), ("_m", "m"), ("_n", "N"),
                         ("_w", "W"), ("_s", "s")):
        if name.endswith(suffix):
            return unit
    return ""


# Airframe fields that may be zero or negative; every other one is a positive physical quantity.
_SIGNED = frozenset({"blade_pitch_min_rad", "speed_flap_rad_per_m_s", "profile_power_w", "gyro_ki_n_per_rad",
                     "cg_offset_frd_m"})
# Fields whose zero switches an effect off (docs/model.md): zero or positive.
_ZERO_OFF = frozenset({"servo_delay_s", "servo_wn_rad_s", "servo_zeta", "tail_servo_delay_s",
                       "tail_servo_time_constant_s", "flybar_time_constant_s", "flybar_mixing",
                       "ground_effect_gain"})


def _airframe_schema() -> dict:
    """One key per HeliParams field, its default the nominal airframe's."""
    out = {}
    for f in dataclasses.fields(HeliParams):
        default = getattr(HeliParams(), f.name)
        lo = None if f.name in _SIGNED else 0.0 if f.name in _ZERO_OFF else 1e-9
        if isinstance(default, tuple):
            out[f.name] = F("vec3", list(default), unit=_unit(f.name))
        else:
            out[f.name] = F("float", default, lo=lo, unit=_unit(f.name))
    return out


_NOISE = MocapNoise()
_WIND = WindParams()
SCHEMA = MappingProxyType({
    "name": F("str", "world", doc="world name, in the SITL's log"),
    "start_ned_m": F("vec3", [0.0, 0.0, 0.0], unit="m", doc="where the helicopter really starts: z = 0 on its skids on the ground, negative z that far above it"),
    "start_yaw_deg": F("float", 0.0, -180.0, 180.0, "deg", "its heading at start"),
    "pad": {
        "center_ned_m": F("vec3", unit="m", doc="where the pad's centre really is, NED"),
        "pitch_deg": F("float", lo=0.0, hi=90.0, unit="deg", doc="its real pitch, facing south (the approach flies north)"),
        "size_m": F("float", 1.2, 0.3, 5.0, "m", "side of the square plate"),
    },
    "airframe": _airframe_schema(),
    "mocap": {
        "rate_hz": F("float", _NOISE.rate_hz, 10.0, 1000.0, "Hz", "mocap frame rate"),
        "pos_sigma_m": F("float", _NOISE.pos_sigma_m, 0.0, 0.1, "m", "position noise (1 sigma)"),
        "att_sigma_deg": F("float", 0.1, 0.0, 10.0, "deg", "attitude noise (1 sigma)"),
        "latency_s": F("float", _NOISE.latency_s, 0.0, 0.5, "s", "capture to delivery"),
        "dropout_prob": F("float", _NOISE.dropout_prob, 0.0, 0.5, "", "probability that a frame is lost"),
    },
    "wind": {
        "mean_ned_m_s": F("vec3", list(_WIND.mean_ned_m_s), unit="m/s", doc="steady air velocity, NED (where the air goes)"),
        "turbulence_sigma_m_s": F("float", _WIND.turbulence_sigma_m_s, 0.0, 5.0, "m/s", "turbulence, 1 sigma per axis (first-order Gauss-Markov)"),
        "turbulence_time_constant_s": F("float", _WIND.turbulence_time_constant_s, 0.01, 100.0, "s", "its correlation time"),
        "gust_m_s": F("float", _WIND.gust_m_s, 0.0, 10.0, "m/s", "peak of an occasional horizontal 1-cosine gust"),
        "gust_rate_per_s": F("float", _WIND.gust_rate_per_s, 0.0, 10.0, "1/s", "mean gust arrivals per second (Poisson)"),
        "gust_duration_s": F("float", _WIND.gust_duration_s, 0.05, 30.0, "s", "length of one gust"),
    },
    "faults": F("faults", [], doc="faults to inject, each KIND@START[:DURATION] (docs/reliability.md)"),
    "autopilot": {
        "params": F("params", {}, doc="the vehicle's onboard parameters as its owner left them: ArduPilot name -> value"),
        "ekf_ready_s": F("float", EKF_READY_S, 0.0, 600.0, "s", "time after boot before the EKF lets the vehicle arm"),
    },
})

_MISSION_ONLY = sorted(MISSION_KEYS - set(SCHEMA))
ELSEWHERE = MappingProxyType(
    {k: "is a mission key: the SITL reads only the world; what the operator knows goes in the mission "
        "(`gcs run --mission`)" for k in _MISSION_ONLY}
    | {"sim": "is the old mission `sim` section: in a world file its keys are mocap.*, faults and pad.center_ned_m"})


@dataclass(frozen=True, slots=True)
class AutopilotSpec:
    """The vehicle's onboard configuration (the world's ``autopilot`` section)."""
    params: MappingProxyType = dataclasses.field(default_factory=lambda: MappingProxyType({}))
    ekf_ready_s: float = EKF_READY_S


@dataclass(frozen=True, slots=True)
class WorldSpec:
    file: str
    name: str
    start_ned_m: np.ndarray
    start_yaw_rad: float
    pad: PadGeometry | None
    airframe: HeliParams
    mocap: MocapNoise
    faults: tuple[str, ...]
    autopilot: AutopilotSpec = dataclasses.field(default_factory=AutopilotSpec)
    wind: WindParams = WindParams()


def _autopilot(file: str, d: dict) -> AutopilotSpec:
    """Only parameters the emulator knows, each a value the vehicle would store as written
    (``stored_value``: an integer parameter takes a whole number in its type's range)."""
    for name, value in d["params"].items():
        if name not in PARAM_TYPES:
            raise WorldError(file, f"autopilot.params.{name}",
                             f"not a parameter of the emulated autopilot (known: {', '.join(sorted(PARAM_TYPES))})")
        if stored_value(value, PARAM_TYPES[name]) != float(np.float32(value)):
            raise WorldError(file, f"autopilot.params.{name}", f"{value:g} is not a value of its type "
                             f"(MAV_PARAM_TYPE {PARAM_TYPES[name]}: a whole number in range)")
    return AutopilotSpec(MappingProxyType(dict(d["params"])), d["ekf_ready_s"])


def parse_world(file: str, raw: dict) -> WorldSpec:
    try:
        d = check_section(file, "", SCHEMA, raw, optional_sections=("pad",), elsewhere=ELSEWHERE)
    except FileError as e:
        raise WorldError(e.file, e.key, e.reason) from None
    pd = d["pad"]
    pad = None if pd is None else PadGeometry(np.array(pd["center_ned_m"]), math.radians(pd["pitch_deg"]), pd["size_m"])
    for key, value in d["airframe"].items():
        if isinstance(value, tuple) and key not in _SIGNED and min(value) <= 0.0:
            raise WorldError(file, f"airframe.{key}", f"every element must be > 0 (got {list(value)})")
    airframe = HeliParams(**d["airframe"])
    if airframe.thrust_max_n < 1.05 * airframe.mass_kg * 9.80665:
        raise WorldError(file, "airframe.thrust_to_weight", "the airframe cannot hover")
    m = d["mocap"]
    noise = MocapNoise(rate_hz=m["rate_hz"], pos_sigma_m=m["pos_sigma_m"], att_sigma_rad=math.radians(m["att_sigma_deg"]),
                       latency_s=m["latency_s"], dropout_prob=m["dropout_prob"])
    wd = d["wind"]
    wind = WindParams(tuple(float(v) for v in wd["mean_ned_m_s"]), wd["turbulence_sigma_m_s"],
                      wd["turbulence_time_constant_s"], wd["gust_m_s"], wd["gust_rate_per_s"], wd["gust_duration_s"])
    return WorldSpec(file, d["name"], np.array(d["start_ned_m"]), math.radians(d["start_yaw_deg"]), pad, airframe,
                     noise, d["faults"], _autopilot(file, d["autopilot"]), wind)


def load_world(path: str | Path | None) -> WorldSpec:
    """The world in ``path``; None gives the default world (nominal airframe, no pad, start at the origin)."""
    if path is None:
        return parse_world("<default world>", {})
    try:
        _, raw = load_yaml(path, "world file")
    except FileError as e:
        raise WorldError(e.file, e.key, e.reason) from None
    return parse_world(str(path), raw)


def with_overrides(w: WorldSpec, pad: PadGeometry | None = None, start_ned_m=None,
                   start_yaw_rad: float | None = None) -> WorldSpec:
    """The world with the pad or the start given on the command line instead."""
    return dataclasses.replace(
        w, pad=pad if pad is not None else w.pad,
        start_ned_m=w.start_ned_m if start_ned_m is None else np.asarray(start_ned_m, dtype=float),
        start_yaw_rad=w.start_yaw_rad if start_yaw_rad is None else start_yaw_rad)


def build_world(w: WorldSpec, wind_rng: np.random.Generator | None = None) -> World:
    """The world of ``w``; its wind draws from ``wind_rng`` (the SITL passes its own stream of
    the run seed), still air without one or when the world has none."""
    wind = None if w.wind.still or wind_rng is None else Wind(w.wind, wind_rng)
    return World(w.airframe, w.pad, start_ned_m=w.start_ned_m, yaw_rad=w.start_yaw_rad, wind=wind)
