"""The grammar of the project's YAML files (mission, vehicle, world): typed keys with units,
defaults and ranges, and errors that name the file, the key and the reason.

Both sides read files in this grammar: the ground station its mission and vehicle files, the
SITL its world file. Each side owns its own schema; this module owns only how a schema is
written and checked. The top-level sections of each kind of file are listed here too, so that
either side can tell a user who put a key in the wrong kind of file where it belongs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from contract.faults import parse_fault

# Top-level keys of each kind of file (for "this key belongs in a <kind> file" messages).
MISSION_KEYS = frozenset({"name", "vehicle", "start_ned_m", "hover", "pad", "corridor", "approach", "flare",
                          "abort", "gains", "limits", "extnav", "mocap_lab", "excite"})
WORLD_KEYS = frozenset({"name", "start_ned_m", "start_yaw_deg", "pad", "airframe", "mocap", "wind", "faults", "autopilot",
                        "randomise"})
VEHICLE_KEYS = frozenset({"name", "mass_kg", "skid_depth_m", "skid_half_length_m", "tail_length_m", "collective", "drag", "rotor",
                          "attitude_response",
                          "autopilot_params", "autopilot_bits", "autopilot_checks"})


class FileError(ValueError):
    """A file that cannot be used: ``file: key: reason``."""

    def __init__(self, file: str, key: str, reason: str):
        self.file, self.key, self.reason = file, key, reason
        super().__init__(f"{file}: {key}: {reason}")


@dataclass(frozen=True, slots=True)
class F:
    """One schema field. ``kind``: 'float', 'int', 'str', 'bool', 'vec3', 'span' (a number, or
    [min, max] with min <= max, both in range; read as the pair (min, max)), 'faults', 'params'
    (a mapping of names to numbers), 'bits' (a mapping of names to bitmasks: whole numbers
    1 .. 2^24, exact as a PARAM_SET float), 'checks' (a mapping of names to ``ParamCheck``
    ranges) or a tuple of allowed strings."""
    kind: Any
    default: Any = ...
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    doc: str = ""

    @property
    def required(self) -> bool:
        return self.default is ...


@dataclass(frozen=True, slots=True)
class ParamCheck:
    """A parameter the ground station reads and must find in range, but never writes: ``lo`` ..
    ``hi`` (either may be None), or one of ``also`` (values allowed outside the range, such as
    0 for "off"). ``why`` is what depends on it, for the refusal message."""
    lo: float | None
    hi: float | None
    also: tuple[float, ...]
    why: str

    def allows(self, value: float) -> bool:
        return value in self.also or ((self.lo is None or value >= self.lo) and (self.hi is None or value <= self.hi))

    def describe(self) -> str:
        rng = ("any value" if self.lo is None and self.hi is None
               else f"{self.lo:g} .. {self.hi:g}" if self.lo is not None and self.hi is not None
               else f">= {self.lo:g}" if self.lo is not None else f"<= {self.hi:g}")
        return rng + "".join(f" or {v:g}" for v in self.also)


_CHECK_KEYS = frozenset({"min", "max", "also", "why"})


def _check(file: str, key: str, value: Any) -> ParamCheck:
    if not isinstance(value, dict):
        raise FileError(file, key, f"must be a mapping with min, max, also (a list) and why (got {value!r})")
    unknown = sorted(set(value) - _CHECK_KEYS)
    if unknown:
        raise FileError(file, f"{key}.{unknown[0]}", f"unknown key; a check has {', '.join(sorted(_CHECK_KEYS))}")
    lo = None if value.get("min") is None else _number(file, f"{key}.min", F("float"), value["min"])
    hi = None if value.get("max") is None else _number(file, f"{key}.max", F("float"), value["max"])
    if lo is not None and hi is not None and lo > hi:
        raise FileError(file, f"{key}.min", f"is above max ({lo:g} > {hi:g})")
    also = value.get("also", [])
    if not isinstance(also, list):
        raise FileError(file, f"{key}.also", f"must be a list of numbers (got {also!r})")
    why = value.get("why")
    if not isinstance(why, str) or not why:
        raise FileError(file, f"{key}.why", "must say what depends on the parameter (a non-empty string)")
    return ParamCheck(lo, hi, tuple(_number(file, f"{key}.also[{i}]", F("float"), v) for i, v in enumerate(also)), why)


def _number(file: str, key: str, f: F, value: Any) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FileError(file, key, f"must be a number in {f.unit or 'no unit'} (got {value!r})")
    if f.kind == "int" and not isinstance(value, int):
        raise FileError(file, key, f"must be a whole number (got {value!r})")
    value = float(value) if f.kind == "float" else value
    if not math.isfinite(value):
        raise FileError(file, key, f"must be finite (got {value!r})")
    if f.lo is not None and value < f.lo:
        raise FileError(file, key, f"must be >= {f.lo:g} {f.unit}".rstrip() + f" (got {value:g})")
    if f.hi is not None and value > f.hi:
        raise FileError(file, key, f"must be <= {f.hi:g} {f.unit}".rstrip() + f" (got {value:g})")
    return value


def check_value(file: str, key: str, f: F, value: Any) -> Any:
    if value is None and f.default is None:
        return None
    if isinstance(f.kind, tuple):
        if value not in f.kind:
            raise FileError(file, key, f"must be one of {', '.join(f.kind)} (got {value!r})")
        return value
    if f.kind == "str":
        if not isinstance(value, str) or not value:
            raise FileError(file, key, f"must be a non-empty string (got {value!r})")
        return value
    if f.kind == "faults":
        if not isinstance(value, list):
            raise FileError(file, key, f"must be a list of KIND@START[:DURATION] strings (got {value!r})")
        for i, spec in enumerate(value):
            try:
                parse_fault(str(spec))
            except ValueError as e:
                raise FileError(file, f"{key}[{i}]", str(e)) from None
        return tuple(str(v) for v in value)
    if f.kind == "params":
        if not isinstance(value, dict):
            raise FileError(file, key, f"must be a mapping of parameter names to numbers (got {value!r})")
        out = {}
        for name, v in value.items():
            if not isinstance(name, str) or not name:
                raise FileError(file, key, f"parameter names must be strings (got {name!r})")
            out[name] = float(_number(file, f"{key}.{name}", F("float"), v))
        return MappingProxyType(out)
    if f.kind == "bits":
        if not isinstance(value, dict):
            raise FileError(file, key, f"must be a mapping of parameter names to bitmasks (got {value!r})")
        out = {}
        for name, v in value.items():
            if not isinstance(name, str) or not name:
                raise FileError(file, key, f"parameter names must be strings (got {name!r})")
            out[name] = _number(file, f"{key}.{name}", F("int", lo=1, hi=2 ** 24), v)
        return MappingProxyType(out)
    if f.kind == "checks":
        if not isinstance(value, dict):
            raise FileError(file, key, f"must be a mapping of parameter names to checks (got {value!r})")
        out = {}
        for name, v in value.items():
            if not isinstance(name, str) or not name:
                raise FileError(file, key, f"parameter names must be strings (got {name!r})")
            out[name] = _check(file, f"{key}.{name}", v)
        return MappingProxyType(out)
    if f.kind == "bool":
        if not isinstance(value, bool):
            raise FileError(file, key, f"must be true or false (got {value!r})")
        return value
    if f.kind == "span":
        if isinstance(value, (list, tuple)):
            if len(value) != 2:
                raise FileError(file, key, f"must be a number or [min, max] in {f.unit or 'no unit'} (got {value!r})")
            lo, hi = (_number(file, f"{key}[{i}]", F("float", lo=f.lo, hi=f.hi, unit=f.unit), v)
                      for i, v in enumerate(value))
            if lo > hi:
                raise FileError(file, key, f"min is above max ({lo:g} > {hi:g})")
            return (lo, hi)
        v = _number(file, key, F("float", lo=f.lo, hi=f.hi, unit=f.unit), value)
        return (v, v)
    if f.kind == "vec3":
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise FileError(file, key, f"must be a list of 3 numbers in {f.unit or 'no unit'} (got {value!r})")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise FileError(file, f"{key}[{i}]", f"must be a finite number (got {v!r})")
            out.append(float(v))
        return tuple(out)
    return _number(file, key, f, value)


def check_section(file: str, prefix: str, spec: dict, data: Any, optional_sections=(),
                  elsewhere: dict[str, str] | None = None) -> dict:
    """Validate ``data`` against ``spec`` (nested dicts are sections). ``elsewhere`` maps a
    top-level key that belongs in another kind of file to that kind, for the error message."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise FileError(file, prefix.rstrip(".") or "<top>", f"must be a mapping (got {type(data).__name__})")
    unknown = sorted(set(data) - set(spec))
    for key in unknown:
        if elsewhere and key in elsewhere:
            raise FileError(file, f"{prefix}{key}", elsewhere[key])
    if unknown:
        raise FileError(file, f"{prefix}{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(spec))})")
    out = {}
    for key, f in spec.items():
        full = f"{prefix}{key}"
        if isinstance(f, dict):
            if key in optional_sections and key not in data:
                out[key] = None
                continue
            out[key] = check_section(file, f"{full}.", f, data.get(key))
        elif key in data:
            out[key] = check_value(file, full, f, data[key])
        elif f.required:
            raise FileError(file, full, f"missing required key ({f.doc})")
        else:
            out[key] = tuple(f.default) if isinstance(f.default, list) else f.default
    return out


