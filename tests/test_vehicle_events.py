"""The link adapter: pymavlink messages from the vehicle in, typed vehicle events out
(gcs/io/link.py), and the vehicle status as a pure fold over them (gcs/io/vehicle_events.py)."""
from __future__ import annotations

import ast
import dataclasses
import socket
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.io import vehicle_events as ve
from gcs.io.link import VehicleLink, vehicle_event

ROOT = Path(__file__).resolve().parents[1]
V = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def _wire(msg, mav=V):
    """A message as the ground station's receiver decodes it."""
    rx = mavlink.MAVLink(None)
    return rx.parse_buffer(msg.pack(mav))[0]


ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


@pytest.mark.parametrize("msg,event", [
    (V.heartbeat_encode(mavlink.MAV_TYPE_HELICOPTER, 3, ARMED, 20, 4), ve.Heartbeat(1, 1, 20, True)),
    (V.heartbeat_encode(mavlink.MAV_TYPE_HELICOPTER, 3, 0, 0, 3), ve.Heartbeat(1, 1, 0, False)),
    (V.command_ack_encode(400, 4), ve.CommandAck(400, 4)),
    (V.command_ack_encode(400, 0, 0, 0, 255, 190), ve.CommandAck(400, 0, 255, 190, 1)),
    (V.statustext_encode(6, b"SITL: liftoff"), ve.StatusText(6, "SITL: liftoff")),
    (V.extended_sys_state_encode(0, 2), ve.LandedState(2)),
    (V.rpm_encode(2522.0, 0.0), ve.Rpm(2522.0)),
    (V.sys_status_encode(0, 0, 0, 0, 12150, 250, 80, 0, 0, 0, 0, 0, 0), ve.Battery(12.15, 80)),
    (V.param_value_encode(b"GUID_TIMEOUT", 0.5, mavlink.MAV_PARAM_TYPE_REAL32, 10, 3), ve.ParamValue("GUID_TIMEOUT", 0.5)),
    (V.attitude_target_encode(10, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.56),
     ve.AttitudeTarget((1.0, 0.0, 0.0, 0.0), pytest.approx(0.56))),
    (V.attitude_encode(10, 0.1, 0.2, 0.3, 0, 0, 0), ve.Telemetry("ATTITUDE")),
    (V.system_time_encode(0, 1000), ve.Telemetry("SYSTEM_TIME")),
])
def test_each_message_becomes_one_typed_event(msg, event):
    ev = vehicle_event(_wire(msg))
    assert ev == event
    assert dataclasses.is_dataclass(ev) and type(ev).__dataclass_params__.frozen


def test_the_fold_is_pure_and_tracks_the_vehicle():
    s0 = ve.VehicleStatus()
    s1 = ve.fold(s0, ve.Heartbeat(1, 1, 20, True), 1.5)
    assert s0 == ve.VehicleStatus()                       # the old status is untouched
    assert (s1.sysid, s1.heartbeat_t_s, s1.mode_name, s1.armed, s1.last_rx_t_s) == (1, 1.5, "GUIDED_NOGPS", True, 1.5)
    s2 = ve.fold_all(s1, [ve.LandedState(1), ve.Rpm(2600.0), ve.Battery(11.9, 70), ve.ParamValue("GUID_TIMEOUT", 0.5),
                          ve.CommandAck(400, 0), ve.Telemetry("ATTITUDE")], 2.0)
    assert s2.on_ground and s2.rpm == 2600.0 and (s2.battery_v, s2.battery_pct) == (11.9, 70)
    assert s2.params["GUID_TIMEOUT"] == 0.5
    assert s2.commands == {}            # a bare ACK settles nothing: the link's command book does
    assert s2.heartbeat_t_s == 1.5 and s2.last_rx_t_s == 2.0     # any message keeps the link fresh
    with pytest.raises(TypeError):
        s2.params["X"] = 1.0                                      # read-only views


def test_a_heartbeat_of_another_component_is_not_the_vehicle_s():
    s = ve.fold(ve.VehicleStatus(), ve.Heartbeat(1, 154, 0, True), 3.0)
    assert s.heartbeat_t_s is None and not s.armed and s.sysid is None and s.last_rx_t_s == 3.0


def test_status_texts_keep_the_last_twelve_and_decide_nothing():
    s = ve.VehicleStatus()
    for i in range(20):
        s = ve.fold(s, ve.StatusText(6, f"text {i}"), float(i))
    assert len(s.statustext) == ve.STATUSTEXT_KEPT and s.statustext[-1] == (19.0, "text 19")
    # a crash is the ground station's own finding (gcs.estimation.impact), never a vehicle's text
    after = ve.fold(s, ve.StatusText(2, "SITL: rotor_fwd strike on pad"), 20.0)
    assert after == dataclasses.replace(s, statustext=after.statustext, last_rx_t_s=20.0)
    assert not hasattr(after, "crash_reported")


def test_the_link_returns_events_only_and_counts_foreign_traffic():
    link = VehicleLink("udpin:127.0.0.1:0")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other = mavlink.MAVLink(None, srcSystem=77, srcComponent=1)
    try:
        addr = ("127.0.0.1", link.local_port)
        sock.sendto(V.heartbeat_encode(mavlink.MAV_TYPE_HELICOPTER, 3, 0, 0, 3).pack(V), addr)
        sock.sendto(other.heartbeat_encode(mavlink.MAV_TYPE_HELICOPTER, 3, 0, 0, 3).pack(other), addr)
        sock.sendto(V.statustext_encode(6, b"Mode GUIDED_NOGPS").pack(V), addr)
        events, end = [], time.monotonic() + 2.0
        while len(events) < 2 and time.monotonic() < end:
            events += link.poll(1.0)
            time.sleep(0.005)
        assert events == [ve.Heartbeat(1, 1, 0, False), ve.StatusText(6, "Mode GUIDED_NOGPS")]
        assert link.vehicle_seen and link.rx_from_vehicle == 2 and link.foreign == 1
    finally:
        link.close()
        sock.close()


def test_no_pymavlink_above_gcs_io():
    """The application and the view see project types only: none of their modules imports
    pymavlink or the contract's pymavlink module."""
    for path in list((ROOT / "gcs" / "app").glob("*.py")) + list((ROOT / "gcs" / "view").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            for n in names:
                assert not n.startswith("pymavlink") and n != "contract.mav", f"{path.name} imports {n}"
