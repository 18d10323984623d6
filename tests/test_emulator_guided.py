"""GUIDED_NOGPS as ArduCopter: GUID_TIMEOUT levels at the target yaw and holds altitude
(ModeGuided::angle_control_run), commands from any ground station (GCS_MAVLINK::accept_packet),
no time_boot_ms ordering (handle_message_set_attitude_target), the GCS failsafe on
MAV_GCS_SYSID's heartbeat only (events.cpp failsafe_gcs_check)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation
from contract.ids import LAND
from contract.mav import mavlink
from emulator_helpers import ARM, Sim, autopilot, command, heartbeat, interlock, setpoint
from sitl.autopilot.emulator import DEFAULT_PARAMS, LOOP_PERIOD_S, PARAM_TYPES


def flying(thrust=0.8, **kw):
    ap = autopilot(ekf_ready_s=0.0, **kw)
    sim = Sim(ap)
    sim.step([command(ARM, 1), interlock(True)])
    sim.run_until(16.0, lambda t: [setpoint(thrust, t)] if round(t * 1000) % 20 == 0 else [])
    assert not ap.landed and sim.h > 1.0
    return ap, sim


@pytest.mark.parametrize("options", [0.0, 8.0])
def test_timeout_levels_at_the_target_yaw_and_holds_altitude(options):
    ap, sim = flying(0.8 if options == 0 else 0.62, params={"GUID_OPTIONS": options})
    q = q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.7, 0.1, 0.05]))
    thrust = 0.6 if options == 0 else 0.58              # a slow climb, then no more setpoints
    sim.run_until(18.0, lambda t: [setpoint(thrust, t, q=q)] if round(t * 1000) % 20 == 0 else [])
    n_texts = len(sim.texts())
    cs = sim.run_until(30.0)                      # no setpoint for 12 s: GUID_TIMEOUT 3 s
    late = [c for t, c in cs if t > 27.0]          # the PI climb loop settled
    assert ap.armed and ap.mode != LAND and not ap.landed
    yaw_target = math.atan2(ap.last_rot_cmd[1, 0], ap.last_rot_cmd[0, 0])
    # the shaped target's yaw when the setpoints stopped (it was still closing on 0.7)
    assert yaw_target == pytest.approx(0.7, abs=1e-2)
    roll, pitch, _ = Rotation.from_matrix(ap.last_rot_cmd).as_euler("ZYX")[::-1]
    assert roll == pytest.approx(math.radians(ap.params["ATC_HOVR_ROL_TRM"] / 100.0), abs=1e-6) and abs(pitch) < 1e-6
    assert abs(sim.vd) < 0.02                     # altitude held, even after a thrust session
    assert all(abs(c.collective - late[0].collective) < 0.01 for c in late)
    assert sim.texts()[n_texts:] == []            # ArduPilot says nothing


def test_guid_timeout_default_and_type():
    assert DEFAULT_PARAMS["GUID_TIMEOUT"] == 3.0 and PARAM_TYPES["GUID_TIMEOUT"] == mavlink.MAV_PARAM_TYPE_REAL32


def test_any_ground_station_may_command():
    ap = autopilot(ekf_ready_s=0.0)
    sim = Sim(ap)
    sim.step([heartbeat(255), heartbeat(42)])
    sim.step([command(ARM, 1, src=42)])
    assert ap.armed and sim.acks()[-1] == (ARM, mavlink.MAV_RESULT_ACCEPTED)
    sim.step([setpoint(0.5, sim.t, src=77)])
    assert ap.accepted_setpoints == 1
    assert not hasattr(ap, "foreign_commands")


def test_rc_override_counts_only_from_mav_gcs_sysid():
    ap = autopilot(ekf_ready_s=0.0)
    override = lambda src: __import__("emulator_helpers").wire(  # noqa: E731
        __import__("emulator_helpers").MAV.rc_channels_override_encode(1, 1, 0, 0, 0, 0, 0, 0, 0, 2000), src)
    ap.handle(override(42), 0.0)
    assert not ap.interlock_high
    ap.handle(override(255), 0.0)
    assert ap.interlock_high


def test_a_restarted_ground_stations_setpoints_are_accepted():
    ap = autopilot(ekf_ready_s=0.0)
    ap.handle(setpoint(0.5, 10.0, time_boot_ms=60_000), 10.0)
    ap.handle(setpoint(0.6, 10.1, time_boot_ms=5), 10.1)        # restarted: time_boot_ms from 0
    ap.handle(setpoint(0.7, 10.2, time_boot_ms=5), 10.2)        # and a duplicate stamp
    assert ap.accepted_setpoints == 3 and ap.setpoint.thrust == pytest.approx(0.7)


def test_gcs_failsafe_is_off_by_default():
    ap, sim = flying()
    sim.step([heartbeat(255)])
    sim.run_until(40.0, lambda t: [setpoint(0.5, t)] if round(t * 1000) % 20 == 0 else [])
    assert ap.mode != LAND and "GCS Failsafe" not in sim.texts()


def test_gcs_failsafe_lands_on_mav_gcs_sysid_heartbeat_loss_only():
    ap, sim = flying(params={"FS_GCS_ENABLE": 1})
    assert PARAM_TYPES["FS_GCS_ENABLE"] == mavlink.MAV_PARAM_TYPE_INT8
    assert PARAM_TYPES["MAV_GCS_SYSID"] == mavlink.MAV_PARAM_TYPE_INT16
    sim.step([heartbeat(255)])
    t0 = sim.t
    # another ground station's heartbeats do not feed the failsafe
    sim.run_until(t0 + 4.9, lambda t: ([setpoint(0.5, t)] if round(t * 1000) % 20 == 0 else [])
                  + ([heartbeat(42)] if round(t * 1000) % 1000 == 0 else []))
    assert ap.mode != LAND
    sim.run_until(t0 + 5.2, lambda t: [setpoint(0.5, t)] if round(t * 1000) % 20 == 0 else [])
    assert ap.mode == LAND and "GCS Failsafe" in sim.texts()
    sim.step([heartbeat(255)])
    sim.run_until(sim.t + LOOP_PERIOD_S)       # the next run of the 400 Hz loop
    assert "GCS Failsafe Cleared" in sim.texts()


def test_a_command_ack_is_addressed_to_the_commands_sender():
    ap = autopilot(ekf_ready_s=0.0)
    sim = Sim(ap)
    sim.step([command(ARM, 1, src=42)])
    acks = [m for m in sim.out if m.get_type() == "COMMAND_ACK"]
    assert (acks[-1].target_system, acks[-1].target_component) == (42, 190)


def test_the_control_loop_runs_at_400_hz():
    """ArduCopter's main loop (SCHED_LOOP_RATE 400): stepped every 1 ms, the emulator computes new
    servo demands on a 2.5 ms grid (2 or 3 steps apart, 400 a second) and holds them in between,
    so a setpoint handed over between loops acts at the next loop."""
    ap, sim = flying()
    q = q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, 0.3, 0.0]))
    t0 = sim.t
    cs = sim.run_until(t0 + 1.0, lambda t: [setpoint(0.8, t, q=q)] if round(t * 1000) % 20 == 0 else [])
    runs = [t for (t, c), (_, prev) in zip(cs[1:], cs) if c is not prev]     # a loop made new demands
    runs_all = [cs[0][0]] + runs
    gaps = {round(b - a, 6) for a, b in zip(runs_all, runs_all[1:])}
    assert gaps <= {0.002, 0.003} and len(runs) == pytest.approx(400, abs=2)
