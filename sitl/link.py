"""The SITL's MAVLink endpoints (pymavlink): the vehicle link and the mocap publisher."""
from __future__ import annotations

import os
import select
import socket
import struct

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from gcs.signing import Verifier, enable_signing  # noqa: E402
from sitl.mocap_emu import MOCAP_SYSID, PoseSample, encode  # noqa: E402


class VehicleLink:
    """MAVLink 2 link of the vehicle (system 1, component 1). Garbage is dropped and counted."""

    def __init__(self, uri: str, sysid: int = 1, signing_key: bytes | None = None, log=None):
        self.conn = mavutil.mavlink_connection(uri, source_system=sysid, source_component=1,
                                               dialect="ardupilotmega")
        self.mav: mavlink.MAVLink = self.conn.mav          # encoder (signs when a key is set)
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self._rx = mavlink.MAVLink(None)                   # decoder only; see gcs/signing.py
        self._rx.robust_parsing = True
        self.verifier = None
        self._log = log or (lambda text: None)
        if signing_key is not None:
            enable_signing(self.mav, signing_key)
            self.verifier = Verifier(signing_key)
        self.bad_packets = 0
        self.received = 0
        self.sent = 0
        self.down = False          # emulated link loss: nothing goes out, nothing is acted on
        self.rejected_unsigned = 0
        self.encode_errors = 0

    def fileno(self) -> int:
        return self.conn.fd if self.conn.fd is not None else self.conn.port.fileno()

    def poll(self, timeout_s: float = 0.0) -> list:
        """All complete messages available now (waiting up to ``timeout_s`` for the first)."""
        out = []
        if timeout_s > 0:
            try:
                ready, _, _ = select.select([self.fileno()], [], [], timeout_s)
            except (OSError, ValueError):
                return out
            if not ready:
                return out
        for _ in range(5000):
            try:
                data = self.conn.recv(4096)
            except (OSError, socket.error):
                break
            if not data:
                break
            try:
                msgs = self._rx.parse_buffer(data) or []
            except Exception:  # pymavlink raises on some malformed input even in robust mode
                self.bad_packets += 1
                continue
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    self.bad_packets += 1
                elif self.verifier is not None and (why := self.verifier.check(m)) is not None:
                    self.rejected_unsigned += 1
                    if self.rejected_unsigned <= 20 or self.rejected_unsigned % 1000 == 0:
                        self._log(f"signing: ignored {m.get_type()} from {m.get_srcSystem()}/"
                                  f"{m.get_srcComponent()}: {why} (total {self.rejected_unsigned})")
                else:
                    self.received += 1
                    out.append(m)
        return out

    def send(self, msg, machinery: bool = False) -> None:
        """Send one message. ``machinery`` (the lockstep frame marker) ignores an emulated link loss."""
        if self.down and not machinery:
            return
        try:
            self.conn.mav.send(msg)
            self.sent += 1
        except OSError:
            pass
        except struct.error as e:   # a value out of its field's range must not stop the vehicle
            self.encode_errors += 1
            if self.encode_errors <= 5:
                self._log(f"dropped {msg.get_type()}: {e}")

    def close(self) -> None:
        self.conn.close()


class MocapPublisher:
    """Sends ATT_POS_MOCAP datagrams to the ground station's mocap port."""

    def __init__(self, host: str, port: int, signing_key: bytes | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr = (host, port)
        self.mav = mavlink.MAVLink(None, srcSystem=MOCAP_SYSID, srcComponent=1)
        self.sent = 0
        if signing_key is not None:
            enable_signing(self.mav, signing_key, link_id=1)

    def send(self, sample: PoseSample) -> None:
        msg = encode(self.mav, sample)
        try:
            self.sock.sendto(msg.pack(self.mav), self.addr)
            self.sent += 1
        except OSError:
            pass
        self.mav.seq = (self.mav.seq + 1) % 256

    def close(self) -> None:
        self.sock.close()
