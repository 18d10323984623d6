"""Parameters as ArduPilot has them: the emulator reports each parameter's real MAV_PARAM_TYPE,
stores an integer parameter as AP_Param::set_float does, defaults GUID_OPTIONS to 0 (thrust a
climb-rate demand) and reads thrust as collective with bit 3; ATTITUDE.yaw is in -pi..pi.
The ground station sets GUID_OPTIONS bit 3 by read-modify-write, keeping the other bits."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.app.runner import Runner
from gcs.io.link import VehicleLink, vehicle_event
from gcs.io.vehicle_events import VehicleStatus, fold_all
from gcs.mission.params import actions, matches, problems
from gcs.mission.sequencer import AbortReason, Phase, Request, SeqState, step
from contract.schema import FileError, ParamCheck
from gcs.mission.vehiclefile import load_vehicle
from conftest import ROOT
from sitl.autopilot.emulator import DEFAULT_PARAMS, GUIDED_NOGPS, PARAM_TYPES, Autopilot, stored_value
from sitl.physics.world import Battery

from test_sequencer import CFG, inp

MAV = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
I8, I16, I32, F32 = (mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT32,
                     mavlink.MAV_PARAM_TYPE_REAL32)
HOVER = 0.56


def wire(msg):
    return MAV.decode(bytearray(msg.pack(MAV)))


def autopilot(**params) -> Autopilot:
    """Armed in GUIDED_NOGPS with its EKF ready at boot: a vehicle that flies when airborne
    (on the ground it waits for the run-up: tests/test_emulator_rsc.py)."""
    ap = Autopilot(mavlink.MAVLink(None, srcSystem=1), hover_collective=HOVER, governed_rpm=2600.0, ekf_ready_s=0.0)
    ap.params.update(params)
    ap.handle(wire(MAV.set_mode_encode(1, 1, GUIDED_NOGPS)), 0.0)
    ap.handle(wire(MAV.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)), 0.0)
    assert ap.armed
    return ap


def param_values(ap) -> dict:
    out = {}
    for m in ap.telemetry(0.0, None, 0.0, Battery(), False):
        if m.get_type() == "PARAM_VALUE":
            out[m.param_id] = (m.param_value, m.param_type)
    return out


def param_set(ap, name, value):
    ap.handle(wire(MAV.param_set_encode(1, 1, name.encode(), value, F32)), 0.0)
    return param_values(ap)[name]


# ================================================================= emulator
@pytest.mark.parametrize("name, ptype", [("GUID_OPTIONS", I32), ("GUID_TIMEOUT", F32), ("H_RSC_RUNUP_TIME", I8),
                                         ("FRAME_CLASS", I8), ("SYSID_THISMAV", I16), ("ATC_ANG_PIT_P", F32),
                                         ("LAND_SPEED", I16), ("WPNAV_SPEED_UP", F32)])
def test_param_value_carries_the_real_type(name, ptype):
    ap = autopilot()
    ap.handle(wire(MAV.param_request_list_encode(1, 1)), 0.0)
    listed = param_values(ap)
    assert set(listed) == set(DEFAULT_PARAMS)
    assert listed[name][1] == ptype == PARAM_TYPES[name]
    ap.handle(wire(MAV.param_request_read_encode(1, 1, name.encode(), -1)), 0.0)
    assert param_values(ap)[name] == listed[name]


def test_guid_options_defaults_to_zero_as_ardupilot():
    assert DEFAULT_PARAMS["GUID_OPTIONS"] == 0.0 and not autopilot().thrust_is_collective


@pytest.mark.parametrize("sent, stored", [(9.0, 9.0), (8.999, 9.0), (2.6, 2.0), (2.995, 3.0), (-1.6, -1.0),
                                          (1e12, 2 ** 31 - 1)])
def test_integer_param_set_is_stored_as_ardupilot_does(sent, stored):
    """AP_Param::set_float: add 0.01 away from zero, clamp to the type's range, truncate."""
    ap = autopilot()
    assert param_set(ap, "GUID_OPTIONS", sent) == (pytest.approx(float(np.float32(stored))), I32)
    assert ap.params["GUID_OPTIONS"] == stored          # held as the integer; sent as its float cast


