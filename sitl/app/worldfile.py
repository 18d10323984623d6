"""World files: what is true of the simulated world (``worlds/*.yaml``).

The true airframe (every field of sitl/physics/airframe.py's ``HeliParams``, overridable),
where the pad really is, where the helicopter really starts, the mocap system's noise model,
the faults to inject, and what to draw per seed (``randomise``: sitl/app/randomise.py, applied
to the raw file before it is checked). The ground station never reads this file: it flies from its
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
from sitl.app.randomise import PoseErrors, randomise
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
        "pitch_deg": F("float", lo=0.0, hi=90.0, unit="deg", doc="its real pitch, facing the approach"),
        "size_m": F("float", 1.2, 0.3, 5.0, "m", "side of the square plate"),
        "yaw_deg": F("float", 0.0, -180.0, 180.0, "deg",
                     "its real heading: the approach's, the way a vehicle sitting on it faces (0: a wall faces south)"),
    },
    "airframe": _airframe_schema(),
    "mocap": {
        "rate_hz": F("float", _NOISE.rate_hz, 10.0, 1000.0, "Hz", "mocap frame rate"),
        "pos_sigma_m": F("float", _NOISE.pos_sigma_m, 0.0, 0.1, "m", "position noise (1 sigma)"),
        "att_sigma_deg": F("float", 0.1, 0.0, 10.0, "deg", "attitude noise (1 sigma)"),
        "latency_s": F("float", _NOISE.latency_s, 0.0, 0.5, "s", "capture to delivery"),
        "dropout_prob": F("float", _NOISE.dropout_prob, 0.0, 0.5, "", "probability that a frame is lost"),
        "pos_bias_m": F("float", _NOISE.pos_bias_m, 0.0, 0.1, "m", "magnitude of each body's constant position bias (direction drawn per run)"),
        "latency_jitter_s": F("float", _NOISE.latency_jitter_s, 0.0, 0.1, "s", "latency variation (1 sigma), order kept"),
        "burst_rate_per_s": F("float", _NOISE.burst_rate_per_s, 0.0, 10.0, "1/s", "dropout bursts per second (Poisson)"),
        "burst_duration_s": F("span", list(_NOISE.burst_duration_s), 0.0, 10.0, "s", "a burst's length, uniform in [min, max]"),
        "freeze_rate_per_s": F("float", _NOISE.freeze_rate_per_s, 0.0, 10.0, "1/s", "frozen-tracker episodes per second and body (Poisson)"),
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
    # Read by sitl/app/randomise.py before the rest is checked; never reaches check_section.
    "randomise": F("randomise", {}, doc="per-seed distributions over world keys (sitl/app/randomise.py)"),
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
    drawn: MappingProxyType = dataclasses.field(default_factory=lambda: MappingProxyType({}))   # flat key -> value
    errors: PoseErrors = dataclasses.field(default_factory=PoseErrors)   # applied by with_overrides
    has_start: bool = False            # the file gives start_ned_m or start_yaw_deg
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


def parse_world(file: str, raw: dict, seed: int = 0) -> WorldSpec:
    """The world in ``raw`` with its ``randomise`` section drawn for ``seed``."""
    try:
        raw, drawn, errors = randomise(file, raw, SCHEMA, seed) if isinstance(raw, dict) else (raw, {}, PoseErrors())
        d = check_section(file, "", SCHEMA, raw, optional_sections=("pad",), elsewhere=ELSEWHERE)
    except FileError as e:
        raise WorldError(e.file, e.key, e.reason) from None
    pd = d["pad"]
    pad = None if pd is None else PadGeometry(np.array(pd["center_ned_m"]), math.radians(pd["pitch_deg"]), pd["size_m"],
                                          math.radians(pd["yaw_deg"]))
    for key, value in d["airframe"].items():
        if isinstance(value, tuple) and key not in _SIGNED and min(value) <= 0.0:
            raise WorldError(file, f"airframe.{key}", f"every element must be > 0 (got {list(value)})")
    airframe = HeliParams(**d["airframe"])
    if airframe.thrust_max_n < 1.05 * airframe.mass_kg * 9.80665:
        raise WorldError(file, "airframe.thrust_to_weight", "the airframe cannot hover")
    m = d["mocap"]
    noise = MocapNoise(rate_hz=m["rate_hz"], pos_sigma_m=m["pos_sigma_m"], att_sigma_rad=math.radians(m["att_sigma_deg"]),
                       latency_s=m["latency_s"], dropout_prob=m["dropout_prob"], pos_bias_m=m["pos_bias_m"],
                       latency_jitter_s=m["latency_jitter_s"], burst_rate_per_s=m["burst_rate_per_s"],
                       burst_duration_s=m["burst_duration_s"], freeze_rate_per_s=m["freeze_rate_per_s"])
    wd = d["wind"]
    wind = WindParams(tuple(float(v) for v in wd["mean_ned_m_s"]), wd["turbulence_sigma_m_s"],
                      wd["turbulence_time_constant_s"], wd["gust_m_s"], wd["gust_rate_per_s"], wd["gust_duration_s"])
    return WorldSpec(file, d["name"], np.array(d["start_ned_m"]), math.radians(d["start_yaw_deg"]), pad, airframe,
                     noise, d["faults"], _autopilot(file, d["autopilot"]), MappingProxyType(drawn), errors,
                     has_start="start_ned_m" in raw or "start_yaw_deg" in raw, wind=wind)


def load_world(path: str | Path | None, seed: int = 0) -> WorldSpec:
    """The world in ``path``, drawn for ``seed``; None gives the default world (nominal airframe,
    no pad, start at the origin)."""
    if path is None:
        return parse_world("<default world>", {}, seed)
    try:
        _, raw = load_yaml(path, "world file")
    except FileError as e:
        raise WorldError(e.file, e.key, e.reason) from None
    return parse_world(str(path), raw, seed)


def with_overrides(w: WorldSpec, pad: PadGeometry | None = None, start_ned_m=None,
                   start_yaw_rad: float | None = None, pad_default: PadGeometry | None = None,
                   start_default: tuple | None = None) -> WorldSpec:
    """The world as flown: the pad or the start given on the command line instead of the
    world's (``pad_default``, ``start_default`` = (n, e, d, yaw_rad): only where the file gives
    none), then the drawn pose errors added to the result (true pad = survey + error). Call it
    once: it adds the errors to whatever pad and start it is given."""
    if pad is None:
        pad = w.pad if w.pad is not None else pad_default
    if start_ned_m is None and start_default is not None and not w.has_start:
        start_ned_m, start_yaw_rad = start_default[:3], start_default[3]
    start = w.start_ned_m if start_ned_m is None else np.asarray(start_ned_m, dtype=float)
    yaw = w.start_yaw_rad if start_yaw_rad is None else start_yaw_rad
    e = w.errors
    if pad is not None:
        pad = dataclasses.replace(pad, center_ned_m=np.asarray(pad.center_ned_m, dtype=float) + e.pad_pos_ned_m,
                                  pitch_rad=min(max(pad.pitch_rad + e.pad_pitch_rad, 0.0), math.pi / 2),
                                  yaw_rad=math.remainder(pad.yaw_rad + e.pad_yaw_rad, 2.0 * math.pi))
    if e.start_yaw_rad:
        yaw = math.remainder(yaw + e.start_yaw_rad, 2.0 * math.pi)
    return dataclasses.replace(w, pad=pad, start_ned_m=start + e.start_pos_ned_m, start_yaw_rad=yaw)


def build_world(w: WorldSpec, wind_rng: np.random.Generator | None = None, dt_s: float = 0.001) -> World:
    """The world of ``w``, stepping at ``dt_s``; its wind draws from ``wind_rng`` (the SITL
    passes its own stream of the run seed), still air without one or when the world has none."""
    wind = None if w.wind.still or wind_rng is None else Wind(w.wind, wind_rng, dt_s)
    return World(w.airframe, w.pad, start_ned_m=w.start_ned_m, yaw_rad=w.start_yaw_rad, dt_s=dt_s, wind=wind)
