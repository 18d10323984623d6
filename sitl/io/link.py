"""The SITL's MAVLink endpoints (pymavlink): the vehicle link and the mocap publisher.

The vehicle link goes over any of ``contract.links``' transports (``sitl run --mavlink
udpout:HOST:PORT``, ``tcpin:HOST:PORT``, a serial device ``/dev/pts/N:57600`` ...)."""
from __future__ import annotations

import select
import socket
import struct
import time

from contract.ids import AUTOPILOT_COMPID, MOCAP_SYSID, VEHICLE_SYSID
from contract.links import open_transport, parse_link
from contract.mav import mavlink
from contract.mocap_wire import encode
from contract.signing import Verifier, enable_signing
from contract.transport import Receiver
from sitl.sensors.mocap import PoseSample

unix_time_s = time.time      # the SITL's UTC clock, for signing timestamps only


class VehicleLink:
    """MAVLink 2 link of the vehicle (system 1, component 1). Garbage is dropped and counted."""

    def __init__(self, uri: str, sysid: int = VEHICLE_SYSID, signing_key: bytes | None = None, log=None):
        self.spec = parse_link(uri)
        self.conn = open_transport(self.spec)              # bytes in and out
        self.mav: mavlink.MAVLink = mavlink.MAVLink(self.conn, srcSystem=sysid, srcComponent=AUTOPILOT_COMPID)
        self._log = log or (lambda text: None)
        verifier = None
        if signing_key is not None:
            enable_signing(self.mav, signing_key, unix_time_s)
            verifier = Verifier(signing_key, unix_time_s)
        self._rx = Receiver(verifier, on_reject=self._rejected, stream=self.spec.stream)
        self.sent = 0
        self.down = False          # emulated link loss: nothing goes out, nothing is acted on
        self.encode_errors = 0
        self.received_from: dict[int, int] = {}   # genuine messages received per source system

    @property
    def bad_packets(self) -> int:
        return self._rx.bad

    @property
    def rejected_unsigned(self) -> int:
        return self._rx.rejected

    @property
    def received(self) -> int:
        return self._rx.accepted

    def _rejected(self, m, why: str) -> None:
        n = self._rx.rejected
        if n <= 20 or n % 1000 == 0:
            self._log(f"signing: ignored {m.get_type()} from {m.get_srcSystem()}/"
                      f"{m.get_srcComponent()}: {why} (total {n})")

    def fileno(self) -> int:
        return self.conn.fileno()

    def poll(self, timeout_s: float = 0.0) -> list:
        """All complete messages available now (waiting up to ``timeout_s`` for the first).
        They are counted per source system (``received_from``, the lockstep accounting) even
        while the link is emulated ``down``: they did arrive; the emulation is that nobody acts
        on them."""
        if timeout_s > 0:
            try:
                ready, _, _ = select.select([self.fileno()], [], [], timeout_s)
            except (OSError, ValueError):
                return []
            if not ready:
                return []
        msgs = self._rx.drain(lambda: self.conn.recv(4096))
        for m in msgs:
            src = m.get_srcSystem()
            self.received_from[src] = self.received_from.get(src, 0) + 1
        return msgs

    def send(self, msg) -> None:
        """Send one message; nothing goes out while the link is emulated ``down``."""
        if self.down:
            return
        try:
            self.mav.send(msg)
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
            enable_signing(self.mav, signing_key, unix_time_s, link_id=1)

    def send(self, sample: PoseSample) -> None:
        msg = encode(self.mav, sample.body, sample.t_capture_s, sample.pos_ned_m, sample.q_wxyz)
        try:
            self.sock.sendto(msg.pack(self.mav), self.addr)
            self.sent += 1
        except OSError:
            pass
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_all(self, samples) -> None:
        for s in samples:
            self.send(s)

    def close(self) -> None:
        self.sock.close()
