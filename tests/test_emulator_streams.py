"""Streams and status as ArduPilot Copter: REQUEST_DATA_STREAM groups (GCS_MAVLink_Parameters.cpp
STREAM_*_msgs, GCS_MAVLINK::handle_request_data_stream), RPM only with RPM1_TYPE set
(GCS_MAVLINK::send_rpm), SYS_STATUS sensor bits (GCS::update_sensor_status_flags), ATTITUDE.yaw
in -pi..pi (GCS_MAVLINK::send_attitude)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.mav import mavlink
from emulator_helpers import MAV, autopilot, command, wire
from sitl.autopilot.emulator import DEFAULT_PARAMS, PARAM_TYPES
from sitl.physics.world import Battery

TRUTH = SimpleNamespace(euler_rad=np.zeros(3), omega_frd_rad_s=np.zeros(3), rot_ned_from_frd=Rotation.identity(),
                        dcm_ned_from_frd=np.eye(3), pos_ned_m=np.zeros(3), vel_ned_m_s=np.zeros(3))


def run(ap, t0, t1, battery=None):
    out = []
    for k in range(int(round((t1 - t0) * 1000))):
        out += ap.telemetry(t0 + k * 1e-3, TRUTH, 1.0, battery or Battery(), False)
    return out


def kinds(msgs):
    c = {}
    for m in msgs:
        c[m.get_type()] = c.get(m.get_type(), 0) + 1
    return c


def rds(stream, rate, start=1):
    return wire(MAV.request_data_stream_encode(1, 1, stream, rate, start))


def test_request_data_stream_all_starts_every_group_it_can_send():
    ap = autopilot(params={"RPM1_TYPE": 10})
    ap.handle(rds(mavlink.MAV_DATA_STREAM_ALL, 10), 0.0)
    out = run(ap, 0.0, 1.0)
    k = kinds(out)
    for name in ("SYS_STATUS", "LOCAL_POSITION_NED", "ATTITUDE", "RPM", "SYSTEM_TIME"):
        assert k[name] == 10, name
    assert "ATTITUDE_QUATERNION" not in k and "EXTENDED_SYS_STATE" not in k      # in no stream group
    assert not [m for m in out if m.get_type() == "STATUSTEXT" and "STREAM" in m.text.upper()]


@pytest.mark.parametrize("stream, expect", [
    (mavlink.MAV_DATA_STREAM_EXTRA1, {"ATTITUDE"}),
    (mavlink.MAV_DATA_STREAM_EXTENDED_STATUS, {"SYS_STATUS"}),
    (mavlink.MAV_DATA_STREAM_POSITION, {"LOCAL_POSITION_NED"}),
    (mavlink.MAV_DATA_STREAM_EXTRA3, {"SYSTEM_TIME"}),
    (mavlink.MAV_DATA_STREAM_RAW_SENSORS, set()),
])
def test_request_data_stream_one_group(stream, expect):
    ap = autopilot()
    ap.handle(rds(stream, 5), 0.0)
    k = kinds(run(ap, 0.0, 2.0))
    assert {n for n in k if n not in ("HEARTBEAT", "STATUSTEXT")} == expect
    assert all(k[n] == 10 for n in expect)


def test_request_data_stream_stop():
    ap = autopilot()
    ap.handle(rds(mavlink.MAV_DATA_STREAM_EXTRA1, 10), 0.0)
    ap.handle(rds(mavlink.MAV_DATA_STREAM_EXTRA1, 10, start=0), 0.0)
    assert "ATTITUDE" not in kinds(run(ap, 0.0, 1.0))


def test_rpm_only_with_an_rpm_sensor():
    assert DEFAULT_PARAMS["RPM1_TYPE"] == 0 and PARAM_TYPES["RPM1_TYPE"] == mavlink.MAV_PARAM_TYPE_INT8
    smi = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    for rpm_type, sent in ((0, False), (10, True)):
        ap = autopilot(params={"RPM1_TYPE": rpm_type})
        ap.handle(command(smi, mavlink.MAVLINK_MSG_ID_RPM, 100_000), 0.0)
        out = run(ap, 0.0, 1.0)
        assert [(m.command, m.result) for m in out if m.get_type() == "COMMAND_ACK"] == \
            [(smi, mavlink.MAV_RESULT_ACCEPTED)]
        assert ("RPM" in kinds(out)) == sent


def test_sys_status_bits_geofence_healthy_and_prearm():
    ap = autopilot(ekf_ready_s=0.0)
    ap.controls(0.0, np.eye(3), (0.0, 0.0, 0.0), np.zeros(3), True)     # the 1 Hz pre-arm update
    ap.handle(rds(mavlink.MAV_DATA_STREAM_EXTENDED_STATUS, 2), 0.0)
    st = [m for m in run(ap, 0.0, 1.0) if m.get_type() == "SYS_STATUS"][0]
    S = mavlink
    for bit in (S.MAV_SYS_STATUS_SENSOR_3D_GYRO, S.MAV_SYS_STATUS_SENSOR_3D_ACCEL, S.MAV_SYS_STATUS_AHRS,
                S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS, S.MAV_SYS_STATUS_SENSOR_BATTERY, S.MAV_SYS_STATUS_PREARM_CHECK):
        assert st.onboard_control_sensors_present & bit and st.onboard_control_sensors_health & bit, bit
    g = S.MAV_SYS_STATUS_GEOFENCE
    assert st.onboard_control_sensors_health & g                  # no breach: healthy (MAVProxy quiet)
    assert not st.onboard_control_sensors_present & g and not st.onboard_control_sensors_enabled & g
    assert not st.onboard_control_sensors_enabled & S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS   # disarmed


def test_sys_status_ahrs_unhealthy_before_the_ekf():
    ap = autopilot(ekf_ready_s=10.0)
    ap.controls(1.0, np.eye(3), (0.0, 0.0, 0.0), np.zeros(3), True)
    _, _, health = ap.sensor_status_flags(Battery())
    assert not health & mavlink.MAV_SYS_STATUS_AHRS and not health & mavlink.MAV_SYS_STATUS_PREARM_CHECK


@pytest.mark.parametrize("yaw", [0.0, 3.5, -4.0, 2 * math.pi - 0.1])
def test_attitude_yaw_in_plus_minus_pi(yaw):
    ap = autopilot()
    ap.handle(rds(mavlink.MAV_DATA_STREAM_EXTRA1, 1), 0.0)
    truth = SimpleNamespace(**{**TRUTH.__dict__, "euler_rad": np.array([0.0, 0.0, yaw])})
    att = [m for m in ap.telemetry(0.0, truth, 1.0, Battery(), False) if m.get_type() == "ATTITUDE"][0]
    assert -math.pi <= att.yaw <= math.pi and math.isclose(math.remainder(att.yaw - yaw, 2 * math.pi), 0.0, abs_tol=1e-6)
