"""The lockstep channel: the datagrams with which the SITL and the ground station take turns.

Simulation machinery only, on its own loopback UDP socket pair, never on MAVLink (so an
emulated MAVLink loss does not stop simulated time, and lockstep traffic never counts as
vehicle telemetry). Two datagrams, each one fixed little-endian struct of 28 bytes:

    offset size field
         0    4 magic          b"LKST"
         4    1 version        1
         5    1 kind           1 = FRAME (SITL -> ground station), 2 = ANSWER (ground station -> SITL)
         6    1 sysid          FRAME: the vehicle's MAVLink system id; ANSWER: the ground station's
         7    1 reserved       0
         8    8 t_us           the frame's simulation time, whole microseconds
        16    4 mavlink_sent   MAVLink messages the sender has sent on the vehicle link so far (mod 2^32)
        20    4 mocap_sent     FRAME: mocap datagrams sent so far (mod 2^32); ANSWER: 0
        24    4 crc32          zlib.crc32 of bytes 0..23

The counts are running totals, so a lost FRAME or ANSWER loses nothing: the next one says
everything. The receiver compares them with what it has received (``outstanding``) to wait
for datagrams that a loopback datagram from another CPU overtook (``STRAGGLER_WAIT_S``).
Anything that is not exactly such a datagram (length, magic, version, kind, checksum) is
dropped and counted by ``Decoder``, never raised.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

MAGIC = b"LKST"
VERSION = 1
KIND_FRAME, KIND_ANSWER = 1, 2
_BODY = struct.Struct("<4sBBBxQII")
_CRC = struct.Struct("<I")
SIZE = _BODY.size + _CRC.size            # 28 bytes
COUNT_MOD = 1 << 32

# Wall time a receiver waits for counted datagrams before writing them off as lost. On loopback a
# datagram that was sent is in the receiver's buffer within microseconds to milliseconds (it can
# overtake another from a different CPU); one still missing after a second was dropped, not
# delayed. Long, so that no load on the machine decides a lockstep flight's course.
STRAGGLER_WAIT_S = 1.0
FRAME_RESEND_S = 0.5      # wall time the SITL waits for an ANSWER before sending its FRAME again


@dataclass(frozen=True, slots=True)
class Frame:
    """SITL -> ground station, after a frame's telemetry and mocap: "frame ``t_us`` is done"."""
    t_us: int
    mavlink_sent: int
    mocap_sent: int
    sysid: int = 1

    @property
    def t_s(self) -> float:
        return self.t_us / 1e6


@dataclass(frozen=True, slots=True)
class Answer:
    """Ground station -> SITL, after its tick's MAVLink output: "I have seen frame ``t_us``, and
    sent ``mavlink_sent`` MAVLink messages so far"."""
    t_us: int
    gcs_sysid: int
    mavlink_sent: int


def t_us_from_s(t_s: float) -> int:
    """Simulation time in whole microseconds (the frame's identity on both sides)."""
    return int(round(t_s * 1e6))


def encode(msg: Frame | Answer) -> bytes:
    if isinstance(msg, Frame):
        body = _BODY.pack(MAGIC, VERSION, KIND_FRAME, msg.sysid & 0xFF, msg.t_us,
                          msg.mavlink_sent % COUNT_MOD, msg.mocap_sent % COUNT_MOD)
    else:
        body = _BODY.pack(MAGIC, VERSION, KIND_ANSWER, msg.gcs_sysid & 0xFF, msg.t_us,
                          msg.mavlink_sent % COUNT_MOD, 0)
    return body + _CRC.pack(zlib.crc32(body))


def decode(data: bytes) -> Frame | Answer | None:
    """The datagram's message, or None if it is not a well-formed lockstep datagram."""
    if len(data) != SIZE:
        return None
    body = data[:_BODY.size]
    if _CRC.unpack(data[_BODY.size:])[0] != zlib.crc32(body):
        return None
    magic, version, kind, sysid, t_us, mavlink_sent, mocap_sent = _BODY.unpack(body)
    if magic != MAGIC or version != VERSION:
        return None
    if kind == KIND_FRAME:
        return Frame(t_us, mavlink_sent, mocap_sent, sysid)
    if kind == KIND_ANSWER and mocap_sent == 0:
        return Answer(t_us, sysid, mavlink_sent)
    return None


class Decoder:
    """Decodes datagrams of one kind from one peer; counts what it drops.

    ``bad``: not a lockstep datagram, or the wrong kind for this end. ``foreign``: a good one
    from an address other than the peer's (the first good sender, unless fixed by the caller).
    """

    def __init__(self, accept: type, peer: tuple | None = None):
        self.accept = accept
        self.peer = peer
        self.bad = 0
        self.foreign = 0

    def take(self, data: bytes, addr: tuple) -> Frame | Answer | None:
        msg = decode(data)
        if not isinstance(msg, self.accept):
            self.bad += 1
            return None
        if self.peer is None:
            self.peer = addr
        elif addr != self.peer:
            self.foreign += 1
            return None
        return msg

    def drain(self, sock, max_datagrams: int = 10_000) -> list:
        """Every accepted datagram waiting on the non-blocking ``sock``, in order of arrival."""
        out = []
        for _ in range(max_datagrams):
            try:
                data, addr = sock.recvfrom(64)
            except OSError:          # BlockingIOError: nothing more; ECONNREFUSED after an ICMP
                break
            msg = self.take(data, addr)
            if msg is not None:
                out.append(msg)
        return out


class Counted:
    """``bad`` and ``foreign`` of an end's decoder (``self._rx``), for its reports."""
    _rx: Decoder

    @property
    def bad(self) -> int:
        return self._rx.bad

    @property
    def foreign(self) -> int:
        return self._rx.foreign


def outstanding(sent: int, received: int) -> int:
    """How many of ``sent`` (a running count mod 2^32) have not been received yet. A receiver
    that is ahead (datagrams from a forger with the peer's ids, or written off and then
    arrived) has nothing outstanding."""
    missing = (sent - received) % COUNT_MOD
    return 0 if missing > COUNT_MOD // 2 else missing


class Stragglers:
    """The straggler rule for one counted stream (MAVLink or mocap, one direction): how many of
    the datagrams a FRAME or ANSWER counts are still missing. What the receiver gives up on
    after ``STRAGGLER_WAIT_S`` is written off, so later frames do not wait for it again; if a
    written-off datagram turns up after all, it is taken back off the list."""

    def __init__(self):
        self.lost = 0

    def missing(self, sent: int, received: int) -> int:
        ahead = outstanding(received, sent - self.lost)
        if ahead and self.lost:
            self.lost -= min(self.lost, ahead)
        return outstanding(sent - self.lost, received)

    def write_off(self, n: int) -> None:
        self.lost += n
