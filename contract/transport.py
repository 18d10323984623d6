"""The one MAVLink 2 receive path of both sides: datagrams in, parsed and verified messages out.

Garbage is dropped and counted, never raised: bytes pymavlink cannot frame or whose CRC is
wrong count in ``bad``, and so does a partial frame left at the end of a datagram (UDP carries
whole frames; kept, it would swallow the start of the next, genuine datagram); with a signing
key, frames that fail the signature or replay check (``contract.signing.Verifier``) count in
``rejected``. pymavlink's parser never sees the key (see contract/signing.py for why).
"""
from __future__ import annotations

from collections.abc import Callable

from contract.mav import mavlink
from contract.signing import Verifier


class Receiver:
    def __init__(self, verifier: Verifier | None = None, on_reject: Callable | None = None):
        self._mav = mavlink.MAVLink(None)        # decoder only
        self._mav.robust_parsing = True
        self.verifier = verifier
        self._on_reject = on_reject              # on_reject(msg, reason) for each rejected frame
        self.bad = 0
        self.rejected = 0
        self.accepted = 0

    def parse(self, data: bytes) -> list:
        """The genuine messages in one datagram."""
        try:
            msgs = self._mav.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed input even in robust mode
            self.bad += 1
            self._forget_partial()
            return []
        if self._mav.buf_len():
            self.bad += 1
            self._forget_partial()
        out = []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.bad += 1
                continue
            if self.verifier is not None and (why := self.verifier.check(m)) is not None:
                self.rejected += 1
                if self._on_reject is not None:
                    self._on_reject(m, why)
                continue
            self.accepted += 1
            out.append(m)
        return out

    def _forget_partial(self) -> None:
        """Drop what pymavlink keeps of an incomplete frame: a datagram never continues in the next."""
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink.HEADER_LEN_V1 + 2

    def drain(self, recv: Callable[[], bytes], max_datagrams: int = 5000) -> list:
        """Parse every datagram ``recv()`` returns until it has none (empty bytes or an error)."""
        out = []
        for _ in range(max_datagrams):
            try:
                data = recv()
            except OSError:          # includes BlockingIOError: nothing more to read
                break
            if not data:
                break
            out.extend(self.parse(data))
        return out
