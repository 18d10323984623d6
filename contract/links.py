"""The MAVLink links of both sides: a URI names one, a transport carries its bytes.

    udpin:HOST:PORT      listen for datagrams; answer every address heard from (HOST:PORT alone,
                         and udp:HOST:PORT, mean the same, as in pymavlink)
    udpout:HOST:PORT     send datagrams to HOST:PORT; hear the answers on the same socket
    tcp:HOST:PORT        connect to a TCP server (a vehicle, MAVProxy's tcpin, a network radio)
    tcpin:HOST:PORT      be the TCP server; one peer at a time, a new one once it has gone
    DEVICE[:BAUD]        a serial line: a USB autopilot or a telemetry radio, e.g.
    DEVICE[,BAUD]        /dev/ttyUSB0:57600 or /dev/ttyUSB0,57600 (pymavlink's own syntax is the
    serial:DEVICE[:BAUD] comma; its parser takes the colon form for a UDP address). BAUD
                         defaults to DEFAULT_BAUD, the telemetry radios' and ArduPilot's TELEM1.

Every transport is the same few calls, bytes in and bytes out (``Transport``): ``recv`` returns
what is there now (b"" when nothing), ``write`` sends one whole frame or drops it, and neither
ever raises: a link that breaks (a TCP peer gone, a USB cable pulled, a pseudo-terminal whose
other end closed) counts in ``errors``, reads nothing until it is back, and is reopened by the
transport itself (``REOPEN_EVERY`` reads apart). ``fileno`` stays the same descriptor for the
transport's whole life, whatever it is connected to, so a loop may ``select`` on it once and for
all (a TCP server's listening socket and then its peer, a serial device and its reopenings are
each put behind it with ``dup2``). Framing (datagram or stream) is the receiver's business:
``LinkSpec.stream`` tells ``contract.transport.Receiver`` which.

Writes never block the caller's loop: a stream's frame the kernel takes only in part keeps its
rest for the next write (frames stay whole on the wire), and while such a rest is pending a new
frame is dropped and counted in ``dropped`` (a 57600-baud radio full of setpoints). A serial
line also drops a frame while the driver's output queue holds more than ``MAX_QUEUE_S`` of the
line's time (``TIOCOUTQ``): stale commands queued behind each other are worse than lost ones
(a 19200-baud line carrying 100 Hz setpoints had an ARM acknowledged 12.8 s after it was sent).
A UART driver reports its queue; a pseudo-terminal reports 0, so over tests/ptyradio.py's
emulated line the guard does not act and the pty's own buffer (tens of kB) sets the latency.
The serial line's rate is ``LinkSpec.baud``, for the bandwidth check.
"""
from __future__ import annotations

import errno
import fcntl
import os
import socket
import struct
import termios
from dataclasses import dataclass
from typing import Protocol

DEFAULT_BAUD = 57600
REOPEN_EVERY = 100         # a broken link is tried again once every this many reads (~1 s at 100 Hz)
MAX_QUEUE_S = 0.1          # a serial line's output queue is kept under this much of its time
RCVBUF_BYTES = 4 << 20     # UDP: a burst of telemetry must not overflow the socket's buffer
KINDS = ("udpin", "udpout", "tcp", "tcpin", "serial")


@dataclass(frozen=True, slots=True)
class LinkSpec:
    """A parsed link URI. ``address``: ``(host, port)`` for UDP and TCP, the device path for serial."""
    kind: str                         # one of KINDS
    address: tuple[str, int] | str
    baud: int | None = None           # serial only: the line's rate, bit/s

    @property
    def stream(self) -> bool:
        """Bytes arrive as a stream (frames split anywhere), not as datagrams of whole frames."""
        return self.kind in ("tcp", "tcpin", "serial")

    @property
    def bytes_per_s(self) -> float | None:
        """A serial line's capacity each way: 10 bits a byte (8N1: a start and a stop bit)."""
        return None if self.baud is None else self.baud / 10.0

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.address}:{self.baud}"
        return f"{self.kind}:{self.address[0]}:{self.address[1]}"


