"""The SITL's mocap poses served in Qualisys Track Manager's real-time protocol (QTM RT).

What a lab's QTM does, on loopback, to the same client code a lab flight uses (the
``motioncapture`` package's ``qualisys`` backend, which wraps Qualisys' own C++ SDK):

* **Ports.** QTM's base port (22222 by default) is its protocol 1.0 port; a client asking for a
  newer version connects to base + 1 (little-endian packets) and that is the port served here.
* **Packets.** Every packet is ``size`` (u32, header included) and ``type`` (u32) then its body,
  little-endian: 0 error, 1 command (a NUL-terminated string either way), 2 XML, 3 data,
  4 no more data, 6 event (one byte).
* **The control channel** (TCP): on connect, the command "QTM RT Interface connected"; then
  commands, each answered as QTM answers it: ``Version 1.19`` ("Version set to 1.19";
  versions 1.1 to 1.20, whose 6D settings are the XML written here), ``GetState`` (an event:
  1, connected), ``GetParameters 6D`` (the rigid bodies, in ``names`` order, and their Euler
  convention), ``QTMVersion``, ``ByteOrder``, ``StreamFrames AllFrames [UDP[:addr]:port]
  COMPONENTS``, ``StreamFrames Stop`` and ``GetCurrentFrame COMPONENTS``.
* **A data frame**: timestamp (i64, µs: the SITL's capture time), frame number (u32), the
  component count (u32), then each component: size (u32), type (u32), body count (u32), 2D
  drop rate and out-of-sync rate (u16 each, 0), then per body ``6DEuler`` (type 6): x, y, z
  (mm, f32) and three Euler angles (degrees, f32; QTM's default: rotations about x, then the
  new y, then the new z, R = Rx Ry Rz); ``6DEulerRes`` (type 12) adds the residual (mm, f32).
  A body not tracked in the frame is all NaN, as QTM sends it. ``3DNoLabels`` (type 2) is
  served empty: there are no markers.

The SITL's emulator decides what the lab sees (noise, latency, dropouts, frozen frames:
sitl/sensors/mocap.py); ``send_all`` turns the samples due in a step into frames, one per capture
instant, holding every named body, NaN where the emulator delivered none. Data frames go by
UDP to the port the client named (the ``motioncapture`` backend asks for UDP), else on the TCP
connection. ``sent`` counts data frames sent, the unit of lockstep's ``mocap_sent``.

The control channel runs in a thread of its own (a QTM answers commands while it streams);
the SITL's loop only calls ``send_all``. Frames due before a client asked for a stream are not
sent and not counted.
"""
from __future__ import annotations

import math
import socket
import struct
import threading
from collections.abc import Sequence

import numpy as np

from contract.frames import rotation_from_q_wxyz
from contract.mocap_axes import LabFrame, from_ned
from sitl.sensors.mocap import PoseSample

BASE_PORT = 22222
PACKET_ERROR, PACKET_COMMAND, PACKET_XML, PACKET_DATA, PACKET_NO_MORE_DATA, PACKET_EVENT = 0, 1, 2, 3, 4, 6
COMPONENT_3D_NO_LABELS, COMPONENT_6D_EULER, COMPONENT_6D_EULER_RES = 2, 6, 12
COMPONENTS = {"3dnolabels": COMPONENT_3D_NO_LABELS, "6deuler": COMPONENT_6D_EULER, "6deulerres": COMPONENT_6D_EULER_RES}
EVENT_CONNECTED = 1
VERSIONS = tuple((1, m) for m in range(1, 21))   # 6D settings in the <Bodies>/<Body> XML of 1.x, x <= 20
WELCOME = "QTM RT Interface connected"
_HEADER = struct.Struct("<II")
_NAN6 = (math.nan,) * 6


def packet(kind: int, body: bytes) -> bytes:
    return _HEADER.pack(_HEADER.size + len(body), kind) + body


def command(text: str) -> bytes:
    return packet(PACKET_COMMAND, text.encode() + b"\0")


