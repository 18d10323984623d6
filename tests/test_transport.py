"""The shared MAVLink receive path (contract/transport.py): one datagram never spills into the next."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from contract.transport import Receiver

MOCAP = mavlink.MAVLink(None, srcSystem=250, srcComponent=1)
OTHER = mavlink.MAVLink(None, srcSystem=77, srcComponent=1)
POSE = MOCAP.att_pos_mocap_encode(1, [1.0, 0.0, 0.0, 0.0], 1.0, 2.0, -3.0).pack(MOCAP)
HEARTBEAT = OTHER.heartbeat_encode(1, 2, 3, 4, 5).pack(OTHER)


def test_a_truncated_datagram_does_not_swallow_the_next_one():
    """Regression: pymavlink's parser kept the truncated frame's bytes and completed it with the
    next datagram, so a fuzzer's truncated frame cost a genuine pose (tests/test_fuzz.py lost
    about one datagram per lockstep frame that way, each a 50 ms straggler wait)."""
    rx = Receiver()
    assert rx.parse(HEARTBEAT[:5]) == [] and rx.bad == 1
    got = rx.parse(POSE)
    assert [m.get_type() for m in got] == ["ATT_POS_MOCAP"] and rx.accepted == 1


def test_whole_frames_in_one_datagram_all_come_through():
    rx = Receiver()
    assert [m.get_type() for m in rx.parse(HEARTBEAT + POSE)] == ["HEARTBEAT", "ATT_POS_MOCAP"]
    assert rx.bad == 0


def test_garbage_then_a_frame_in_one_datagram():
    rx = Receiver()
    assert [m.get_type() for m in rx.parse(b"\x00\x01junk" + POSE)] == ["ATT_POS_MOCAP"]
    assert rx.bad == 1
