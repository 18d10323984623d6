"""The link a mission needs, and whether a link can carry it. Pure arithmetic on pymavlink's own
message lengths; no I/O.

What a flight keeps on the link, each way (sporadic traffic, commands with their ACKs,
parameters, texts, the origin, is left to the margin):

* up: ``SET_ATTITUDE_TARGET`` at the control rate (one per tick: the ground station ticks on each
  helicopter pose, so the mocap's rate, 100 Hz in every shipped world), the pose forwarded to the
  autopilot's estimator (``VISION_POSITION_ESTIMATE`` at the mission's ``extnav.rate_hz``), the
  1 Hz ``HEARTBEAT``;
* down: the vehicle's 1 Hz ``HEARTBEAT`` and the streams the ground station asks for
  (``gcs.io.streams.STREAMS``).

A frame's length is MAVLink 2's: 10 header bytes, the payload at its full length (extensions
included: MAVLink 2 drops trailing zero bytes, which only shortens a frame), 2 CRC bytes, and the
13-byte signature when signing is on.

A link's capacity: UDP and TCP are not limited here (loopback, Ethernet, Wi-Fi carry megabits).
A serial link at ``baud`` moves ``baud / 10`` bytes a second each way (8N1: a start bit, 8 data
bits, a stop bit), but a serial MAVLink link is in practice a SiK telemetry radio, and what it
carries is less (ArduPilot wiki, "SiK Radio - Advanced Configuration"): without ECC about 90 %
of its air rate in one direction, half that with ECC (the Golay code doubles every byte sent),
and the two directions share the air (TDM). With the air rate at the serial rate (the defaults
are 64 kbit/s on air, 57600 baud serial) and ECC on, that is 0.9 x 0.5 = 0.45 of ``baud / 10``,
for both directions together: ``SERIAL_USABLE_FRACTION``. A 57600-baud radio therefore budgets
2592 B/s, against the 5760 B/s its serial line moves each way.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from contract.mav import mavlink
from gcs.estimation.extnav import ExtNavConfig
from gcs.io.streams import STREAMS, Stream

CONTROL_RATE_HZ = 100.0        # one setpoint per helicopter pose: the mocap's frame rate (worlds' mocap.rate_hz)
HEARTBEAT_HZ = 1.0
BITS_PER_BYTE = 10             # 8N1
SIK_EFFICIENCY = 0.9           # one direction without ECC, of the air rate (ArduPilot wiki)
SIK_ECC_FACTOR = 0.5           # ECC on: half the data rate
SERIAL_USABLE_FRACTION = SIK_EFFICIENCY * SIK_ECC_FACTOR
HEADER_BYTES, CRC_BYTES, SIGNATURE_BYTES = 10, 2, mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
LINK_KINDS = ("udp", "tcp", "serial")


class HasExtNav(Protocol):
    """What of a mission's configuration this needs (``gcs.app.config.StationConfig`` has it)."""
    extnav: ExtNavConfig


@dataclass(frozen=True, slots=True)
class Flow:
    """One message kept on the link at a rate. ``key`` is what sets the rate, for the refusal."""
    name: str
    up: bool                  # ground station -> vehicle
    rate_hz: float
    frame_bytes: int
    key: str

    @property
    def bytes_per_s(self) -> float:
        return self.rate_hz * self.frame_bytes


def frame_bytes(name: str, signing: bool = False) -> int:
    """A MAVLink 2 frame of message ``name`` at its full payload length, signed or not."""
    payload = mavlink.mavlink_map[getattr(mavlink, f"MAVLINK_MSG_ID_{name}")].unpacker.size
    return HEADER_BYTES + payload + CRC_BYTES + (SIGNATURE_BYTES if signing else 0)


def flows(extnav: ExtNavConfig, signing: bool = False, control_rate_hz: float = CONTROL_RATE_HZ,
          streams: tuple[Stream, ...] = STREAMS) -> tuple[Flow, ...]:
    """Every message a flight keeps on the link, both ways."""
    up = [Flow("SET_ATTITUDE_TARGET", True, control_rate_hz, frame_bytes("SET_ATTITUDE_TARGET", signing),
               "the control rate: one setpoint per mocap pose"),
          Flow("HEARTBEAT", True, HEARTBEAT_HZ, frame_bytes("HEARTBEAT", signing), "fixed")]
    if extnav.enabled:
        up.insert(1, Flow("VISION_POSITION_ESTIMATE", True, extnav.rate_hz,
                          frame_bytes("VISION_POSITION_ESTIMATE", signing), "the mission's extnav.rate_hz"))
    down = [Flow("HEARTBEAT", False, HEARTBEAT_HZ, frame_bytes("HEARTBEAT", signing), "fixed")]
    down += [Flow(s.name, False, s.rate_hz, frame_bytes(s.name, signing), "gcs/io/streams.py") for s in streams]
    return tuple(up + down)


def capacity_bytes_per_s(link_kind: str, baud: int | None) -> float | None:
    """What a mission may plan to use of the link, both directions together, B/s; None: not limited."""
    if link_kind not in LINK_KINDS:
        raise ValueError(f"unknown link kind {link_kind!r} (one of {', '.join(LINK_KINDS)})")
    if link_kind != "serial":
        return None
    if baud is None or baud <= 0:
        raise ValueError("a serial link needs its baud rate")
    return SERIAL_USABLE_FRACTION * baud / BITS_PER_BYTE


def bandwidth_problem(config: HasExtNav, link_kind: str, baud: int | None = None, *, signing: bool = False,
                      control_rate_hz: float = CONTROL_RATE_HZ) -> str | None:
    """None if the link carries what the mission keeps on it, else why not, naming the rates to
    lower, largest first. ``link_kind``: "udp", "tcp" or "serial" (``baud`` then required)."""
    cap = capacity_bytes_per_s(link_kind, baud)
    fs = flows(config.extnav, signing, control_rate_hz)
    need = sum(f.bytes_per_s for f in fs)
    if cap is None or need <= cap:
        return None
    big = sorted((f for f in fs if f.key != "fixed"), key=lambda f: -f.bytes_per_s)
    parts = ", ".join(f"{f.name} {f.rate_hz:g} Hz {'up' if f.up else 'down'} {f.bytes_per_s:.0f} B/s ({f.key})"
                      for f in big[:3])
    return (f"the serial link at {baud} baud carries about {cap:.0f} B/s of MAVLink both ways "
            f"({SERIAL_USABLE_FRACTION:.2f} of {baud // BITS_PER_BYTE} B/s: a SiK radio with ECC), this mission "
            f"needs {need:.0f} B/s{' signed' if signing else ''}; lower {parts}, or use a faster link")
