"""The one MAVLink 2 receive path of both sides: bytes in, parsed and verified messages out.

Garbage is dropped and counted, never raised: bytes pymavlink cannot frame or whose CRC is
wrong count in ``bad``; with a signing key, frames that fail the signature or replay check
(``contract.signing.Verifier``) count in ``rejected``. pymavlink's parser never sees the key
(see contract/signing.py for why).

Datagrams and streams differ in one rule. UDP carries whole frames, so a partial frame left at
the end of a datagram is garbage (kept, it would swallow the start of the next, genuine
datagram). A stream (TCP, a serial line: ``contract.links``) splits frames anywhere, so a
partial frame is kept for the next read (``Receiver(stream=True)``), and a frame whose CRC
fails is re-scanned from the byte after its start marker: a 0xFD in line noise announces a
frame of up to 280 bytes, and pymavlink alone would throw away every genuine frame that false
length covers. On a stream a message id the dialect does not know counts as such a failure too:
pymavlink cannot check its CRC (it has no CRC_EXTRA for it) and would pass it on as
``UNKNOWN_n``, the false frame that noise makes most often.
"""
from __future__ import annotations

from collections.abc import Callable

from contract.mav import mavlink
from contract.signing import Verifier


class Receiver:
    def __init__(self, verifier: Verifier | None = None, on_reject: Callable | None = None, stream: bool = False):
        self._mav = mavlink.MAVLink(None)        # decoder only
        self._mav.robust_parsing = True
        self.stream = stream
        self.verifier = verifier
        self._on_reject = on_reject              # on_reject(msg, reason) for each rejected frame
        self.bad = 0
        self.rejected = 0
        self.accepted = 0

    def parse(self, data: bytes) -> list:
        """The genuine messages in one datagram (or, on a stream, completed by these bytes)."""
        try:
            msgs = self._parse_stream(data) if self.stream else (self._mav.parse_buffer(data) or [])
        except Exception:  # pymavlink raises on some malformed input even in robust mode
            self.bad += 1
            self._forget_partial()
            return []
        if self._mav.buf_len() and not self.stream:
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

    def _parse_stream(self, data: bytes) -> list:
        """Every frame these bytes complete; a partial one stays in the parser. A frame that fails
        its CRC gives back all but its first byte to be scanned again (see the module docstring)."""
        mav, out = self._mav, []
        m = mav.parse_char(data)
        while m is not None:
            unknown = m.get_type().startswith("UNKNOWN_")
            out.append(mavlink.MAVLink_bad_data(m.data, "unknown message id") if unknown else m)
            if unknown or (m.get_type() == "BAD_DATA" and m.reason != "Bad prefix" and len(m.data) > 1):
                rest = bytes(m.data[1:]) + bytes(mav.buf[mav.buf_index:])
                self._forget_partial()
                m = mav.parse_char(rest)
            else:
                m = mav.parse_char(b"")
        if mav.buf_index > 4096:               # pymavlink frees its buffer only once it is empty
            del mav.buf[:mav.buf_index]
            mav.buf_index = 0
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
