"""The rotor speed controller's run-up estimate and the take-off it gates, as ArduPilot's
(AP_MotorsHeli_RSC::update_rotor_runup, AP_MotorsHeli::output_logic, ModeGuided::angle_control_run)."""
from __future__ import annotations

import pytest

from emulator_helpers import ARM, Sim, autopilot, command, interlock, setpoint
from sitl.autopilot.emulator import DEFAULT_PARAMS, GROUND_IDLE_COLLECTIVE, PARAM_TYPES
from sitl.autopilot.rsc import DesiredSpool, RscState, SpoolState, effective_runup_time_s, motors_step
from contract.mav import mavlink


def test_rsc_defaults_are_ardupilots_and_int8():
    assert DEFAULT_PARAMS["H_RSC_RAMP_TIME"] == 1 and DEFAULT_PARAMS["H_RSC_RUNUP_TIME"] == 10
    assert PARAM_TYPES["H_RSC_RAMP_TIME"] == PARAM_TYPES["H_RSC_RUNUP_TIME"] == mavlink.MAV_PARAM_TYPE_INT8


def test_the_airframe_does_not_seed_the_runup_parameter():
    """The airframe's physical spool time (3 s) is the world's truth; H_RSC_RUNUP_TIME is the owner's."""
    ap = autopilot()
    assert ap.params["H_RSC_RUNUP_TIME"] == 10.0


@pytest.mark.parametrize("ramp, runup, expect", [(1, 10, 10.0), (5, 3, 6.0), (0, 0, 1.0), (2, 3, 3.0)])
def test_runup_time_is_clamped_to_ramp_plus_one(ramp, runup, expect):
    assert effective_runup_time_s(ramp, runup) == expect


def step_until_complete(ramp, runup, dt=1e-3, limit=30.0):
    st, t = RscState(), 0.0
    ramps = []
    while not st.runup_complete and t < limit:
        st = motors_step(st, True, True, DesiredSpool.THROTTLE_UNLIMITED, ramp, runup, 50, dt)
        t += dt
        ramps.append((t, st.ramp))
    return st, t, ramps


@pytest.mark.parametrize("ramp, runup", [(1, 10), (3, 5), (5, 3)])
def test_runup_completes_after_the_effective_runup_time(ramp, runup):
    st, t, ramps = step_until_complete(ramp, runup)
    assert st.runup_complete
    # one step of the state machine (SHUT_DOWN -> GROUND_IDLE -> SPOOLING_UP) before the ramp starts
    assert t == pytest.approx(effective_runup_time_s(ramp, runup) + 2e-3, abs=2e-3)
    t_full = next(t for t, r in ramps if r >= 1.0)
    assert t_full == pytest.approx(ramp + 2e-3, abs=2e-3)     # the throttle ramps over H_RSC_RAMP_TIME


def test_interlock_low_drops_the_ramp_at_once_and_the_estimate_clears_below_critical():
    st, _, _ = step_until_complete(1, 10)
    st = motors_step(st, True, False, DesiredSpool.THROTTLE_UNLIMITED, 1, 10, 50, 1e-3)
    assert st.ramp == 0.0 and st.spool is SpoolState.SPOOLING_DOWN and st.runup_complete
    for _ in range(5100):                   # 10 s run-up: below 50 % after 5 s
        st = motors_step(st, True, False, DesiredSpool.THROTTLE_UNLIMITED, 1, 10, 50, 1e-3)
    assert not st.runup_complete and st.runup < 0.5


def test_takeoff_waits_for_the_runup_then_is_released():
    """Armed at 2 s, interlock raised at once, a climb demand from the start: the heli stays on
    the ground at ground-idle collective with zero cyclic until the run-up completes
    (2 s arming delay + 10 s run-up = 14 s), then climbs; the physical rotor follows the ramp."""
    ap = autopilot(ekf_ready_s=2.0)
    sim = Sim(ap, 2.0)
    sim.step([command(ARM, 1), interlock(True)])
    assert ap.armed
    held = sim.run_until(13.9, lambda t: [setpoint(0.8, t)] if round(t * 1000) % 20 == 0 else [])
    assert all(c.collective == GROUND_IDLE_COLLECTIVE and c.roll_cyclic == c.pitch_cyclic == 0.0 for _, c in held)
    assert sim.h == 0.0 and ap.landed
    throttle_at_5 = [c.throttle for t, c in held if abs(t - 4.5) < 1e-6][0]
    assert throttle_at_5 == pytest.approx(0.5, abs=0.01)   # interlock engaged at 4 s, 1 s ramp
    flown = sim.run_until(16.0, lambda t: [setpoint(0.8, t)] if round(t * 1000) % 20 == 0 else [])
    release = next(t for t, c in flown if c.collective > GROUND_IDLE_COLLECTIVE)
    assert release == pytest.approx(14.0, abs=0.01)
    assert not ap.landed and sim.h > 0.1
    assert not any("run-up" in x.lower() for x in sim.texts())     # ArduPilot reports it in its log only


def test_no_takeoff_with_the_interlock_low():
    ap = autopilot(ekf_ready_s=0.0)
    sim = Sim(ap)
    sim.step([command(ARM, 1)])
    cs = sim.run_until(20.0, lambda t: [setpoint(1.0, t)] if round(t * 1000) % 20 == 0 else [])
    assert all(c.collective == GROUND_IDLE_COLLECTIVE for _, c in cs[:-1] if _ < 9.9)
    assert sim.h == 0.0


def test_arming_with_runup_not_above_ramp_is_refused():
    ap = autopilot(ekf_ready_s=0.0, params={"H_RSC_RUNUP_TIME": 1, "H_RSC_RAMP_TIME": 1})
    sim = Sim(ap)
    sim.step([command(ARM, 1)])
    assert not ap.armed
    assert [x for x in sim.texts() if x.startswith("Arm")] == ["Arm: Motors: H_RUNUP_TIME too small"]
    assert sim.acks() == [(ARM, mavlink.MAV_RESULT_FAILED)]
