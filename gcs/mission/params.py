"""The autopilot parameters a mission relies on, and what to do about them. Pure.

Three kinds of requirement come from the vehicle file: ``autopilot_params``, absolute values
(``GUID_TIMEOUT: 0.5``), written and read back; ``autopilot_bits``, bits that must be set
in a bitmask parameter whose other bits are the user's (``GUID_OPTIONS: 8``): read first, then
written as ``value | bits``, then read back; and ``autopilot_checks``, parameters the ground
station depends on but must not change behind the operator's back (``DISARM_DELAY``, the
rotor run-up times, the attitude controller's limits): read, and refused with the fix named
when out of range. Values from PARAM_VALUE are compared by their MAV_PARAM_TYPE: an integer
type exactly, a REAL32 to float32 precision.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

from contract.ids import INTEGER_PARAM_TYPES, PARAM_REAL32
from contract.schema import ParamCheck

NO_CHECKS: Mapping[str, ParamCheck] = MappingProxyType({})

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
             bits: Mapping[str, int], checks: Mapping[str, ParamCheck] = NO_CHECKS) -> tuple[str, ...]:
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
    for name, chk in checks.items():
        have = params.get(name)
        if have is None:
            out.append(f"{name} not reported: check the autopilot has {name} and answers PARAM_REQUEST_READ "
                       f"({chk.why})")
        elif not math.isfinite(have) or not chk.allows(have):
            out.append(f"{name} reads {have:g}, needs {chk.describe()}: set {name} on the autopilot ({chk.why})")
    return tuple(out)


def actions(params: Mapping[str, float], types: Mapping[str, int], absolute: Mapping[str, float],
            bits: Mapping[str, int], checks: Mapping[str, ParamCheck] = NO_CHECKS) -> tuple[tuple, ...]:
    """The messages that move the vehicle towards the requirements: ``("set", name, value, type)``
    and ``("read", name)``. An absolute value is written (its echo is the read-back); a bit
    requirement is read until its current value is known, then written as ``value | bits`` and
    read back; a checked parameter is only read, until it has been reported (a value out of range
    is the operator's to fix). Nothing for what already matches."""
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
    out += [("read", name) for name in checks if name not in params]
    return tuple(out)


def runup_estimate_s(params: Mapping[str, float]) -> float | None:
    """How long the autopilot's rotor run-up estimate takes once the interlock engages, from the
    vehicle's own parameters: ArduPilot clamps the run-up time to at least the ramp time + 1 s
    (``AP_MotorsHeli_RSC::update_rotor_runup``). None when the vehicle has not reported
    H_RSC_RUNUP_TIME (not a traditional helicopter, or not read yet)."""
    runup = params.get("H_RSC_RUNUP_TIME")
    if runup is None or not math.isfinite(runup):
        return None
    ramp = params.get("H_RSC_RAMP_TIME", 0.0)
    return max(float(runup), (float(ramp) if math.isfinite(ramp) else 0.0) + 1.0)
