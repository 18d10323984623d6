"""MAVLink 2 signing against a real SITL process: unsigned, wrongly signed and replayed
commands are ignored (and logged); correctly signed ones are obeyed; a signed flight works."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import pytest
import yaml
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from contract.signing import Verifier, enable_signing, load_key
from procs import MISSIONS, ROOT, run_gcs

pytestmark = pytest.mark.integration


class FakeGcs:
    """A minimal ground station on a loopback socket, with its own keys and encoders."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.peer = None
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True

    def encoder(self, key: bytes | None) -> mavlink.MAVLink:
        mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        if key is not None:
            enable_signing(mav, key, time.time)
        return mav

    def frame(self, mav, msg) -> bytes:
        return msg.pack(mav)

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.peer)

    def pump(self, seconds: float, verifier: Verifier) -> list:
        out, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data, addr = self.sock.recvfrom(4096)
            except socket.timeout:
                continue
            self.peer = addr
            for m in self.rx.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA" and verifier.check(m) is None:
                    out.append(m)
        return out

    def armed(self, verifier: Verifier, seconds: float = 1.5, patience_s: float = 30.0) -> bool:
        """The armed flag of the last heartbeat heard in ``seconds``; waits for a first one up to
        ``patience_s`` (a SITL still importing on a loaded machine is slow, not silent)."""
        end = time.monotonic() + patience_s
        hb = []
        while not hb and time.monotonic() < end:
            hb = [m for m in self.pump(seconds, verifier) if m.get_type() == "HEARTBEAT"]
        assert hb, "no signed heartbeat from the vehicle"
        return bool(hb[-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


@pytest.fixture
def sitl(tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text("0123456789abcdef" * 4)
    os.chmod(key_file, 0o600)
    gcs = FakeGcs()
    events = tmp_path / "events.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--mavlink", f"udpout:127.0.0.1:{gcs.port}",
                             "--mocap-out", "127.0.0.1:9", "--signing-key", str(key_file), "--speedup", "4",
                             "--event-log", str(events)], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        yield gcs, load_key(key_file), events, proc
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def _arm(mav, arm: bool):
    return mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)


def test_signing_rejects_unsigned_wrong_key_and_replay(sitl):
    gcs, key, events, proc = sitl
    v = Verifier(key, time.time)
    assert not gcs.armed(v)                                  # its telemetry is signed with our key
    gcs.send(gcs.frame(gcs.encoder(None), _arm(gcs.encoder(None), True)))          # unsigned
    assert not gcs.armed(v)
    wrong = gcs.encoder(b"\x55" * 32)
    gcs.send(gcs.frame(wrong, _arm(wrong, True)))                                    # wrong key
    assert not gcs.armed(v)
    good = gcs.encoder(key)
    arm_frame = gcs.frame(good, _arm(good, True))
    gcs.send(arm_frame)                                                              # genuine
    assert gcs.armed(v)
    gcs.send(gcs.frame(good, _arm(good, False)))                                     # genuine disarm
    assert not gcs.armed(v)
    gcs.send(arm_frame)                                                              # replayed arm
    assert not gcs.armed(v)
    log = [json.loads(line) for line in events.read_text().splitlines()]
    reasons = " ".join(r["text"] for r in log if r["kind"] == "security")
    assert "unsigned" in reasons and "bad_signature" in reasons and "replay" in reasons


def test_signed_flight_end_to_end(tmp_path):
    key = tmp_path / "key"
    key.write_text("a passphrase that is only an example")
    code, s, log = run_gcs(tmp_path, MISSIONS / "hover.yaml", "--lockstep", "--signing-key", str(key))
    assert code == 0, log
    assert s["outcome"] == "landed"
    assert s["sitl_truth"]["rejected_unsigned"] == 0 and s["link"]["bad_packets"] == 0


def test_ground_station_with_the_wrong_key_cannot_fly_the_vehicle(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.write_text("key one")
    b.write_text("key two")
    m = yaml.safe_load((MISSIONS / "hover.yaml").read_text())
    m["limits"] = {"preflight_timeout_s": 4.0}
    m["vehicle"] = str(MISSIONS.parent / "vehicles" / "eolo-pro.yaml")     # the copy lives elsewhere
    mission = tmp_path / "hover_short_preflight.yaml"
    mission.write_text(yaml.safe_dump(m))
    code, s, log = run_gcs(tmp_path, mission, "--signing-key", str(a), "--sitl-signing-key", str(b), timeout=120)
    assert code == 2, log                                   # refused: nothing was armed
    assert s["abort_reason"] == "preflight" and "link" in s["preflight_failure"]
    assert "ARM" not in [p["name"] for p in s["phases"]]
    assert s["sitl_truth"]["rejected_unsigned"] > 0
