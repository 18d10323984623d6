"""The autopilot parameters a mission relies on, and what to do about them. Pure.

Two kinds of requirement come from the vehicle file: ``autopilot_params``, absolute values
(``GUID_TIMEOUT: 0.5``), written and read back; and ``autopilot_bits``, bits that must be set
in a bitmask parameter whose other bits are the user's (``GUID_OPTIONS: 8``): read first, then
written as ``value | bits``, then read back. Values from PARAM_VALUE are compared by their
MAV_PARAM_TYPE: an integer type exactly, a REAL32 to float32 precision.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

from contract.ids import INTEGER_PARAM_TYPES, PARAM_REAL32

REAL32_REL_TOL = 1e-6      # a float32 carries ~7 significant digits


def matches(value: float | None, param_type: int | None, want: float) -> bool:
    """Does a reported value equal the wanted one, by the parameter's type?"""
    if value is None or not math.isfinite(value):
        return False
    if param_type in INTEGER_PARAM_TYPES:
        return value == float(round(value)) and int(value) == want
    return abs(value - want) <= REAL32_REL_TOL * max(1.0, abs(want))


def _int_of(value: float | None, param_type: int | None) -> int | None:
    """A reported bitmask as an integer, or None if it is not one (unread, not integer-typed, not whole)."""
    if value is None or param_type not in INTEGER_PARAM_TYPES or not math.isfinite(value) or value != round(value):
        return None
    return int(value)


def problems(params: Mapping[str, float], types: Mapping[str, int], absolute: Mapping[str, float],
             bits: Mapping[str, int]) -> tuple[str, ...]:
    """What is not yet as required, one line per parameter, naming it and the fix."""
    out = []
    for name, want in absolute.items():
        have = params.get(name)
        if not matches(have, types.get(name), want):
            got = "not reported" if have is None else f"reads {have:g}"
            out.append(f"{name} {got}, needs {want:g}: set {name} to {want:g} on the autopilot")
    for name, mask in bits.items():
        have = _int_of(params.get(name), types.get(name))
        if have is None:
            got = ("not reported" if name not in params
                   else f"reads {params[name]:g} of type {types.get(name, PARAM_REAL32)}, not an integer bitmask")
            out.append(f"{name} {got}, needs bits {mask} set: check the autopilot has {name} (integer) and answers "
                       f"PARAM_REQUEST_READ")
        elif have & mask != mask:
            out.append(f"{name} reads {have}, needs bits {mask} set: set {name} to {have | mask} on the autopilot")
    return tuple(out)


def actions(params: Mapping[str, float], types: Mapping[str, int], absolute: Mapping[str, float],
            bits: Mapping[str, int]) -> tuple[tuple, ...]:
    """The messages that move the vehicle towards the requirements: ``("set", name, value, type)``
    and ``("read", name)``. An absolute value is written (its echo is the read-back); a bit
    requirement is read until its current value is known, then written as ``value | bits`` and
    read back. Nothing for what already matches."""
    out: list[tuple] = []
    for name, want in absolute.items():
        if not matches(params.get(name), types.get(name), want):
            out.append(("set", name, float(want), types.get(name, PARAM_REAL32)))
    for name, mask in bits.items():
        have = _int_of(params.get(name), types.get(name))
        if have is None:
            out.append(("read", name))
        elif have & mask != mask:
            out += [("set", name, float(have | mask), types[name]), ("read", name)]
    return tuple(out)
