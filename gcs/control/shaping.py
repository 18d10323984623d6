"""The vehicle's attitude input shaping, as the ground station models it on the pitch axis.

An ArduPilot vehicle does not fly the attitude it is sent: ``AC_AttitudeControl::input_quaternion``
moves an attitude *target* towards it (``input_shaping_angle``, ``sqrt_controller`` in
libraries/AP_Math/control.cpp, mid-2025 form) and its rate loop tracks that target, with the
target's angular velocity fed forward. The flare planner and the brake predict the pitch
response through this shaping (gcs/control/flare.py); docs/control.md, "Shaped attitude
response", has the equations.

The shaping parameters are the vehicle's own. :class:`AttitudeShaping`'s defaults are ArduPilot's
firmware defaults (AC_AttitudeControl.cpp, Copter); :meth:`AttitudeShaping.from_params` takes
values read off a vehicle, in ArduPilot's units.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from contract.shaping import input_shaping_angle

_CDEG = math.pi / 18000.0


@dataclass(frozen=True, slots=True)
class AttitudeShaping:
    """Pitch-axis shaping of the attitude target, SI units.

    Defaults, ArduPilot's (AC_AttitudeControl.cpp ``var_info``): ``ATC_INPUT_TC`` 0.15 s,
    ``ATC_ACCEL_P_MAX`` 110000 cdeg/s^2 (1100 deg/s^2), ``ATC_RATE_P_MAX`` 0 (no limit),
    ``ATC_RATE_FF_ENAB`` 1 (shaping on; 0: the target is the command)."""
    input_tc_s: float = 0.15
    accel_max_rad_s2: float = 110000.0 * _CDEG
    rate_max_rad_s: float = 0.0          # 0: unlimited
    enabled: bool = True

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> AttitudeShaping:
        """From the vehicle's parameters in ArduPilot's units: ``ATC_INPUT_TC`` (s),
        ``ATC_ACCEL_P_MAX`` (cdeg/s^2), ``ATC_RATE_P_MAX`` (deg/s), ``ATC_RATE_FF_ENAB`` (0/1).
        A parameter missing from the mapping keeps its default."""
        d = cls()
        return cls(float(params.get("ATC_INPUT_TC", d.input_tc_s)),
                   float(params["ATC_ACCEL_P_MAX"]) * _CDEG if "ATC_ACCEL_P_MAX" in params else d.accel_max_rad_s2,
                   math.radians(float(params["ATC_RATE_P_MAX"])) if "ATC_RATE_P_MAX" in params else d.rate_max_rad_s,
                   int(params["ATC_RATE_FF_ENAB"]) != 0 if "ATC_RATE_FF_ENAB" in params else d.enabled)


def shaped_rate(error_rad: float, rate_rad_s: float, s: AttitudeShaping, dt_s: float) -> float:
    """The target's new angular velocity (the contract's ``input_shaping_angle``): the sqrt
    controller on the error from target to command with p = 1/TC, capped at the rate limit,
    slewed at the acceleration limit."""
    return input_shaping_angle(error_rad, s.input_tc_s, s.accel_max_rad_s2, rate_rad_s, s.rate_max_rad_s, dt_s)
