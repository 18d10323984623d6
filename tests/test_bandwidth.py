"""The link a mission needs (issue 13): pymavlink's own frame lengths, the flows of a flight, and a
serial link refused with the rates to lower. Fixed numbers, for missions/slope60.yaml."""
from __future__ import annotations

import dataclasses

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from contract.signing import enable_signing
from gcs.estimation.extnav import ExtNavConfig, pose_covariance
from gcs.io.bandwidth import bandwidth_problem, capacity_bytes_per_s, flows, frame_bytes
from gcs.io.streams import STREAMS

from conftest import MISSIONS
from gcs.app.config import build_config
from gcs.mission.missionfile import load_mission


@pytest.fixture(scope="module")
def slope60():
    return build_config(load_mission(MISSIONS / "slope60.yaml"))


def _mav(signing: bool):
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    if signing:
        enable_signing(mav, bytes(range(32)), lambda: 1.7e9)
    return mav


@pytest.mark.parametrize("signing", [False, True])
def test_frame_lengths_are_what_pymavlink_packs(signing):
    """The setpoint as the link sends it and a pose forwarded with a non-zero reset counter pack
    to exactly the computed length (no trailing zero to drop), signed 13 bytes more."""
    mav = _mav(signing)
    sp = mav.set_attitude_target_encode(123456, 1, 1, 7, [0.9, 0.1, 0.1, 0.1], 0.0, 0.0, 0.0, 0.6)
    vpe = mav.vision_position_estimate_encode(10**7, 1.0, 2.0, -1.0, 0.1, 0.2, 0.3, list(pose_covariance(0.01, 0.02)), 1)
    hb = mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
    assert len(sp.pack(mav)) == frame_bytes("SET_ATTITUDE_TARGET", signing) == 51 + 13 * signing
    assert len(vpe.pack(mav)) == frame_bytes("VISION_POSITION_ESTIMATE", signing) == 129 + 13 * signing
    assert len(hb.pack(mav)) == frame_bytes("HEARTBEAT", signing) == 21 + 13 * signing


def test_slope60_needs_11100_bytes_a_second(slope60):
    fs = {(f.name, f.up): f.bytes_per_s for f in flows(slope60.extnav)}
    assert fs[("SET_ATTITUDE_TARGET", True)] == 100 * 51
    assert fs[("VISION_POSITION_ESTIMATE", True)] == 30 * 129
    assert {n for n, up in fs if not up} == {"HEARTBEAT"} | {s.name for s in STREAMS}
    assert sum(v for (_, up), v in fs.items() if up) == 8991
    assert sum(v for (_, up), v in fs.items() if not up) == 2109
    assert sum(f.bytes_per_s for f in flows(slope60.extnav, signing=True)) == 13518
    off = dataclasses.replace(slope60.extnav, enabled=False)
    assert sum(f.bytes_per_s for f in flows(off)) == 11100 - 3870


def test_a_57600_baud_radio_cannot_carry_slope60_and_says_what_to_lower(slope60):
    assert capacity_bytes_per_s("serial", 57600) == pytest.approx(2592.0)
    why = bandwidth_problem(slope60, "serial", 57600)
    assert why.startswith("the serial link at 57600 baud carries about 2592 B/s of MAVLink both ways")
    assert "this mission needs 11100 B/s" in why
    assert "SET_ATTITUDE_TARGET 100 Hz up 5100 B/s" in why
    assert "VISION_POSITION_ESTIMATE 30 Hz up 3870 B/s (the mission's extnav.rate_hz)" in why
    assert "ATTITUDE 25 Hz down 1000 B/s (gcs/io/streams.py)" in why
    assert "needs 13518 B/s signed" in bandwidth_problem(slope60, "serial", 57600, signing=True)


def test_fast_serial_and_network_links_carry_it(slope60):
    assert bandwidth_problem(slope60, "serial", 230400) is not None       # 10368 B/s: just short
    assert bandwidth_problem(slope60, "serial", 460800) is None            # 20736 B/s
    assert bandwidth_problem(slope60, "udp") is None
    assert bandwidth_problem(slope60, "tcp", None, signing=True) is None


def test_a_lower_forwarding_and_control_rate_fit_a_slower_link(slope60):
    slow = dataclasses.replace(slope60, extnav=ExtNavConfig(rate_hz=10.0))
    assert bandwidth_problem(slow, "serial", 230400, control_rate_hz=50.0) is None


def test_bad_link_descriptions_are_refused():
    with pytest.raises(ValueError, match="unknown link kind"):
        capacity_bytes_per_s("radio", 57600)
    with pytest.raises(ValueError, match="baud"):
        capacity_bytes_per_s("serial", None)