def _host_port(text: str, uri: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{uri!r}: expected HOST:PORT after the scheme, e.g. 127.0.0.1:14550")
    return host, int(port)


def parse_link(uri: str) -> LinkSpec:
    """The link a URI names (the grammar is the module docstring's); ValueError saying why not."""
    uri = uri.strip()
    scheme, sep, rest = uri.partition(":")
    if sep and scheme in ("udpin", "udp"):
        return LinkSpec("udpin", _host_port(rest, uri))
    if sep and scheme in ("udpout", "tcp", "tcpin"):
        return LinkSpec(scheme, _host_port(rest, uri))
    if sep and scheme == "serial":
        uri = rest
    elif not uri.startswith("/") and not uri.upper().startswith("COM"):
        if ":" in uri and not uri.startswith(("/", ".")):
            return LinkSpec("udpin", _host_port(uri, uri))     # pymavlink's bare HOST:PORT
        raise ValueError(f"{uri!r}: not a link URI (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                         f"tcpin:HOST:PORT or a serial DEVICE[:BAUD])")
    device, baud = uri, DEFAULT_BAUD
    for sep in (":", ","):
        head, s, tail = uri.rpartition(sep)
        if s and head:
            if not tail.isdigit() or int(tail) <= 0:
                raise ValueError(f"{uri!r}: the baud rate after {sep!r} must be a positive whole number")
            device, baud = head, int(tail)
            break
    return LinkSpec("serial", device, baud)


class Transport(Protocol):
    spec: LinkSpec
    errors: int            # breaks and failed reads or writes (never raised)
    dropped: int           # whole frames not sent: the line was still busy with an earlier one

    def fileno(self) -> int: ...
    def recv(self, n: int = 4096) -> bytes: ...
    def write(self, buf: bytes) -> None: ...
    def close(self) -> None: ...


class UdpTransport:
    """Datagrams: ``udpin`` binds and answers every address it has heard from (pymavlink's
    ``mavudp`` does the same); ``udpout`` sends to its address and hears on the same socket."""

    def __init__(self, spec: LinkSpec):
        self.spec = spec
        self.errors = self.dropped = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        self.peers: list[tuple[str, int]] = []
        if spec.kind == "udpin":
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind(spec.address)
        else:
            self.peers.append((socket.gethostbyname(spec.address[0]), spec.address[1]))
        self.sock.setblocking(False)

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def fileno(self) -> int:
        return self.sock.fileno()

    def recv(self, n: int = 4096) -> bytes:
        try:
            data, addr = self.sock.recvfrom(65535)
        except OSError:           # nothing there; or ECONNREFUSED, an ICMP answer to a datagram sent
            return b""
        if self.spec.kind == "udpin" and addr not in self.peers:
            self.peers.append(addr)
        return data

    def write(self, buf: bytes) -> None:
        for addr in self.peers:
            try:
                self.sock.sendto(buf, addr)
            except OSError:
                self.errors += 1

    def close(self) -> None:
        self.sock.close()


class _StreamTransport:
    """What TCP and serial share: a stable descriptor, whole frames out, reopening when broken.
    Subclasses open the connection (``_open``: an object with ``fileno()``, or None) and close it."""

    def __init__(self, spec: LinkSpec):
        self.spec = spec
        self.errors = self.dropped = 0
        self._idle_r, self._idle_w = os.pipe()        # never readable: stands in while disconnected
        self._fd = os.dup(self._idle_r)               # the descriptor fileno() always returns
        self._conn = None
        self._pending = b""
        self._reads_down = 0

    def fileno(self) -> int:
        return self._fd

    @property
    def connected(self) -> bool:
        return self._conn is not None

    def _attach(self, conn) -> None:
        self._conn, self._pending = conn, b""
        os.dup2(conn.fileno(), self._fd)

    def _detach(self, count: bool = True) -> None:
        if self._conn is not None:
            os.dup2(self._idle_r, self._fd)      # first: the connection must not live on behind _fd
            self._close_conn()
            self._conn = None
            self.errors += count
        self._reads_down = 0

    def _reopen_due(self) -> bool:
        self._reads_down += 1
        return self._reads_down % REOPEN_EVERY == 1

    def recv(self, n: int = 4096) -> bytes:
        if self._conn is None:
            if self._reopen_due():
                self._try_open()
            if self._conn is None:
                return b""
        try:
            data = os.read(self._conn.fileno(), n)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:           # EIO: the other end of a pseudo-terminal closed, a USB device gone
            self._detach()
            return b""
        if not data and self._eof_is_gone():
            self._detach()
        return data

    def _eof_is_gone(self) -> bool:
        return True

    def write(self, buf: bytes) -> None:
        if self._conn is None:
            return
        if self._pending:
            self._flush()
            if self._pending:
                self.dropped += 1
                return
        self._pending = bytes(buf)
        self._flush()

    def _flush(self) -> None:
        try:
            n = os.write(self._conn.fileno(), self._pending)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:           # EPIPE, ECONNRESET, EIO
            self._detach()
            return
        self._pending = self._pending[n:]

    def _try_open(self) -> None:
        try:
            conn = self._open()
        except OSError:
            return
        if conn is not None:
            self._attach(conn)

    def close(self) -> None:
        self._detach(count=False)
        for fd in (self._fd, self._idle_r, self._idle_w):
            os.close(fd)


class TcpTransport(_StreamTransport):
    """``tcp``: connects at once (ConnectionRefusedError if nobody listens); after the server
    goes, tries again every ``REOPEN_EVERY`` reads with a short connect. ``tcpin``: listens, and
    takes one peer at a time."""
    CONNECT_TIMEOUT_S = 2.0      # the first connect
    RECONNECT_TIMEOUT_S = 0.05   # later ones hold the caller's loop at most this long

    def __init__(self, spec: LinkSpec):
        super().__init__(spec)
        self._listen = None
        if spec.kind == "tcpin":
            self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._listen.bind(spec.address)
            self._listen.listen(1)
            self._listen.setblocking(False)
            os.dup2(self._listen.fileno(), self._fd)       # readable when a peer connects
        else:
            try:
                self._attach(self._connect(self.CONNECT_TIMEOUT_S))
            except OSError:
                self.close()
                raise

    @property
    def local_port(self) -> int:
        sock = self._listen if self._listen is not None else self._conn
        return sock.getsockname()[1] if sock is not None else 0

    def _connect(self, timeout_s: float) -> socket.socket:
        sock = socket.create_connection(self.spec.address, timeout=timeout_s)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        return sock

    def _reopen_due(self) -> bool:
        return True if self._listen is not None else super()._reopen_due()

    def _open(self):
        if self._listen is None:
            return self._connect(self.RECONNECT_TIMEOUT_S)
        try:
            sock, _ = self._listen.accept()
        except (BlockingIOError, InterruptedError):
            return None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        return sock

    def _detach(self, count: bool = True) -> None:
        super()._detach(count)
        if self._listen is not None and self._listen.fileno() >= 0:
            os.dup2(self._listen.fileno(), self._fd)       # listen again for the next peer

    def _close_conn(self) -> None:
        self._conn.close()

    def close(self) -> None:
        super().close()
        if self._listen is not None:
            self._listen.close()

    @property
    def peer(self) -> tuple[str, int] | None:
        try:
            return None if self._conn is None else self._conn.getpeername()
        except OSError:
            return None


class SerialTransport(_StreamTransport):
    """A serial device at ``spec.baud``, raw 8N1, no flow control (pyserial sets the line up; the
    bytes go through the descriptor directly, non-blocking). Reopened after it breaks (a USB
    adapter unplugged and plugged back in comes back under the same name)."""

    def __init__(self, spec: LinkSpec):
        super().__init__(spec)
        try:
            self._attach(self._open())
        except OSError:
            self.close()
            raise

    def _open(self):
        import serial    # pyserial: only a serial link needs it
        try:
            port = serial.Serial(self.spec.address, self.spec.baud, timeout=0, write_timeout=0,
                                 rtscts=False, dsrdtr=False, xonxoff=False, exclusive=True)
        except (serial.SerialException, ValueError) as e:
            raise OSError(errno.ENODEV, f"{self.spec.address}: {e}") from None
        os.set_blocking(port.fileno(), False)
        return port

    def _eof_is_gone(self) -> bool:
        return False      # a tty with nothing to read returns EAGAIN; b"" is not a hang-up

    def write(self, buf: bytes) -> None:
        if self._conn is not None and self._queued() > MAX_QUEUE_S * self.spec.bytes_per_s:
            self.dropped += 1         # older frames are still waiting for the line: this one would be stale
            return
        super().write(buf)

    def _queued(self) -> int:
        """Bytes written but not yet sent by the line (0 where the driver cannot tell)."""
        try:
            return struct.unpack("i", fcntl.ioctl(self._conn.fileno(), termios.TIOCOUTQ, b"\0\0\0\0"))[0]
        except OSError:
            return 0

    def _close_conn(self) -> None:
        try:
            self._conn.close()
        except Exception:  # pyserial may fail to restore a vanished device's settings
            pass


def open_transport(spec: LinkSpec) -> Transport:
    """Open the link (OSError if it cannot be: a port in use, a device missing, a refused connect)."""
    if spec.kind in ("udpin", "udpout"):
        return UdpTransport(spec)
    if spec.kind in ("tcp", "tcpin"):
        return TcpTransport(spec)
    return SerialTransport(spec)
