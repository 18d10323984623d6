"""What an attitude target means to an ArduPilot vehicle: its input shaping law, one axis.

SET_ATTITUDE_TARGET does not set the attitude an ArduPilot vehicle flies. ``AC_AttitudeControl``
moves an attitude *target* towards the command with ``input_shaping_angle`` and
``sqrt_controller`` (libraries/AC_AttitudeControl/AC_AttitudeControl.cpp and
libraries/AP_Math/control.cpp, mid-2025 form) and its rate loop tracks that target. This law is
part of the message's meaning, so it lives here: the emulator implements it
(sitl/autopilot/attitude.py) and the flare planner predicts with it (gcs/control/shaping.py).
The parameters (``ATC_INPUT_TC``, ``ATC_ACCEL_x_MAX``, ``ATC_RATE_x_MAX``) are the vehicle's own.

Both functions are compiled (numba, cached on disk): the flare planner's compiled pitch
prediction calls them in its inner loop; from Python they are called as ordinary functions.
"""
from __future__ import annotations

import math

import numba


@numba.njit(cache=True, error_model="numpy")
def sqrt_controller(error: float, p: float, accel_max: float, dt_s: float) -> float:
    """``sqrt_controller``: p e near zero, sqrt(2 a (|e| - a/2p^2)) beyond a/p^2, never more
    than |e|/dt (no overshoot within one step)."""
    if accel_max <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * accel_max * abs(error)), error)
    else:
        linear = accel_max / (p * p)
        if error > linear:
            rate = math.sqrt(2.0 * accel_max * (error - 0.5 * linear))
        elif error < -linear:
            rate = -math.sqrt(2.0 * accel_max * (-error - 0.5 * linear))
        else:
            rate = error * p
    if dt_s > 0.0:
        lim = abs(error) / dt_s
        rate = max(-lim, min(lim, rate))
    return rate


@numba.njit(cache=True, error_model="numpy")
def input_shaping_angle(error: float, input_tc_s: float, accel_max: float, target_rate: float,
                        rate_max: float, dt_s: float) -> float:
    """``AC_AttitudeControl::input_shaping_angle`` with no desired rate (SET_ATTITUDE_TARGET's
    body rates are ignored): the target's new angular velocity on one axis, from the error
    ``error`` (rad) between target and command: the sqrt controller with p = 1/TC, capped at
    ``rate_max`` (0: none), slewed at ``accel_max`` (``input_shaping_ang_vel``, 0: none)."""
    desired = sqrt_controller(error, 1.0 / max(input_tc_s, 0.01), accel_max, dt_s)
    if rate_max > 0.0:
        desired = max(-rate_max, min(rate_max, desired))
    if accel_max > 0.0:
        step = accel_max * dt_s
        desired = max(target_rate - step, min(target_rate + step, desired))
    return desired