def test_int8_is_clamped_and_float_is_kept():
    ap = autopilot()
    assert param_set(ap, "H_RSC_RUNUP_TIME", 300.0) == (127.0, I8)
    assert param_set(ap, "GUID_TIMEOUT", 0.55)[0] == pytest.approx(0.55, abs=1e-7)
    assert ap.params["GUID_TIMEOUT"] == float(np.float32(0.55))
    assert stored_value(3.7, I8) == 3.0 and stored_value(3.7, F32) == pytest.approx(3.7)


def setpoint(ap, thrust, t_s=0.0):
    ms = int(round(t_s * 1000)) + 1
    q = [1.0, 0.0, 0.0, 0.0]
    ap.handle(wire(MAV.set_attitude_target_encode(ms, 1, 1, 0b111, q, 0.0, 0.0, 0.0, thrust)), t_s)


def fly_vertical(ap, thrust, seconds=5.0, on_ground=False) -> float:
    """A point-mass vertical flight at 1 ms under the emulator's collective (thrust linear in
    collective above 0.2, hover at HOVER); returns the final climb rate, m/s up."""
    g, vd = 9.80665, 0.0
    for k in range(int(seconds * 1000)):
        t = k * 1e-3
        if k % 20 == 0:
            setpoint(ap, thrust, t)
        c = ap.controls(t, np.eye(3), (0.0, 0.0, 0.0), np.array([0.0, 0.0, vd]), on_ground).collective
        vd += -g * ((c - 0.2) / (HOVER - 0.2) - 1.0) * 1e-3
    return -vd


def test_bit3_clear_thrust_half_holds_altitude():
    ap = autopilot()
    assert fly_vertical(ap, 0.5) == pytest.approx(0.0, abs=1e-6)
    assert ap.last_controls.collective == pytest.approx(HOVER)


def test_bit3_clear_thrust_one_climbs_at_wpnav_speed_up():
    ap = autopilot()
    assert ap.climb_rate_demand_m_s(1.0) == pytest.approx(2.5)     # WPNAV_SPEED_UP 250 cm/s
    assert ap.climb_rate_demand_m_s(0.0) == pytest.approx(-1.5)    # WPNAV_SPEED_DN 150 cm/s
    assert ap.climb_rate_demand_m_s(0.75) == pytest.approx(1.25)
    assert fly_vertical(ap, 1.0, seconds=10.0) == pytest.approx(2.5, abs=0.01)   # the PI loop settled
    assert fly_vertical(autopilot(), 0.0) == pytest.approx(-1.5, abs=0.01)


def test_bit3_clear_on_the_ground_stays_at_idle_until_a_climb():
    ap = autopilot()
    setpoint(ap, 0.5)
    assert ap.controls(0.001, np.eye(3), (0.0, 0.0, 0.0), np.zeros(3), True).collective == pytest.approx(0.2)


@pytest.mark.parametrize("options", [8.0, 9.0, 255.0])
def test_bit3_set_thrust_is_collective(options):
    ap = autopilot(GUID_OPTIONS=options)
    assert ap.thrust_is_collective
    setpoint(ap, 0.7)
    assert ap.controls(0.001, np.eye(3), (0.0, 0.0, 0.0), np.zeros(3), False).collective == pytest.approx(0.7)


@pytest.mark.parametrize("yaw", [0.0, 1.0, -1.0, math.pi - 1e-3, 3.5, 2 * math.pi - 0.1, -4.0, 7.0])
def test_attitude_yaw_is_wrapped_to_plus_minus_pi(yaw):
    ap = autopilot()
    ap.intervals_s["ATTITUDE"] = 0.01
    truth = SimpleNamespace(euler_rad=np.array([0.0, 0.0, yaw]), omega_frd_rad_s=np.zeros(3))
    att = [m for m in ap.telemetry(0.0, truth, 0.0, Battery(), False) if m.get_type() == "ATTITUDE"][0]
    assert -math.pi <= att.yaw <= math.pi
    assert math.cos(att.yaw) == pytest.approx(math.cos(yaw), abs=1e-6)
    assert math.sin(att.yaw) == pytest.approx(math.sin(yaw), abs=1e-6)


# ================================================================= ground station


def test_typed_comparison():
    assert matches(9.0, I32, 9) and not matches(9.0000005, I32, 9) and not matches(8.999, I32, 9)
    assert matches(float(np.float32(0.5)), F32, 0.5) and matches(float(np.float32(0.55)), F32, 0.55)
    assert not matches(0.501, F32, 0.5) and not matches(None, F32, 0.5) and not matches(math.nan, I32, 0)


