"""MAVLink 2 message signing: key files, signing outgoing frames, verifying incoming ones.

Outgoing frames are signed by pymavlink (``mav.signing``). Incoming frames are verified here
rather than by pymavlink's parser, for one reason: pymavlink records a stream's timestamp
*before* it checks the signature, so a forged frame with a future timestamp would make every
later genuine frame of that stream look like a replay. Here a stream's timestamp only moves on
a frame whose signature is good. The rules are the MAVLink 2 ones: a 48-bit truncated SHA-256
over key + frame, timestamps in 10 us units since 2015-01-01 UTC, strictly increasing per
(link id, system, component), and a new stream at most one minute behind our clock.
Key handling: docs/security.md.

Time is the caller's: each side passes its own UTC clock (``unix_time_s``), so that the
ground station's one-clock rule holds and this module reads no clock itself.
"""
from __future__ import annotations

import hashlib
import struct
from collections.abc import Callable
from pathlib import Path

SIGNED_FLAG = 0x01
EPOCH_2015_S = 1420070400
NEW_STREAM_WINDOW = 60 * 100_000     # one minute, in 10 us units


class SigningKeyError(ValueError):
    pass


def load_key(path: str | Path) -> bytes:
    """A 32-byte key from a file: 64 hex digits, or else any passphrase (its SHA-256, as MAVProxy's
    ``signing setup`` does). The file should be readable by its owner only."""
    try:
        text = Path(path).read_text().strip()
    except OSError as e:
        raise SigningKeyError(f"{path}: cannot read signing key: {e.strerror or e}") from None
    if not text:
        raise SigningKeyError(f"{path}: signing key file is empty")
    try:
        raw = bytes.fromhex(text)
        if len(raw) == 32:
            return raw
    except ValueError:
        pass
    return hashlib.sha256(text.encode()).digest()


def timestamp_from_unix(unix_s: float) -> int:
    """MAVLink 2 signing timestamp: 10 us units since 2015-01-01 UTC."""
    return int((unix_s - EPOCH_2015_S) * 100_000)


def enable_signing(mav, key: bytes, unix_time_s: Callable[[], float], link_id: int = 0) -> None:
    """Sign everything the pymavlink encoder ``mav`` packs. Never parse incoming frames with this
    object: verification is :class:`Verifier`'s job (see the module docstring)."""
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp_from_unix(unix_time_s())


class Verifier:
    """Checks signatures and replays of decoded pymavlink messages; counts what it rejects."""

    def __init__(self, key: bytes, unix_time_s: Callable[[], float]):
        self.key = key
        self._unix_time_s = unix_time_s
        self.streams: dict[tuple[int, int, int], int] = {}
        self.rejected = {"unsigned": 0, "bad_signature": 0, "replay": 0}

    def check(self, msg) -> str | None:
        """None if the frame is genuine and new, else the reason it is rejected."""
        buf = bytes(msg.get_msgbuf())
        if len(buf) < 12 + 13 or buf[0] != 0xFD or not (buf[2] & SIGNED_FLAG):
            return self._reject("unsigned")
        link_id = buf[-13]
        tlow, thigh = struct.unpack("<IH", buf[-12:-6])
        ts = tlow + (thigh << 32)
        h = hashlib.sha256()
        h.update(self.key)
        h.update(buf[:-6])
        if h.digest()[:6] != buf[-6:]:
            return self._reject("bad_signature")
        stream = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        last = self.streams.get(stream)
        if last is not None and ts <= last:
            return self._reject("replay")
        if last is None and ts + NEW_STREAM_WINDOW < timestamp_from_unix(self._unix_time_s()):
            return self._reject("replay")
        self.streams[stream] = ts
        return None

    def _reject(self, why: str) -> str:
        self.rejected[why] += 1
        return why
