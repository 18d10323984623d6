"""A scripted fake of ArduPilot's side of its JSON physics interface, written from
``libraries/SITL/SIM_JSON.cpp`` and ``SIM_JSON.h`` (ArduPilot/ardupilot), not from the project's
code: the servo packet as ``servo_packet_16`` / ``servo_packet_32`` (packed, little-endian:
uint16 magic, uint16 frame_rate, uint32 frame_count, uint16 pwm[16|32]), sent from one UDP
socket to the physics port; the frame counter advanced only when an answer was parsed (as
``recv_fdm`` does); the answer read as ArduPilot reads it: every ``\\n`` in the buffer a NUL, the
text between the last two NULs parsed by a ``strstr``/``sscanf`` reader of SIM_JSON's key
table, which is stricter than JSON (``"key":`` then the value at once, vectors as ``[x,y,z]``).
Each answer is also parsed as JSON and the two readings must agree.
"""
from __future__ import annotations

import json
import re
import socket
import struct
import time
from dataclasses import dataclass

MAGIC_16, MAGIC_32 = 18458, 29569

# SIM_JSON.h keytable, the fields a helicopter answer carries: (section, key, kind, required)
KEYTABLE = (
    ("", "timestamp", "double", True),
    ("imu", "gyro", "vec3", True),
    ("imu", "accel_body", "vec3", True),
    ("", "position", "vec3", False),
    ("", "attitude", "vec3", False),
    ("", "quaternion", "quat", False),
    ("", "velocity", "vec3", True),
)
_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
# sscanf("[%f, %f, %f]"): a literal '[' right at p, a space in the format matches any whitespace
_SCAN = {"vec3": re.compile(rf"\[\s*({_FLOAT})\s*,\s*({_FLOAT})\s*,\s*({_FLOAT})\]"),
         "quat": re.compile(rf"\[\s*({_FLOAT})\s*,\s*({_FLOAT})\s*,\s*({_FLOAT})\s*,\s*({_FLOAT})\]"),
         "double": re.compile(rf"\s*({_FLOAT})")}


def parse_like_ardupilot(line: str) -> dict:
    """SIM_JSON::parse_sensors: for each key, ``strstr`` its section, then the key after it,
    then the value right after ``"key":``. A required key missing is an error, as there."""
    out = {}
    for section, key, kind, required in KEYTABLE:
        p = line.find(section)
        if p < 0:
            assert not required, f"missing section {section!r}"
            continue
        p += len(section) + 1
        q = line.find(key, p)
        if q < 0:
            assert not required, f"missing key {section}/{key}"
            continue
        p = q + len(key) + 2
        m = _SCAN[kind].match(line, p)
        assert m, f"{section}/{key}: ArduPilot's sscanf would not read {line[p:p + 40]!r}"
        vals = [float(v) for v in m.groups()]
        out[key] = vals[0] if kind == "double" else vals
    assert "attitude" in out or "quaternion" in out, "neither attitude nor quaternion"
    return out


@dataclass
class State:
    t_s: float
    gyro: list[float]
    accel: list[float]
    pos: list[float]
    vel: list[float]
    quat: list[float] | None
    euler: list[float] | None
    raw: str


class FakeArduPilot:
    """ArduPilot's end: ``step(pwm)`` sends the frame and waits for its answer, as
    ``JSON::update`` does (output_servos, then recv_fdm)."""

    def __init__(self, port: int, host: str = "127.0.0.1", rate_hz: int = 1000, channels: int = 16):
        self.addr = (host, port)
        self.rate_hz = rate_hz
        self.channels = channels
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.frame_counter = 0
        self.buffer = b""
        self.answer_s: list[float] = []      # send to parsed answer, wall

    def packet(self, pwm, frame_count: int | None = None) -> bytes:
        pwm = list(pwm) + [0] * (self.channels - len(pwm))
        magic = MAGIC_16 if self.channels == 16 else MAGIC_32
        return struct.pack(f"<HHI{self.channels}H", magic, self.rate_hz,
                           self.frame_counter if frame_count is None else frame_count, *pwm[:self.channels])

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def recv(self, timeout_s: float = 2.0) -> State | None:
        """recv_fdm's reading: data appended to the buffer, newlines as NULs, the text between
        the last two NULs parsed. None if no complete line came within the timeout."""
        self.sock.settimeout(timeout_s)
        try:
            data, _ = self.sock.recvfrom(65536)
        except socket.timeout:
            return None
        self.buffer += data.replace(b"\n", b"\0")
        p2 = self.buffer.rfind(b"\0")
        if p2 <= 0:
            return None
        p1 = self.buffer.rfind(b"\0", 0, p2)
        if p1 < 0:
            return None
        line = self.buffer[p1 + 1:p2].decode()
        self.buffer = self.buffer[p2:]
        ap = parse_like_ardupilot(line)
        js = json.loads(line)
        assert abs(js["timestamp"] - ap["timestamp"]) < 1e-9
        assert js["imu"]["gyro"] == ap["gyro"] and js["position"] == ap["position"]
        return State(ap["timestamp"], ap["gyro"], ap["accel_body"], ap["position"], ap["velocity"],
                     ap.get("quaternion"), ap.get("attitude"), line)

    def step(self, pwm, timeout_s: float = 5.0) -> State:
        t0 = time.perf_counter()
        self.send_raw(self.packet(pwm))
        st = self.recv(timeout_s)
        assert st is not None, f"no answer to frame {self.frame_counter}"
        self.answer_s.append(time.perf_counter() - t0)
        self.frame_counter += 1
        return st

    def run(self, pwm, seconds: float) -> State:
        """Hold ``pwm`` for ``seconds`` of ArduPilot's time; the last answer."""
        st = None
        for _ in range(max(1, round(seconds * self.rate_hz))):
            st = self.step(pwm)
        return st

    def close(self) -> None:
        self.sock.close()


def pwm(roll=1500, pitch=1500, collective=1200, tail=1500, rsc=1000, **extra) -> list[int]:
    """A 16-channel frame in the mapping of sitl/ardupilot/eolo-json.parm (SERVO1..4, SERVO8)."""
    out = [0] * 16
    out[0], out[1], out[2], out[3], out[7] = roll, pitch, collective, tail, rsc
    for ch, v in extra.items():        # ch9=..., 1-based
        out[int(ch[2:]) - 1] = v
    return out