def test_the_vehicle_file_asks_for_guid_options_bit_3():
    v = load_vehicle("vehicles/eolo-pro.yaml")
    assert dict(v.autopilot_bits) == {"GUID_OPTIONS": 8} and dict(v.autopilot_params) == {
        "GUID_TIMEOUT": 0.5, "FS_GCS_ENABLE": 5.0, "ATC_INPUT_TC": 0.05}


def test_bits_are_read_before_they_are_written():
    bits = {"GUID_OPTIONS": 8}
    assert actions({}, {}, {}, bits) == (("read", "GUID_OPTIONS"),)
    assert actions({"GUID_OPTIONS": 5.0}, {"GUID_OPTIONS": I32}, {}, bits) == (
        ("set", "GUID_OPTIONS", 13.0, I32), ("read", "GUID_OPTIONS"))
    assert actions({"GUID_OPTIONS": 13.0}, {"GUID_OPTIONS": I32}, {}, bits) == ()
    assert problems({"GUID_OPTIONS": 5.0}, {"GUID_OPTIONS": I32}, {}, bits) == (
        "GUID_OPTIONS reads 5, needs bits 8 set: set GUID_OPTIONS to 13 on the autopilot",)


class _Station:
    """What Runner._requests uses of a Runner: the vehicle status, the config and the link."""

    def __init__(self, params, bits, checks=None):
        self.vehicle = VehicleStatus()
        self.config = SimpleNamespace(vehicle_params=params, vehicle_bits=bits, vehicle_checks=checks or {})
        self.link = VehicleLink("udpin:127.0.0.1:0")
        self.sent = []
        self.link._send = self.sent.append


def preflight_params(ap, station, rounds=6):
    """The ground station's SET_PARAMS request against the emulator, round after round (each
    a 2 s retry in flight) until nothing is missing; returns what was sent in each round."""
    log = []
    for k in range(rounds):
        s = station.vehicle
        if not problems(s.params, s.param_types, station.config.vehicle_params, station.config.vehicle_bits,
                        station.config.vehicle_checks):
            break
        station.sent.clear()
        Runner._requests(station, [Request.SET_PARAMS], 2.0 * k)
        log.append([(m.get_type(), m.param_id, getattr(m, "param_value", None)) for m in station.sent])
        for m in station.sent:
            ap.handle(wire(m), 2.0 * k)
        replies = [vehicle_event(wire(m)) for m in ap.telemetry(2.0 * k, None, 0.0, Battery(), False)]
        station.vehicle = fold_all(station.vehicle, replies, 2.0 * k)
    return log


def test_ground_station_sets_guid_options_bit_3_keeping_the_users_bits():
    ap = autopilot(GUID_OPTIONS=1.0)          # the user's bit 0 (allow arming in guided)
    station = _Station({"GUID_TIMEOUT": 0.5}, {"GUID_OPTIONS": 8})
    log = preflight_params(ap, station)
    assert log[0] == [("PARAM_SET", "GUID_TIMEOUT", 0.5), ("PARAM_REQUEST_READ", "GUID_OPTIONS", None)]
    assert log[1] == [("PARAM_SET", "GUID_OPTIONS", 9.0), ("PARAM_REQUEST_READ", "GUID_OPTIONS", None)]
    assert len(log) == 2                      # read back: nothing missing after the second round
    assert ap.params["GUID_OPTIONS"] == 9.0 and ap.thrust_is_collective
    assert station.vehicle.param_types["GUID_OPTIONS"] == I32
    set_msg = wire(station.link.mav.param_set_encode(1, 1, b"GUID_OPTIONS", 9.0, I32))
    assert set_msg.param_type == I32          # PARAM_SET carries the type the vehicle reported


def test_ground_station_leaves_guid_options_alone_when_bit_3_is_set():
    ap = autopilot(GUID_OPTIONS=12.0)
    station = _Station({}, {"GUID_OPTIONS": 8})
    log = preflight_params(ap, station)
    assert log == [[("PARAM_REQUEST_READ", "GUID_OPTIONS", None)]] and ap.params["GUID_OPTIONS"] == 12.0