def settings_6d_xml(names: Sequence[str], version: tuple[int, int]) -> bytes:
    bodies = "".join(f"<Body><Name>{n}</Name><RGBColor>16711680</RGBColor></Body>" for n in names)
    tag = f"QTM_Parameters_Ver_{version[0]}.{version[1]}"
    return (f"<{tag}><The_6D><Bodies>{len(names)}</Bodies>{bodies}"
            "<Euler><First>Roll</First><Second>Pitch</Second><Third>Yaw</Third></Euler>"
            f"</The_6D></{tag}>").encode() + b"\0"


def euler_xyz_deg(q_wxyz) -> np.ndarray:
    """QTM's default Euler angles of R_lab_from_body (a (w, x, y, z) quaternion):
    R = Rx(a1) Ry(a2) Rz(a3), degrees."""
    return rotation_from_q_wxyz(q_wxyz).as_euler("XYZ", degrees=True)


def data_frame(t_capture_s: float, frame_no: int, bodies: Sequence[tuple | None], components: Sequence[int],
               residual_mm: float = 0.0) -> bytes:
    """One data packet: ``bodies`` in the settings' order, each (pos_lab_mm (3,), euler_deg (3,))
    or None (not tracked: NaN)."""
    parts = []
    for comp in components:
        if comp == COMPONENT_3D_NO_LABELS:
            data = struct.pack("<IHH", 0, 0, 0)
        else:
            data = struct.pack("<IHH", len(bodies), 0, 0)
            for b in bodies:
                values = _NAN6 if b is None else (*b[0], *b[1])
                data += struct.pack("<6f", *values)
                if comp == COMPONENT_6D_EULER_RES:
                    data += struct.pack("<f", math.nan if b is None else residual_mm)
        parts.append(_HEADER.pack(_HEADER.size + len(data), comp) + data)
    body = struct.pack("<qII", int(round(t_capture_s * 1e6)), frame_no & 0xFFFFFFFF, len(parts)) + b"".join(parts)
    return packet(PACKET_DATA, body)


def parse_components(words: Sequence[str]) -> list[int] | None:
    """The components a StreamFrames or GetCurrentFrame command names, in order; None if one
    is not served here."""
    out = []
    for w in words:
        comp = COMPONENTS.get(w.lower())
        if comp is None:
            return None
        out.append(comp)
    return out


