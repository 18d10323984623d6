"""Telemetry streams only on request, as ArduPilot Copter (MAVn_* rates default 0): the emulator
is silent but for HEARTBEAT until asked (MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE);
the ground station asks for its streams, checks that they arrive and refuses to arm without them."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial.transform import Rotation

from gcs.io.link import VehicleLink
from gcs.io.streams import STREAMS, Stream, StreamMonitor
from gcs.mission.sequencer import AbortReason, Phase, Request, SeqState, step
from sitl.autopilot.emulator import STREAMABLE, Autopilot
from sitl.physics.world import Battery

from test_sequencer import CFG, inp

MAV = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
SMI, REQ = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE
TRUTH = SimpleNamespace(euler_rad=np.zeros(3), omega_frd_rad_s=np.zeros(3), rot_ned_from_frd=Rotation.identity(),
                        dcm_ned_from_frd=np.eye(3), pos_ned_m=np.zeros(3), vel_ned_m_s=np.zeros(3))


def wire(msg):
    return MAV.decode(bytearray(msg.pack(MAV)))


def command(cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    return wire(MAV.command_long_encode(1, 1, cmd, 0, *p))


def autopilot() -> Autopilot:
    # RPM1_TYPE 10 as ArduPilot's SITL heli (copter-heli.parm): with the default 0, RPM is never sent
    return Autopilot(mavlink.MAVLink(None, srcSystem=1), hover_collective=0.56, governed_rpm=2600.0,
                     params={"RPM1_TYPE": 10})


def run(ap: Autopilot, t0: float, t1: float) -> list:
    """Everything the autopilot sends from t0 to t1 at its 1 ms step."""
    out = []
    for k in range(int(round((t1 - t0) * 1000))):
        out += ap.telemetry(t0 + k * 1e-3, TRUTH, 0.5, Battery(), False)
    return out


def kinds(msgs) -> dict[str, int]:
    counts: dict[str, int] = {}
    for m in msgs:
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    return counts


def acks(msgs) -> list[tuple[int, int]]:
    return [(m.command, m.result) for m in msgs if m.get_type() == "COMMAND_ACK"]


# ================================================================= the emulator
def test_emulator_sends_only_heartbeat_until_asked():
    assert kinds(run(autopilot(), 0.0, 3.0)) == {"HEARTBEAT": 3}


@pytest.mark.parametrize("name, rate_hz", [("ATTITUDE", 25.0), ("RPM", 5.0), ("SYS_STATUS", 2.0),
                                           ("EXTENDED_SYS_STATE", 2.0), ("SCALED_IMU", 10.0)])
def test_set_message_interval_sets_the_rate_and_acks(name, rate_hz):
    ap = autopilot()
    msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    ap.handle(command(SMI, msg_id, 1e6 / rate_hz), 0.0)
    out = run(ap, 0.0, 2.0)
    assert acks(out) == [(SMI, mavlink.MAV_RESULT_ACCEPTED)]
    assert kinds(out)[name] == pytest.approx(2 * rate_hz, abs=1)
    assert set(kinds(out)) == {name, "HEARTBEAT", "COMMAND_ACK"}


def test_minus_one_stops_a_stream_and_zero_is_the_default_which_is_off():
    ap = autopilot()
    for interval in (-1, 0):
        ap.handle(command(SMI, mavlink.MAVLINK_MSG_ID_RPM, 200_000), 0.0)
        assert kinds(run(ap, 0.0, 1.0)).get("RPM", 0) == 5
        ap.handle(command(SMI, mavlink.MAVLINK_MSG_ID_RPM, interval), 1.0)
        out = run(ap, 1.0, 2.0)
        assert acks(out) == [(SMI, mavlink.MAV_RESULT_ACCEPTED)]
        assert "RPM" not in kinds(out)


def test_a_rate_above_the_loop_is_capped_and_accepted():
    ap = autopilot()
    ap.handle(command(SMI, mavlink.MAVLINK_MSG_ID_ATTITUDE, 100), 0.0)       # 10 kHz asked
    out = run(ap, 0.0, 0.5)
    assert acks(out) == [(SMI, mavlink.MAV_RESULT_ACCEPTED)]
    assert kinds(out)["ATTITUDE"] == 500                                    # one per 1 ms step


def test_request_message_sends_one_copy_and_acks():
    ap = autopilot()
    ap.handle(command(REQ, mavlink.MAVLINK_MSG_ID_SYS_STATUS), 0.0)
    out = run(ap, 0.0, 2.0)
    assert acks(out) == [(REQ, mavlink.MAV_RESULT_ACCEPTED)]
    assert kinds(out)["SYS_STATUS"] == 1


@pytest.mark.parametrize("cmd, result", [(SMI, mavlink.MAV_RESULT_DENIED), (REQ, mavlink.MAV_RESULT_FAILED)])
@pytest.mark.parametrize("msg_id", [mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 99_999, mavlink.MAVLINK_MSG_ID_HEARTBEAT])
def test_a_message_it_cannot_send_is_refused(cmd, result, msg_id):
    """ArduPilot: DENIED (511) or FAILED (512) for an id it has no message for. HEARTBEAT is
    not a stream here: it stays at 1 Hz (emulator)."""
    ap = autopilot()
    ap.handle(command(cmd, msg_id, 100_000), 0.0)
    out = run(ap, 0.0, 1.0)
    assert acks(out) == [(cmd, result)]
    assert kinds(out) == {"HEARTBEAT": 1, "COMMAND_ACK": 1}


def test_a_silent_stream_is_acked_but_never_sent():
    """The stream_refused fault: RPM requested and ACKed, never sent (ArduPilot without an RPM sensor)."""
    ap = autopilot()
    ap.silent_streams = frozenset({"RPM"})
    ap.handle(command(SMI, mavlink.MAVLINK_MSG_ID_RPM, 200_000), 0.0)
    out = run(ap, 0.0, 1.0)
    assert acks(out) == [(SMI, mavlink.MAV_RESULT_ACCEPTED)] and "RPM" not in kinds(out)


def test_every_requested_stream_is_one_the_emulator_can_send():
    assert {s.name for s in STREAMS} <= set(STREAMABLE.values())


# ================================================================= the ground station's bookkeeping
# (the stream requests' queue, ACKs and retries: tests/test_link_commands.py)
class Wire:
    """A VehicleLink whose sends are captured."""

    def __init__(self):
        self.link = VehicleLink("udpin:127.0.0.1:0")
        self.sent = []
        self.link._send = self.sent.append


def test_monitor_rate_check():
    mon = StreamMonitor((Stream("RPM", 5.0, "spool"), Stream("SCALED_IMU", 10.0, "log", checked=False)))
    assert mon.missing(0.0) == ("RPM 0.0 Hz of 5 Hz",)
    for k in range(3):                     # 3 in the last second: under 70 % of 5 Hz
        mon.received("RPM", 0.2 * k)
    assert mon.missing(0.9) == ("RPM 3.0 Hz of 5 Hz",)
    mon.received("RPM", 0.6)
    assert mon.missing(0.9) == ()          # 4 of 5: over 70 %
    assert mon.missing(1.5) == ("RPM 1.0 Hz of 5 Hz",)   # the old ones leave the window
    assert [s.name for s in mon.low(1.5)] == ["RPM", "SCALED_IMU"]   # re-requested, not checked


def test_link_counts_each_message_kind_it_receives():
    """Streams are measured from what the link decodes (every kind, typed event or not)."""
    w = Wire()
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [vehicle.rpm_encode(2600.0, 0.0).pack(vehicle) for _ in range(5)]
    frames += [vehicle.attitude_encode(0, 0, 0, 0, 0, 0, 0).pack(vehicle) for _ in range(20)]
    w.link.conn.recv = lambda n, it=iter(frames): next(it, b"")
    w.link.poll(1.0)
    assert w.link.streams.rate_hz("RPM", 1.0) == 5 and w.link.streams.rate_hz("ATTITUDE", 1.0) == 20


# ================================================================= PREFLIGHT
def test_preflight_requests_streams_waits_for_them_and_retries():
    short = ("RPM 0.0 Hz of 5 Hz",)
    s, out = step(SeqState(), inp(0.0, guided=False, streams_missing=short), CFG)
    assert s.phase is Phase.PREFLIGHT and out.requests == (Request.REQUEST_STREAMS,)
    s, out = step(s, inp(1.0, guided=False, streams_missing=short), CFG)
    assert out.requests == ()
    s, out = step(s, inp(CFG.request_retry_s, guided=True, streams_missing=short), CFG)
    assert s.phase is Phase.PREFLIGHT and out.requests == (Request.REQUEST_STREAMS,)   # guided, but no RPM: no arming
    s, out = step(s, inp(CFG.request_retry_s + 0.1, guided=True), CFG)
    assert s.phase is Phase.ARM


def test_preflight_requests_params_and_streams_together():
    s, out = step(SeqState(), inp(0.0, guided=False, params_ok=False, streams_missing=("RPM 0.0 Hz of 5 Hz",)), CFG)
    assert out.requests == (Request.SET_PARAMS, Request.REQUEST_STREAMS)


def test_preflight_timeout_names_the_stream_and_never_arms():
    kw = dict(guided=True, streams_missing=("RPM 0.0 Hz of 5 Hz",))
    s, _ = step(SeqState(), inp(0.0, **kw), CFG)
    s, out = step(s, inp(CFG.preflight_timeout_s + 0.01, **kw), CFG)
    assert s.phase is Phase.DONE and s.outcome == "aborted" and s.abort_reason is AbortReason.PREFLIGHT
    assert s.preflight_failure == "streams (RPM 0.0 Hz of 5 Hz)"
    assert out.events == ("preflight failed: streams (RPM 0.0 Hz of 5 Hz)",)
    assert "ARM" not in [p for p, _ in s.phases]


def test_without_a_link_the_failure_is_the_link_not_the_streams():
    kw = dict(link_ok=False, streams_missing=("RPM 0.0 Hz of 5 Hz",))
    s, _ = step(SeqState(), inp(0.0, **kw), CFG)
    s, _ = step(s, inp(CFG.preflight_timeout_s + 0.01, **kw), CFG)
    assert s.preflight_failure == "link"
