"""The heli rotor speed controller and spool logic, as ArduPilot's, as a pure step function.

Two ArduPilot pieces, run once per 400 Hz loop in the order the firmware runs them:

* ``AP_MotorsHeli::output_logic`` (libraries/AP_Motors/AP_MotorsHeli.cpp): the spool state
  machine SHUT_DOWN -> GROUND_IDLE -> SPOOLING_UP -> THROTTLE_UNLIMITED -> SPOOLING_DOWN. Armed
  with the motor interlock off, the desired state is forced to GROUND_IDLE; disarmed, to
  SHUT_DOWN. SPOOLING_UP becomes THROTTLE_UNLIMITED only once the run-up is complete, and
  SPOOLING_DOWN becomes GROUND_IDLE once the spool-down is complete.
* ``AP_MotorsHeli_RSC::output`` / ``update_rotor_ramp`` / ``update_rotor_runup``
  (libraries/AP_Motors/AP_MotorsHeli_RSC.cpp): in the ACTIVE control state (SPOOLING_UP or
  THROTTLE_UNLIMITED) the ramp output rises at dt / H_RSC_RAMP_TIME towards 1, otherwise it drops
  to 0 at once; the run-up *estimate* follows the ramp output at dt / runup, up and down, with
  runup = max(H_RSC_RAMP_TIME + 1, H_RSC_RUNUP_TIME, 1); the run-up is complete when both reach
  1, and no longer once the estimate falls below H_RSC_CRITICAL percent; the spool-down is
  complete when the estimate is 0.

The throttle the RSC sends to the governor (RC passthrough or governor setpoint, idle 0) is
the ramp output. No MAVLink message reports the run-up (``AP_MotorsHeli::
set_rotor_runup_complete`` only writes a dataflash log event).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class SpoolState(IntEnum):
    """AP_Motors::SpoolState (ordered as ArduPilot: ``> GROUND_IDLE`` means spinning up or flying)."""
    SHUT_DOWN = 0
    GROUND_IDLE = 1
    SPOOLING_UP = 2
    THROTTLE_UNLIMITED = 3
    SPOOLING_DOWN = 4


class DesiredSpool(IntEnum):
    """AP_Motors::DesiredSpoolState, what the flight mode asks for."""
    SHUT_DOWN = 0
    GROUND_IDLE = 1
    THROTTLE_UNLIMITED = 2


@dataclass(frozen=True, slots=True)
class RscState:
    spool: SpoolState = SpoolState.SHUT_DOWN
    ramp: float = 0.0              # _rotor_ramp_output, 0..1: the throttle sent to the governor
    runup: float = 0.0             # _rotor_runup_output, 0..1: the rotor speed estimate
    runup_complete: bool = False   # _runup_complete

    @property
    def spooldown_complete(self) -> bool:
        return self.runup <= 0.0

    @property
    def active(self) -> bool:
        """The RSC's ROTOR_CONTROL_ACTIVE (AP_MotorsHeli::get_rotor_control_state)."""
        return self.spool in (SpoolState.SPOOLING_UP, SpoolState.THROTTLE_UNLIMITED)


def output_logic(spool: SpoolState, armed: bool, interlock: bool, desired: DesiredSpool,
                 runup_complete: bool, spooldown_complete: bool) -> SpoolState:
    """``AP_MotorsHeli::output_logic``: the next spool state."""
    if not armed:
        return SpoolState.SHUT_DOWN
    if not interlock:
        desired = DesiredSpool.GROUND_IDLE
    if spool is SpoolState.SHUT_DOWN:
        return SpoolState.GROUND_IDLE if desired is not DesiredSpool.SHUT_DOWN else spool
    if spool is SpoolState.GROUND_IDLE:
        if desired is DesiredSpool.SHUT_DOWN:
            return SpoolState.SHUT_DOWN
        return SpoolState.SPOOLING_UP if desired is DesiredSpool.THROTTLE_UNLIMITED else spool
    if spool is SpoolState.SPOOLING_UP:
        if desired is not DesiredSpool.THROTTLE_UNLIMITED:
            return SpoolState.SPOOLING_DOWN
        return SpoolState.THROTTLE_UNLIMITED if runup_complete else spool
    if spool is SpoolState.THROTTLE_UNLIMITED:
        return spool if desired is DesiredSpool.THROTTLE_UNLIMITED else SpoolState.SPOOLING_DOWN
    # SPOOLING_DOWN
    if desired is DesiredSpool.THROTTLE_UNLIMITED:
        return SpoolState.SPOOLING_UP
    return SpoolState.GROUND_IDLE if spooldown_complete else spool


def effective_runup_time_s(ramp_time_s: float, runup_time_s: float) -> float:
    """``update_rotor_runup``: runup = max(ramp + 1, runup), at least 1 s (both INT8 seconds)."""
    return max(1.0, max(ramp_time_s + 1.0, runup_time_s))


def rsc_step(st: RscState, ramp_time_s: float, runup_time_s: float, critical_pct: float, dt_s: float) -> RscState:
    """``AP_MotorsHeli_RSC::output`` for the state's control state: ramp, then run-up estimate."""
    ramp_time = ramp_time_s if ramp_time_s > 0 else 1.0          # update_rotor_ramp's sanity check
    if st.active:
        ramp = min(1.0, st.ramp + dt_s / ramp_time)
    else:
        ramp = 0.0                                               # "ramping down happens instantly"
    inc = dt_s / effective_runup_time_s(ramp_time_s, runup_time_s)
    runup = min(ramp, st.runup + inc) if st.runup < ramp else max(ramp, st.runup - inc)
    complete = st.runup_complete or (ramp >= 1.0 and runup >= 1.0)
    if complete and runup < critical_pct / 100.0:                # rotor_speed_above_critical()
        complete = False
    return RscState(st.spool, ramp, runup, complete)


def motors_step(st: RscState, armed: bool, interlock: bool, desired: DesiredSpool, ramp_time_s: float,
                runup_time_s: float, critical_pct: float, dt_s: float) -> RscState:
    """One motors update (``AP_MotorsHeli::output``): spool logic on last step's flags, then the RSC."""
    spool = output_logic(st.spool, armed, interlock, desired, st.runup_complete, st.spooldown_complete)
    return rsc_step(RscState(spool, st.ramp, st.runup, st.runup_complete), ramp_time_s, runup_time_s, critical_pct, dt_s)