class QtmServer:
    """Serves the emulator's poses to one QTM RT client at a time (a new client replaces the old)."""

    def __init__(self, host: str, base_port: int, names: Sequence[str], lab: LabFrame, rate_hz: float,
                 residual_mm: float = 0.0):
        self.names = tuple(names)          # body id 1 (helicopter), 2 (pad), ... -> rigid-body name
        self.lab = lab
        self.rate_hz = rate_hz
        self.residual_mm = residual_mm
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listen.bind((host, base_port + 1))
        self._listen.listen(1)
        self.port = self._listen.getsockname()[1]
        self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._lock = threading.Lock()
        self._client: socket.socket | None = None
        self._stream: tuple | None = None        # (udp address or None for TCP, components)
        self._version = (1, 0)
        self._last: bytes | None = None          # the latest frame's body parts, for GetCurrentFrame
        self._last_frame: tuple | None = None
        self._stop = threading.Event()
        self.sent = 0
        self.not_streamed = 0                    # frames due while no client streamed
        self.commands = 0
        self.clients = 0
        self._thread = threading.Thread(target=self._serve, name="qtm-rt", daemon=True)
        self._thread.start()

    # ---------------------------------------------------------------- SITL loop side
    def send_all(self, samples: Sequence[PoseSample]) -> None:
        """The samples delivered in one step, as data frames: one per capture instant, in order."""
        frames: dict[float, dict[int, PoseSample]] = {}
        for s in samples:
            frames.setdefault(s.t_capture_s, {})[s.body] = s
        for t, bodies in frames.items():
            row = []
            for body_id in range(1, len(self.names) + 1):
                s = bodies.get(body_id)
                if s is None:
                    row.append(None)
                    continue
                pos_lab, q_lab = from_ned(self.lab, s.pos_ned_m, s.q_wxyz)
                row.append((pos_lab * 1000.0, euler_xyz_deg(q_lab)))
            frame_no = int(round(t * self.rate_hz))
            with self._lock:
                self._last_frame = (t, frame_no, row)
                stream = self._stream
                client = self._client
            if stream is None:
                self.not_streamed += 1
                continue
            data = data_frame(t, frame_no, row, stream[1], self.residual_mm)
            try:
                if stream[0] is not None:
                    self._udp.sendto(data, stream[0])
                elif client is not None:
                    client.sendall(data)
                self.sent += 1
            except OSError:
                self.not_streamed += 1

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            client, self._client = self._client, None
        for s in (client, self._listen):
            if s is not None:
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
                s.close()
        self._thread.join(2.0)
        self._udp.close()

    # ---------------------------------------------------------------- control channel (thread)
    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, peer = self._listen.accept()
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                old, self._client, self._stream = self._client, conn, None
                self._version = (1, 0)
            if old is not None:
                old.close()
            self.clients += 1
            try:
                conn.sendall(command(WELCOME))
                self._commands(conn, peer)
            except OSError:
                pass
            with self._lock:
                if self._client is conn:
                    self._client, self._stream = None, None
            conn.close()

    def _commands(self, conn: socket.socket, peer) -> None:
        buf = b""
        while not self._stop.is_set():
            data = conn.recv(65536)
            if not data:
                return
            buf += data
            while len(buf) >= _HEADER.size:
                size, kind = _HEADER.unpack_from(buf)
                if size < _HEADER.size or size > 1 << 20:
                    return                      # not this protocol: hang up, as QTM does
                if len(buf) < size:
                    break
                body, buf = buf[_HEADER.size:size], buf[size:]
                if kind == PACKET_COMMAND:
                    self.commands += 1
                    reply = self._answer(body.split(b"\0", 1)[0].decode(errors="replace").strip(), peer)
                    if reply:
                        conn.sendall(reply)

    def _answer(self, cmd: str, peer) -> bytes:
        words = cmd.split()
        verb = words[0].lower() if words else ""
        if verb == "version":
            if len(words) == 1:
                return command(f"Version is {self._version[0]}.{self._version[1]}")
            try:
                major, minor = (int(x) for x in words[1].split("."))
            except ValueError:
                return packet(PACKET_ERROR, b"Parse error\0")
            if (major, minor) not in VERSIONS:
                return command(f"Version NOT supported")
            self._version = (major, minor)
            return command(f"Version set to {major}.{minor}")
        if verb in ("getstate", "getlastevent"):
            return packet(PACKET_EVENT, bytes([EVENT_CONNECTED]))
        if verb == "getparameters":
            if not any(w.lower() in ("6d", "all") for w in words[1:]):
                return packet(PACKET_ERROR, b"Parameters not served by the SITL\0")
            return packet(PACKET_XML, settings_6d_xml(self.names, self._version))
        if verb == "qtmversion":
            return command("QTM Version is 2.17 (SITL emulation)")
        if verb == "byteorder":
            return command("Byte order is little endian")
        if verb == "streamframes":
            return self._stream_frames(words[1:], peer)
        if verb == "getcurrentframe":
            comps = parse_components(words[1:])
            if not comps:
                return packet(PACKET_ERROR, b"Parse error\0")
            with self._lock:
                last = self._last_frame
            if last is None:
                return packet(PACKET_NO_MORE_DATA, b"")
            return data_frame(last[0], last[1], last[2], comps, self.residual_mm)
        return packet(PACKET_ERROR, b"Parse error\0")

    def _stream_frames(self, args: list[str], peer) -> bytes:
        if args and args[0].lower() == "stop":
            with self._lock:
                self._stream = None
            return b""                          # QTM answers a stream command with the stream itself
        if not args or args[0].lower() != "allframes":
            return packet(PACKET_ERROR, b"Only StreamFrames AllFrames is served by the SITL\0")
        rest, dest = args[1:], None
        if rest and rest[0].upper().startswith("UDP"):
            spec = rest.pop(0).split(":")[1:]   # UDP:port or UDP:addr:port
            try:
                dest = (spec[0] if len(spec) == 2 else peer[0], int(spec[-1]))
            except (IndexError, ValueError):
                return packet(PACKET_ERROR, b"Parse error\0")
        comps = parse_components(rest)
        if not comps:
            return packet(PACKET_ERROR, b"Parse error\0")
        with self._lock:
            self._stream = (dest, comps)
        return b""
