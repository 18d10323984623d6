"""The ground station's end of the lockstep channel (``contract.lockstep``): a loopback UDP
socket that receives the SITL's FRAME datagrams and sends it ANSWERs. Simulation machinery:
it exists only with ``gcs run --lockstep`` and the embedded SITL."""
from __future__ import annotations

import socket

from contract.lockstep import Answer, Counted, Decoder, Frame, encode


class LockstepPort(Counted):
    """Binds ``host:port`` (port 0: an ephemeral one, passed to the SITL's ``--lockstep``).
    The first well-formed FRAME's sender is the SITL; answers go to it. Garbage is counted in
    ``bad``, good datagrams from anyone else in ``foreign``; neither is acted on."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.host, self.port = self.sock.getsockname()[:2]
        self._rx = Decoder(Frame)
        self.frames = 0
        self.answers = 0

    def fileno(self) -> int:
        return self.sock.fileno()

    def poll(self, max_datagrams: int = 10_000) -> list[Frame]:
        """Every FRAME available now, in order of arrival (never waits)."""
        out = self._rx.drain(self.sock, max_datagrams)
        self.frames += len(out)
        return out

    def answer(self, msg: Answer) -> None:
        if self._rx.peer is None:
            return
        try:
            self.sock.sendto(encode(msg), self._rx.peer)
            self.answers += 1
        except OSError:
            pass

    def close(self) -> None:
        self.sock.close()
