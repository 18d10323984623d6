"""Randomised worlds: the world file's ``randomise:`` section, one draw per seed.

Each entry names a world-file key by its path and a distribution::

    randomise:
      airframe.mass_kg: {rel_sigma: 0.05}          # value x (1 + N(0, 0.05))
      airframe.inertia_kg_m2: {rel_uniform: 0.10}  # each element x U(0.9, 1.1)
      mocap.pos_sigma_m: {uniform: [0.0003, 0.0008]}   # replaced by U(0.3 mm, 0.8 mm)
      pad.position_error_m: {sigma: [0.002, 0.002, 0.002]}   # true pad = survey + N(0, 2 mm) per axis

Four distributions, each with a scalar or (for a vector key) a per-element parameter:

* ``sigma: S``: value + N(0, S), additive, absolute (in the key's unit);
* ``rel_sigma: R``: value x (1 + N(0, R)), relative to the world's value;
* ``uniform: [LO, HI]``: replaced by U(LO, HI) (absolute); for a vector, one pair for every
  element or a list of three pairs;
* ``rel_uniform: R``: value x U(1 - R, 1 + R).

A vector's elements are drawn independently. The world's value is the file's, else the schema's
default. A scalar draw is clipped to its key's schema range. Besides the schema's number and
vector keys (any of them: the draw is applied to the raw file before ``parse_world`` checks it,
so keys added to the schema later are randomisable without a change here), four pose errors,
zero unless drawn, which apply after the command line's ``--pad`` and ``--start`` (``POSE_ERRORS``):
``pad.position_error_m`` and ``pad.pitch_error_deg`` (true pad minus surveyed pad; the pad has a
pitch only, ``PadGeometry``), ``start.position_error_m`` and ``start.yaw_error_deg``. Those are
errors about zero, so only ``sigma`` and ``uniform`` apply to them.

The draw uses its own stream, ``numpy.random.default_rng([seed, DRAW_STREAM])``, entries in file
order, so a seed reproduces the world exactly and the SITL's noise stream
(``default_rng(seed)``) draws the same numbers with or without a ``randomise`` section.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from contract.schema import F, FileError, check_value

DRAW_STREAM = 1
DISTRIBUTIONS = ("sigma", "rel_sigma", "uniform", "rel_uniform")
POSE_ERRORS = MappingProxyType({
    "pad.position_error_m": F("vec3", [0.0, 0.0, 0.0], unit="m", doc="true pad centre minus the surveyed one, NED"),
    "pad.pitch_error_deg": F("float", 0.0, unit="deg", doc="true pad pitch minus the surveyed one"),
    "pad.yaw_error_deg": F("float", 0.0, unit="deg", doc="true pad heading minus the surveyed one"),
    "start.position_error_m": F("vec3", [0.0, 0.0, 0.0], unit="m", doc="true start minus the intended one, NED"),
    "start.yaw_error_deg": F("float", 0.0, unit="deg", doc="true start heading minus the intended one"),
})


@dataclass(frozen=True, slots=True)
class PoseErrors:
    """The drawn pose errors, applied after the command line's overrides (``worldfile.with_overrides``)."""
    pad_pos_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pad_pitch_rad: float = 0.0
    pad_yaw_rad: float = 0.0
    start_pos_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    start_yaw_rad: float = 0.0


def draw_rng(seed: int) -> np.random.Generator:
    """The randomiser's own stream for ``seed``, apart from the SITL's noise stream."""
    return np.random.default_rng([seed, DRAW_STREAM])


def _field(schema, path: str) -> F | None:
    node: Any = schema
    for part in path.split("."):
        if not isinstance(node, (dict, MappingProxyType)) or part not in node:
            return None
        node = node[part]
    return node if isinstance(node, F) else None


def _number(file: str, key: str, v: Any, what: str, lo: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (lo is not None and v < lo):
        raise FileError(file, key, f"{what} (got {v!r})")
    return float(v)


def _per_element(file: str, key: str, v: Any, n: int, what: str, lo: float | None = 0.0) -> np.ndarray:
    """A scalar parameter, or (for a vector key) one per element."""
    if n > 1 and isinstance(v, (list, tuple)):
        if len(v) != n:
            raise FileError(file, key, f"needs one number or {n} (got {v!r})")
        return np.array([_number(file, f"{key}[{i}]", x, what, lo) for i, x in enumerate(v)])
    return np.full(n, _number(file, key, v, what, lo))


def _pairs(file: str, key: str, v: Any, n: int) -> np.ndarray:
    """[LO, HI], or (for a vector key) a list of n such pairs: an (n, 2) array."""
    def pair(k: str, p: Any) -> tuple[float, float]:
        if not isinstance(p, (list, tuple)) or len(p) != 2:
            raise FileError(file, k, f"must be [low, high] (got {p!r})")
        lo, hi = (_number(file, k, x, "must be [low, high], finite numbers") for x in p)
        if lo > hi:
            raise FileError(file, k, f"low is above high ({lo:g} > {hi:g})")
        return lo, hi
    if n > 1 and isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, tuple)):
        if len(v) != n:
            raise FileError(file, key, f"needs one [low, high] or {n} (got {v!r})")
        return np.array([pair(f"{key}[{i}]", p) for i, p in enumerate(v)])
    return np.array([pair(key, v)] * n)