def freeze(d: dict) -> MappingProxyType:
    return MappingProxyType({k: freeze(v) if isinstance(v, dict) else v for k, v in d.items()})


class DuplicateKeyError(yaml.YAMLError):
    """A mapping that repeats a key: its dotted path, the line of the repeat and of the first."""

    def __init__(self, key: str, line: int, first_line: int):
        self.key, self.line, self.first_line = key, line, first_line
        super().__init__(f"{key}: duplicate key at line {line} (first at line {first_line})")


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a mapping that repeats a key (YAML 1.2 forbids it; PyYAML
    keeps the last value, so a doubled ``hold_s`` would silently replace the first). Merge keys
    (``<<: *anchor``) still work: only a mapping's own keys are compared, so a key written beside
    a merge overrides the merged one, as YAML says it does."""

    def construct_document(self, node):
        self._paths: dict[int, str] = {}
        self._walk(node, "")
        return super().construct_document(node)

    def _walk(self, node, path: str) -> None:
        """The dotted key path of every node (``hover.hold_s``, ``faults[0]``), for the error."""
        if id(node) in self._paths:          # an alias: named where it was first written
            return
        self._paths[id(node)] = path
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                name = k.value if isinstance(k, yaml.ScalarNode) else "?"
                self._walk(v, f"{path}.{name}" if path else name)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                self._walk(v, f"{path}[{i}]")

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first: dict[Any, int] = {}
            for k, _ in node.value:
                if k.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(k, deep=deep)
                try:
                    hash(key)
                except TypeError:
                    continue                     # the base class refuses an unhashable key itself
                line = k.start_mark.line + 1
                if key in first:
                    prefix = self._paths.get(id(node), "")
                    raise DuplicateKeyError(f"{prefix}.{key}" if prefix else str(key), line, first[key])
                first[key] = line
        return super().construct_mapping(node, deep)


def parse_yaml(text: str, file: str) -> Any:
    """The YAML document in ``text`` (read from ``file``), with PyYAML's safe types; a syntax
    error or a repeated key (at any depth) is a FileError naming its line."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except DuplicateKeyError as e:
        raise FileError(file, e.key, f"duplicate key at line {e.line} (first at line {e.first_line})") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "<yaml>"
        raise FileError(file, where, f"YAML syntax error: {getattr(e, 'problem', e)}") from None


def load_yaml(path: str | Path, what: str) -> tuple[str, dict]:
    """(text, mapping) of a YAML file; ``what`` names the kind of file in errors."""
    file = str(path)
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise FileError(file, "<file>", f"cannot read: {e.strerror or e}") from None
    raw = parse_yaml(text, file)
    if not isinstance(raw, dict):
        raise FileError(file, "<top>", f"a {what} must be a YAML mapping")
    return text, raw
