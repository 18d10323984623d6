"""Arming checks as ArduCopter (heli) runs them, as pure functions of the vehicle's state.

``AP_Arming_Copter::run_pre_arm_checks`` (ArduCopter/AP_Arming_Copter.cpp) first checks the
motor interlock and the motors (``AP_MotorsHeli::arming_checks``) and stops there if either
fails; otherwise it runs the rest with ``&`` (every failure reported): of those the emulator
models the EKF's, ``alt_checks`` ("Need Alt Estimate", in a mode without manual throttle) and
``mandatory_position_checks`` ("AHRS: " + the AHRS's reason; EKF3 says "EKF3 not started"
until it runs). ``AP_Arming::check_failed`` prefixes "Arm: " while an arm command runs the
checks and "PreArm: " when ``AP_Arming_Copter::update`` (1 Hz) displays them, which it does every
``PREARM_DISPLAY_PERIOD`` (30) seconds while disarmed, its counter starting at 15, so first at
15 s after boot. Every such text is MAV_SEVERITY_CRITICAL.
"""
from __future__ import annotations

PREARM_DISPLAY_PERIOD_S = 30     # AP_Arming.cpp PREARM_DISPLAY_PERIOD
PREARM_FIRST_DISPLAY_S = 15      # AP_Arming_Copter::update: pre_arm_display_counter = PERIOD / 2
ARMING_DELAY_S = 2.0             # ArduCopter/config.h ARMING_DELAY_SEC: no interlock for 2 s after arming
FORCE_ARM_MAGIC = (2989, 21196)  # AP_Arming magic_force_arm_value, magic_force_arm_disarm_value


def motors_failures(params) -> list[str]:
    """``AP_MotorsHeli::arming_checks`` (the one the emulator can fail), as "Motors: %s"."""
    if params["H_RSC_RUNUP_TIME"] <= params["H_RSC_RAMP_TIME"]:
        return ["Motors: H_RUNUP_TIME too small"]
    return []


def prearm_failures(interlock_switch: bool, ekf_ready: bool, manual_throttle: bool, params) -> list[str]:
    """The failing checks, in ArduPilot's order, without their "Arm: "/"PreArm: " prefix."""
    first = ["Motor Interlock Enabled"] if interlock_switch else []   # using_interlock: always, heli
    first += motors_failures(params)
    if first:
        return first                        # run_pre_arm_checks returns before the other checks
    out = []
    if not ekf_ready:
        if not manual_throttle:
            out.append("Need Alt Estimate")              # AP_Arming_Copter::alt_checks
        out.append("AHRS: EKF3 not started")             # mandatory_position_checks, AP_AHRS_NavEKF3::pre_arm_check
    return out


def forced(param2: float) -> bool:
    """Force-arm: ``handle_command_component_arm_disarm`` then runs only the mandatory checks."""
    return int(round(param2)) in FORCE_ARM_MAGIC


def mandatory_failures(ekf_ready: bool, manual_throttle: bool) -> list[str]:
    """``AP_Arming_Copter::mandatory_checks``: position and altitude checks still run when forced."""
    return prearm_failures(False, ekf_ready, manual_throttle, {"H_RSC_RUNUP_TIME": 1, "H_RSC_RAMP_TIME": 0})