def _draw_one(file: str, key: str, f: F, base: np.ndarray, spec: Any, rng: np.random.Generator,
              pose_error: bool) -> np.ndarray:
    entry = f"randomise.{key}"
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise FileError(file, entry, f"must be one of {{{': ..., '.join(DISTRIBUTIONS)}: ...}} (got {spec!r})")
    (dist, param), = spec.items()
    where = f"{entry}.{dist}"
    n = base.size
    if pose_error and dist.startswith("rel_"):
        raise FileError(file, where, "an error about zero has no relative spread: use sigma or uniform")
    if dist == "sigma":
        return base + rng.normal(0.0, _per_element(file, where, param, n, "must be a number >= 0"))
    if dist == "rel_sigma":
        return base * (1.0 + rng.normal(0.0, _per_element(file, where, param, n, "must be a number >= 0")))
    if dist == "uniform":
        lohi = _pairs(file, where, param, n)
        return rng.uniform(lohi[:, 0], lohi[:, 1])
    r = _per_element(file, where, param, n, "must be a number in [0, 1)")
    if np.any(r >= 1.0):
        raise FileError(file, where, f"must be a number in [0, 1) (got {param!r})")
    return base * rng.uniform(1.0 - r, 1.0 + r)


def randomise(file: str, raw: dict, schema, seed: int) -> tuple[dict, dict, PoseErrors]:
    """Apply the raw world's ``randomise`` section for ``seed``: (the raw world with the drawn
    values written in and without the section, the drawn values as flat key -> float or list,
    the pose errors). Errors are ``FileError(file, "randomise.KEY...", reason)``."""
    out = {k: v for k, v in raw.items() if k != "randomise"}
    spec = raw.get("randomise") or {}
    if not isinstance(spec, dict):
        raise FileError(file, "randomise", f"must be a mapping of world keys to distributions (got {spec!r})")
    rng = draw_rng(seed)
    drawn: dict[str, float | list[float]] = {}
    errors: dict[str, np.ndarray] = {}
    for key, entry in spec.items():
        key = str(key)
        pose_error = key in POSE_ERRORS
        f = POSE_ERRORS[key] if pose_error else _field(schema, key)
        if f is None or f.kind not in ("float", "vec3"):
            raise FileError(file, f"randomise.{key}", "not a number or vector key of a world file "
                            f"(a key path such as airframe.mass_kg, or one of {', '.join(POSE_ERRORS)})")
        parts = key.split(".")
        section = out
        if not pose_error:
            for part in parts[:-1]:
                if not isinstance(section.get(part, {}), dict):
                    raise FileError(file, part, f"must be a mapping (got {section[part]!r})")
                if part == "pad" and "pad" not in section:
                    raise FileError(file, f"randomise.{key}", "the world has no pad section to draw around: "
                                    "the true pad's error from its survey is pad.position_error_m, pad.pitch_error_deg and pad.yaw_error_deg")
                section[part] = dict(section.get(part) or {})
                section = section[part]
        if pose_error or parts[-1] not in section:
            if f.required:
                raise FileError(file, f"randomise.{key}", "the world sets no value to draw around")
            base = f.default
        else:
            base = check_value(file, key, f, section[parts[-1]])
        value = _draw_one(file, key, f, np.atleast_1d(np.asarray(base, dtype=float)).copy(), entry, rng, pose_error)
        if f.kind == "float":
            value = float(np.clip(value[0], -np.inf if f.lo is None else f.lo, np.inf if f.hi is None else f.hi))
            result: float | list[float] = value
        else:
            result = [float(v) for v in value]
        drawn[key] = result
        if pose_error:
            errors[key] = np.atleast_1d(np.asarray(result, dtype=float))
        else:
            section[parts[-1]] = copy.copy(result)
    pose = PoseErrors(
        pad_pos_ned_m=errors.get("pad.position_error_m", np.zeros(3)),
        pad_pitch_rad=math.radians(float(errors.get("pad.pitch_error_deg", [0.0])[0])),
        pad_yaw_rad=math.radians(float(errors.get("pad.yaw_error_deg", [0.0])[0])),
        start_pos_ned_m=errors.get("start.position_error_m", np.zeros(3)),
        start_yaw_rad=math.radians(float(errors.get("start.yaw_error_deg", [0.0])[0])))
    return out, drawn, pose
