"""Arming and disarming as ArduCopter heli: refusal texts (AP_Arming_Copter::run_pre_arm_checks,
AP_Arming::check_failed), the EKF wait, the 30 s PreArm cadence (AP_Arming_Copter::update),
the disarm rules (AP_Arming_Copter::disarm), DISARM_DELAY (motors.cpp auto_disarm_check) and
LAND's own disarm (ModeLand::nogps_run)."""
from __future__ import annotations

import pytest

from contract.ids import LAND, STABILIZE
from contract.mav import mavlink
from emulator_helpers import ARM, MAV, Sim, autopilot, command, interlock, setpoint, wire
from sitl.autopilot.emulator import PARAM_TYPES

FAILED, ACCEPTED = mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_ACCEPTED


def arm_texts(sim):
    return [x for x in sim.texts() if x.startswith(("Arm", "PreArm"))]


def test_interlock_high_refuses_arming_with_ardupilots_text():
    ap = autopilot(ekf_ready_s=0.0)
    sim = Sim(ap)
    sim.step([interlock(True), command(ARM, 1)])
    assert not ap.armed
    assert arm_texts(sim) == ["Arm: Motor Interlock Enabled"]
    crit = [m for m in sim.out if m.get_type() == "STATUSTEXT" and m.text.startswith("Arm")]
    assert all(m.severity == mavlink.MAV_SEVERITY_CRITICAL for m in crit)
    assert (ARM, FAILED) in sim.acks()


def test_arming_is_refused_until_the_ekf_is_ready_then_allowed():
    ap = autopilot(ekf_ready_s=20.0)
    sim = Sim(ap)
    sim.run_until(3.0)
    sim.step([command(ARM, 1)])
    assert not ap.armed and sim.acks()[-1] == (ARM, FAILED)
    assert arm_texts(sim) == ["Arm: Need Alt Estimate", "Arm: AHRS: EKF3 not started"]
    sim.run_until(20.5)
    sim.step([command(ARM, 1)])
    assert ap.armed and sim.acks()[-1] == (ARM, ACCEPTED)
    assert "Arming motors" in sim.texts()


def test_stabilize_needs_no_alt_estimate():
    ap = autopilot(mode=STABILIZE, ekf_ready_s=20.0)
    sim = Sim(ap)
    sim.step([command(ARM, 1)])
    assert arm_texts(sim) == ["Arm: AHRS: EKF3 not started"]


def test_prearm_texts_every_30_s_from_15_s_while_disarmed_and_failing():
    ap = autopilot(ekf_ready_s=100.0)
    sim = Sim(ap)
    sim.run_until(80.0)
    pre = [(round(sim.out.index(m) and 0), m.text) for m in sim.out if m.get_type() == "STATUSTEXT"
           and m.text.startswith("PreArm")]
    assert [t for _, t in pre] == ["PreArm: Need Alt Estimate", "PreArm: AHRS: EKF3 not started"] * 3   # 15, 45, 75 s
    ap2 = autopilot(ekf_ready_s=0.0)
    sim2 = Sim(ap2)
    sim2.run_until(50.0)
    assert arm_texts(sim2) == []                                   # passing: nothing to say


def test_sys_status_prearm_bit_follows_the_checks():
    ap = autopilot(ekf_ready_s=5.0)
    sim = Sim(ap)
    sim.run_until(2.0)
    bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    from sitl.physics.world import Battery
    assert not ap.sensor_status_flags(Battery())[2] & bit
    sim.run_until(6.0)
    assert ap.sensor_status_flags(Battery())[2] & bit


def test_force_arm_skips_the_interlock_check():
    ap = autopilot(ekf_ready_s=0.0)
    sim = Sim(ap)
    sim.step([interlock(True), command(ARM, 1, 2989)])
    assert ap.armed


def armed_in_the_air(**kw):
    """Armed, interlock up, run-up done, hovering 1 m up."""
    ap = autopilot(ekf_ready_s=0.0, **kw)
    sim = Sim(ap)
    sim.step([command(ARM, 1), interlock(True)])
    sim.run_until(16.0, lambda t: [setpoint(0.8, t)] if round(t * 1000) % 20 == 0 else [])
    assert not ap.landed and sim.h > 1.0
    return ap, sim


def test_plain_disarm_in_flight_fails_silently_and_force_disarm_works():
    ap, sim = armed_in_the_air()
    n = len(sim.texts())
    sim.step([command(ARM, 0)])
    assert ap.armed and sim.acks()[-1] == (ARM, FAILED) and sim.texts()[n:] == []
    sim.step([command(ARM, 0, 21196)])
    assert not ap.armed and sim.acks()[-1] == (ARM, ACCEPTED)
    sim.step([command(ARM, 0)])
    assert sim.acks()[-1] == (ARM, ACCEPTED)                   # already disarmed


def test_guided_landed_with_interlock_high_never_auto_disarms():
    """A heli in GUIDED with the interlock high keeps its rotor at THROTTLE_UNLIMITED on the
    ground (make_safe_ground_handling(true)): the DISARM_DELAY timer never runs."""
    ap = autopilot(ekf_ready_s=0.0)
    sim = Sim(ap)
    sim.step([command(ARM, 1), interlock(True)])
    sim.run_until(60.0, lambda t: [setpoint(0.0, t)] if round(t * 1000) % 20 == 0 else [])
    assert ap.armed and ap.landed


def test_interlock_low_on_the_ground_disarms_after_spooldown_plus_disarm_delay():
    ap = autopilot(ekf_ready_s=0.0)
    sim = Sim(ap)
    sim.step([command(ARM, 1), interlock(True)])
    sim.run_until(15.0, lambda t: [setpoint(0.0, t)] if round(t * 1000) % 20 == 0 else [])
    sim.step([interlock(False)])
    sim.run_until(15.0 + 10.0 + 9.9)      # 10 s run-up estimate down to 0, then DISARM_DELAY 10 s
    assert ap.armed
    sim.run_until(15.0 + 10.0 + 10.2)
    assert not ap.armed and "Disarming motors" in sim.texts()


@pytest.mark.parametrize("delay", [0, 3])
def test_disarm_delay_parameter(delay):
    ap = autopilot(ekf_ready_s=0.0, params={"DISARM_DELAY": delay})
    assert PARAM_TYPES["DISARM_DELAY"] == mavlink.MAV_PARAM_TYPE_INT8
    sim = Sim(ap)
    sim.step([command(ARM, 1)])          # interlock never raised: rotor at ground idle
    sim.run_until(delay + 0.5 if delay else 30.0)
    assert ap.armed == (delay == 0)


def test_land_disarms_itself_once_landed_and_spooled_down():
    """ModeLand::nogps_run disarms when land_complete and the spool state is GROUND_IDLE; on the
    ground LAND asks for GROUND_IDLE even with the interlock high, so that takes the run-up
    estimate's spool-down (H_RSC_RUNUP_TIME) after touchdown."""
    ap, sim = armed_in_the_air()
    sim.step([wire(MAV.set_mode_encode(1, 1, LAND))])
    landed_at = disarmed_at = None
    while sim.t < 40.0 and disarmed_at is None:
        sim.step()
        if landed_at is None and ap.landed:
            landed_at = sim.t
        if not ap.armed:
            disarmed_at = sim.t
    assert landed_at is not None and disarmed_at is not None and sim.h == 0.0
    assert disarmed_at - landed_at == pytest.approx(10.0, abs=0.05)     # the run-up estimate's spool-down
    assert "Disarming motors" in sim.texts()
