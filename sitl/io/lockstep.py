"""The SITL's end of the lockstep channel (``contract.lockstep``): FRAME datagrams out to the
ground station's lockstep port, its ANSWERs in. Simulation machinery: an emulated MAVLink link
loss (``VehicleLink.down``) does not touch it."""
from __future__ import annotations

import select
import socket

from contract.lockstep import Answer, Counted, Decoder, Frame, encode


class LockstepClient(Counted):
    """Sends to ``host:port``; accepts answers from that address only. Garbage is counted in
    ``bad``, good datagrams from anyone else in ``foreign``; neither is acted on."""

    def __init__(self, host: str, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
        self.sock.setblocking(False)
        self.addr = (socket.gethostbyname(host), port)
        self._rx = Decoder(Answer, peer=self.addr)
        self.frames_sent = 0

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, frame: Frame) -> None:
        try:
            self.sock.sendto(encode(frame), self.addr)
            self.frames_sent += 1
        except OSError:
            pass

    def poll(self, timeout_s: float = 0.0) -> list[Answer]:
        """Every ANSWER available now (waiting up to ``timeout_s`` for the first datagram)."""
        if timeout_s > 0:
            try:
                ready, _, _ = select.select([self.sock], [], [], timeout_s)
            except (OSError, ValueError):
                return []
            if not ready:
                return []
        return self._rx.drain(self.sock)

    def close(self) -> None:
        self.sock.close()