def test_a_vehicle_that_keeps_bit_3_clear_fails_preflight_naming_the_fix():
    ap = autopilot(GUID_OPTIONS=1.0)
    handle = ap.handle
    ap.handle = lambda msg, t: None if msg.get_type() == "PARAM_SET" else handle(msg, t)   # PARAM_SET lost
    station = _Station({}, {"GUID_OPTIONS": 8})
    preflight_params(ap, station)
    s = station.vehicle
    missing = problems(s.params, s.param_types, {}, {"GUID_OPTIONS": 8})
    assert missing == ("GUID_OPTIONS reads 1, needs bits 8 set: set GUID_OPTIONS to 9 on the autopilot",)
    st, _ = step(SeqState(), inp(0.0, guided=True, params_ok=False, params_missing=missing), CFG)
    st, out = step(st, inp(CFG.preflight_timeout_s + 0.01, guided=True, params_ok=False, params_missing=missing), CFG)
    assert st.phase is Phase.DONE and st.abort_reason is AbortReason.PREFLIGHT
    assert st.preflight_failure == f"vehicle_params ({missing[0]})"
    assert "ARM" not in [p for p, _ in st.phases]


def test_an_unreadable_bitmask_names_the_parameter():
    assert problems({}, {}, {}, {"GUID_OPTIONS": 8}) == (
        "GUID_OPTIONS not reported, needs bits 8 set: check the autopilot has GUID_OPTIONS (integer) and answers "
        "PARAM_REQUEST_READ",)


RUNUP = ParamCheck(1.0, 60.0, (), "the take-off waits for the run-up estimate")
DELAY = ParamCheck(5.0, 127.0, (0.0,), "no auto-disarm before the interlock engages")


def test_a_checked_parameter_is_read_never_written():
    ap = autopilot()
    station = _Station({}, {}, {"H_RSC_RUNUP_TIME": RUNUP})
    log = preflight_params(ap, station)
    assert log == [[("PARAM_REQUEST_READ", "H_RSC_RUNUP_TIME", None)]]
    assert station.vehicle.params["H_RSC_RUNUP_TIME"] == ap.params["H_RSC_RUNUP_TIME"]


def test_a_checked_parameter_out_of_range_names_the_range_and_why():
    assert problems({"DISARM_DELAY": 2.0}, {}, {}, {}, {"DISARM_DELAY": DELAY}) == (
        "DISARM_DELAY reads 2, needs 5 .. 127 or 0: set DISARM_DELAY on the autopilot "
        "(no auto-disarm before the interlock engages)",)
    assert problems({"DISARM_DELAY": 0.0}, {}, {}, {}, {"DISARM_DELAY": DELAY}) == ()
    assert problems({"DISARM_DELAY": 10.0}, {}, {}, {}, {"DISARM_DELAY": DELAY}) == ()
    assert problems({}, {}, {}, {}, {"DISARM_DELAY": DELAY})[0].startswith("DISARM_DELAY not reported")
    assert problems({"DISARM_DELAY": float("nan")}, {}, {}, {}, {"DISARM_DELAY": DELAY})[0].startswith(
        "DISARM_DELAY reads nan")
    assert actions({"DISARM_DELAY": 2.0}, {}, {}, {}, {"DISARM_DELAY": DELAY}) == ()   # the operator's to fix


@pytest.mark.parametrize("check,reason", [
    ({"min": 3, "max": 1, "why": "x"}, "is above max"),
    ({"min": 1}, "must say what depends on the parameter"),
    ({"min": 1, "why": "x", "step": 2}, "unknown key"),
    ({"also": 0, "why": "x"}, "must be a list"),
    ("5", "must be a mapping"),
])
def test_a_bad_check_in_a_vehicle_file_names_the_key(tmp_path, check, reason):
    import yaml
    raw = yaml.safe_load((ROOT / "vehicles" / "eolo-pro.yaml").read_text())
    raw["autopilot_checks"] = {"DISARM_DELAY": check}
    f = tmp_path / "v.yaml"
    f.write_text(yaml.safe_dump(raw))
    with pytest.raises(FileError) as e:
        load_vehicle(f)
    assert "autopilot_checks.DISARM_DELAY" in str(e.value) and reason in str(e.value)


def test_a_checked_parameter_that_is_also_written_is_refused(tmp_path):
    import yaml
    raw = yaml.safe_load((ROOT / "vehicles" / "eolo-pro.yaml").read_text())
    raw["autopilot_checks"] = {"GUID_TIMEOUT": {"min": 0.1, "why": "x"}}
    f = tmp_path / "v.yaml"
    f.write_text(yaml.safe_dump(raw))
    with pytest.raises(FileError, match="autopilot_checks.GUID_TIMEOUT: is also written"):
        load_vehicle(f)
