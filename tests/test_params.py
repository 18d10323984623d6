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
from scipy.spatial.transform import Rotation

from contract.frames import dcm_from_euler
from sitl.autopilot.emulator import DEFAULT_PARAMS, GUIDED_NOGPS, PARAM_TYPES, Autopilot, stored_value
from sitl.physics.world import Battery

MAV = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
I8, I16, I32, F32 = (mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT32,
                     mavlink.MAV_PARAM_TYPE_REAL32)
HOVER = 0.56


def wire(msg):
    return MAV.decode(bytearray(msg.pack(MAV)))


def autopilot(**params) -> Autopilot:
    ap = Autopilot(mavlink.MAVLink(None, srcSystem=1), hover_collective=HOVER, runup_time_s=3.0, governed_rpm=2600.0)
    ap.params.update(params)
    ap.handle(wire(MAV.set_mode_encode(1, 1, GUIDED_NOGPS)), 0.0)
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
    assert fly_vertical(ap, 1.0) == pytest.approx(2.5, abs=0.01)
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
