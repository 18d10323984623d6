"""ArduPilot's JSON physics interface (``--model JSON:ADDR``), the physics program's end.

As ArduPilot's ``libraries/SITL/SIM_JSON.cpp`` and ``SIM_JSON.h`` speak it (its
``libraries/SITL/examples/JSON/readme.md`` describes it):

* **Servo packet, ArduPilot -> physics, UDP to port 9002.** A packed struct in the sender's
  byte order (little-endian on every machine ArduPilot's SITL runs on), no padding::

      uint16 magic        18458 (16 channels) or 29569 (32 channels, SERVO_32_ENABLE = 1)
      uint16 frame_rate   Hz: the time step ArduPilot asks for (SIM_RATE_HZ)
      uint32 frame_count  +1 per frame answered; back to 0 when ArduPilot restarts
      uint16 pwm[16|32]   µs

  40 or 72 bytes. ArduPilot sends a frame, then waits for the answer; with none it sends the
  same frame again (same count) until one comes.
* **State, physics -> ArduPilot, to the address the packet came from.** One JSON object per
  datagram, between newlines: ArduPilot's reader turns every ``\\n`` in its buffer into a NUL and
  parses the text between the last two, so the first answer must start with one. Its parser is
  ``strstr`` and ``sscanf``, not JSON: after ``"key":`` it expects the value at once, and a
  vector as ``[x,y,z]`` (``sscanf("[%f, %f, %f]")``), so the object is written without spaces.
  Required: ``timestamp`` (s, physics time, absolute), ``imu.gyro`` (rad/s, body),
  ``imu.accel_body`` (m/s², body: specific force), ``position`` (m, NED from the origin),
  ``velocity`` (m/s, NED) and one of ``attitude`` (roll, pitch, yaw, rad) or ``quaternion``
  (w, x, y, z; preferred when both come). Optional ones (``rng_1``.. ``rng_6``, ``windvane``,
  ``airspeed``, ``velocity_wind``, ``battery``, ``rc``, ``no_time_sync``, ``no_lockstep``) are
  not sent: the helicopter has no range finder or wind vane, and ArduPilot derives the airspeed
  from the velocity and attitude when none comes.

Pure codec (``decode_servo``, ``encode_state``) and one UDP socket (``JsonPort``).
"""
from __future__ import annotations

import json
import math
import select
import socket
import struct
from dataclasses import dataclass

import numpy as np

MAGIC_16 = 18458
MAGIC_32 = 29569
DEFAULT_PORT = 9002
_HEADER = struct.Struct("<HHI")
_PACKET = {MAGIC_16: struct.Struct("<HHI16H"), MAGIC_32: struct.Struct("<HHI32H")}


@dataclass(frozen=True, slots=True)
class ServoPacket:
    """One frame of ArduPilot's servo outputs."""
    frame_rate_hz: int
    frame_count: int
    pwm_us: tuple[int, ...]     # 16 or 32 pulse widths, channel 1 first


def decode_servo(data: bytes) -> ServoPacket | None:
    """The packet, or None for anything that is not one: another length, a magic that does not
    match the length, or a frame rate of 0 (no time step)."""
    if len(data) < _HEADER.size:
        return None
    magic = _HEADER.unpack_from(data)[0]
    fmt = _PACKET.get(magic)
    if fmt is None or len(data) != fmt.size:
        return None
    _, rate, count, *pwm = fmt.unpack(data)
    if rate == 0:
        return None
    return ServoPacket(rate, count, tuple(pwm))


def _vec(v) -> list[float]:
    out = [float(x) for x in v]
    if not all(math.isfinite(x) for x in out):
        raise ValueError(f"non-finite state {out}")
    return out


def encode_state(t_s: float, gyro_frd_rad_s, accel_frd_m_s2, pos_ned_m, vel_ned_m_s, q_wxyz,
                 euler_rad) -> bytes:
    """The state line for ArduPilot, ``\\n{...}\\n``: body rates and specific force in FRD
    (ArduPilot's body frame), position and velocity NED, attitude both as the quaternion
    (w, x, y, z, ``q_ned_from_frd``: ArduPilot's ``Quaternion`` q1..q4 is w, x, y, z and builds
    the body-to-earth rotation from it) and as ZYX Euler angles (roll, pitch, yaw, the yaw in
    [-pi, pi]) for a reader of the log; ArduPilot takes the quaternion (no gimbal lock on a
    steep pad)."""
    state = {
        "timestamp": float(t_s),
        "imu": {"gyro": _vec(gyro_frd_rad_s), "accel_body": _vec(accel_frd_m_s2)},
        "position": _vec(pos_ned_m),
        "velocity": _vec(vel_ned_m_s),
        "quaternion": _vec(np.asarray(q_wxyz, dtype=float)),
        "attitude": _vec((euler_rad[0], euler_rad[1], math.remainder(euler_rad[2], 2.0 * math.pi))),
    }
    return b"\n" + json.dumps(state, separators=(",", ":")).encode() + b"\n"


class JsonPort:
    """The physics program's UDP socket: servo packets in, state lines out to their sender."""

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()

    def recv(self, timeout_s: float) -> tuple[bytes, tuple] | None:
        """The next datagram and its sender, or None after ``timeout_s`` without one."""
        try:
            return self.sock.recvfrom(65536)
        except BlockingIOError:
            pass
        if not select.select([self.sock], [], [], timeout_s)[0]:
            return None
        try:
            return self.sock.recvfrom(65536)
        except (BlockingIOError, ConnectionError):
            return None

    def send(self, data: bytes, addr: tuple) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError:
            pass          # ArduPilot gone: it resends its frame when it is back

    def close(self) -> None:
        self.sock.close()
