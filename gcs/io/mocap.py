"""Mocap sources behind one small interface, chosen by URI.

* ``mavlink-udp://HOST:PORT`` (default): ATT_POS_MOCAP datagrams from a mocap bridge, one
  MAVLink component id per rigid body (1 = helicopter, 2 = pad). This is what the SITL's
  emulator sends and what a Vicon/OptiTrack-to-MAVLink bridge sends in the lab.
* ``vicon://HOST``, ``optitrack://HOST``, ``qualisys://HOST[:BASE_PORT]``, ``vrpn://HOST``:
  a real system (or the SITL serving QTM's protocol) through the ``motioncapture`` library
  (extras ``gcs[lab]`` and ``gcs[test]``); the mission's ``mocap_lab`` names the rigid bodies
  and the lab frame, converted to NED/FRD by contract/mocap_axes.py.
"""
from __future__ import annotations

import os
import select
import socket
import struct
import threading
from dataclasses import dataclass
from typing import Protocol
from urllib.parse import urlparse

import numpy as np

from contract.mocap_axes import SYSTEM_AXES, LabFrame, lab_frame, to_ned
from contract.mocap_wire import decode
from contract.signing import Verifier
from contract.transport import Receiver
from gcs.estimation.estimator import PoseSample
from gcs.io.clock import monotonic_s, sleep_s, unix_time_s


class MocapSource(Protocol):
    def fileno(self) -> int: ...
    def poll(self, now_s: float) -> list[PoseSample]: ...
    def close(self) -> None: ...


class MavlinkMocapSource:
    """Receives ATT_POS_MOCAP on a UDP port. Garbage and foreign messages are dropped and counted."""

    def __init__(self, host: str = "127.0.0.1", port: int = 14570, signing_key: bytes | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self._rx = Receiver(Verifier(signing_key, unix_time_s) if signing_key is not None else None)
        self.foreign = 0
        self.received = 0

    def fileno(self) -> int:
        return self.sock.fileno()

    def poll(self, now_s: float) -> list[PoseSample]:
        out: list[PoseSample] = []
        # drain: a tick must see every pose sent before it
        for m in self._rx.drain(lambda: self.sock.recv(2048), 100_000):
            pose = decode(m)
            if pose is None:
                self.foreign += 1
                continue
            self.received += 1
            out.append(PoseSample(pose.body, pose.t_capture_s, pose.pos_ned_m, pose.q_wxyz, now_s))
        return out

    @property
    def bad(self) -> int:
        """Datagrams or frames dropped as garbage, or for failing the signature check."""
        return self._rx.bad + self._rx.rejected

    def close(self) -> None:
        self.sock.close()


# The motioncapture 1.1 qualisys backend streams by UDP to this fixed port of its own (it binds
# 0.0.0.0:6734, so one such client per machine at a time). One empty QTM data frame sent there on
# loopback returns its waitForNextFrame, so that the reader thread can see its stop event.
QUALISYS_CLIENT_UDP_PORT = 6734
JOIN_S = 1.0               # how long close() waits for the reader thread
CONNECT_RETRY_S = 0.2


@dataclass(frozen=True, slots=True)
class LabConfig:
    """What the mission says of the lab's system (``mocap_lab``, docs/missions.md): the rigid
    bodies' names, the lab frame (contract/mocap_axes.py) and the system's latency, subtracted
    from a pose's arrival time (the ``motioncapture`` client reports no capture time)."""
    heli_body: str = "heli"
    pad_body: str = "pad"
    axes: str = "auto"
    origin_ned_m: tuple = (0.0, 0.0, 0.0)
    heading_offset_deg: float = 0.0
    latency_s: float = 0.0

    @classmethod
    def from_section(cls, sec) -> "LabConfig":
        return cls(sec["heli_body"], sec["pad_body"], sec["axes"], tuple(float(v) for v in sec["origin_ned_m"]),
                   float(sec["heading_offset_deg"]), float(sec["latency_s"]))

    def frame(self, kind: str) -> LabFrame:
        axes = SYSTEM_AXES.get(kind, "z_up") if self.axes == "auto" else self.axes
        return lab_frame(axes, self.origin_ned_m, self.heading_offset_deg)


def _connect(mc_connect, kind: str, cfg: dict, wait_s: float, alive):
    """``motioncapture.connect``, retried while the server may still be starting (the embedded
    SITL) for ``wait_s`` of wall time; the last error is raised."""
    deadline = monotonic_s() + wait_s
    while True:
        try:
            return mc_connect(kind, cfg)
        except RuntimeError:
            if monotonic_s() >= deadline or (alive is not None and not alive()):
                raise
        sleep_s(CONNECT_RETRY_S)


class MotionCaptureSource:
    """A lab system through the ``motioncapture`` library (Vicon, OptiTrack, Qualisys, VRPN...),
    or the SITL serving one of their protocols (``sitl run --mocap-protocol qualisys``).

    A reader thread waits for the system's frames (``waitForNextFrame`` releases the GIL) and
    queues each frame's named bodies, in the lab's axes; ``poll`` hands them over, converted to
    NED/FRD, stamped with the time of the poll (the ground station's clock: in lockstep, the
    frame's; the client gives no capture time, so the capture time is that less
    ``LabConfig.latency_s``). A body missing from a frame, or reported with a non-finite pose,
    is not tracked: no sample, counted in ``lost``, never its last pose again. A body's pose
    repeated bit for bit (a frozen tracker: real poses are never bit-identical) is dropped,
    counted in ``repeated``. Of the frames one poll finds, each body's newest pose is used; the
    older are counted in ``superseded``. ``received`` counts frames handed over, the unit of a
    lockstep FRAME's ``mocap_sent`` for the SITL's QTM server.

    ``close`` sets the stop event, wakes the thread where the client can be woken (qualisys),
    joins it for ``JOIN_S`` and only then closes the pipe and drops the client. A thread that
    does not end (a client blocked on a dead server: the library's wait never returns) is left
    as it is, pipe and client kept, and said in ``leaked``.
    """

    def __init__(self, kind: str, host: str, port: int | None, lab: LabConfig = LabConfig(),
                 connect_wait_s: float = 0.0, alive=None, mc_connect=None, realtime: bool = True):
        if mc_connect is None:
            import motioncapture  # optional dependency: pip install 'gcs[lab]' (the test extra has it)
            mc_connect = motioncapture.connect
        cfg = {"hostname": host or "localhost"}
        if port is not None:
            cfg["port"] = str(port)
        self.kind = kind
        self.port = port
        self.lab = lab
        # In real time a pose's receive time is its frame's arrival at the reader thread, not the
        # poll that hands it over (up to a tick later): the latency check and the estimator see
        # the real jitter. In lockstep the poll's simulated time, so that a seed stays a flight.
        self.realtime = realtime
        self._frame_lab = lab.frame(kind)
        self._roles = {lab.heli_body: "heli", lab.pad_body: "pad"}
        self._mc = _connect(mc_connect, kind, cfg, connect_wait_s, alive)
        self._lock = threading.Lock()
        self._pending: list[tuple[float, dict]] = []
        self._stop = threading.Event()
        self._last: dict[str, tuple] = {}
        self.received = 0                      # frames handed over by poll
        self.bad = 0                           # the client's errors while waiting for a frame
        self.lost = {"heli": 0, "pad": 0}      # frames in which the body was not tracked
        self.repeated = {"heli": 0, "pad": 0}
        self.superseded = 0
        self.queue_max_s = 0.0                 # longest wall time a frame waited for its poll
        self.leaked = False
        self._r, self._w = os.pipe()
        os.set_blocking(self._r, False)
        os.set_blocking(self._w, False)
        self._thread = threading.Thread(target=self._loop, name=f"mocap-{kind}", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._mc.waitForNextFrame()
            except RuntimeError:
                self.bad += 1
                sleep_s(0.01)
                continue
            if self._stop.is_set():
                break
            seen = {}
            for name, body in self._mc.rigidBodies.items():
                role = self._roles.get(name)
                if role is not None:
                    q = body.rotation
                    seen[role] = (np.array(body.position, dtype=float), np.array([q.w, q.x, q.y, q.z], dtype=float))
            with self._lock:
                self._pending.append((monotonic_s(), seen))
            try:
                os.write(self._w, b"x")
            except BlockingIOError:            # the pipe is full of wake-ups: poll drains them all
                pass

    def fileno(self) -> int:
        return self._r

    def poll(self, now_s: float) -> list[PoseSample]:
        try:
            while os.read(self._r, 4096):
                pass
        except BlockingIOError:
            pass
        with self._lock:
            frames, self._pending = self._pending, []
        if not frames:
            return []
        t_wall = monotonic_s()
        newest: dict[str, tuple] = {}
        for t_arrived, seen in frames:
            self.received += 1
            self.queue_max_s = max(self.queue_max_s, t_wall - t_arrived)
            for role in ("pad", "heli"):
                pose = seen.get(role)
                if pose is None or not (np.all(np.isfinite(pose[0])) and np.all(np.isfinite(pose[1]))
                                        and float(pose[1] @ pose[1]) > 0.5):
                    self.lost[role] += 1
                    continue
                key = (pose[0].tobytes(), pose[1].tobytes())
                if self._last.get(role) == key:
                    self.repeated[role] += 1
                    continue
                self._last[role] = key
                if role in newest:
                    self.superseded += 1
                newest[role] = (pose, t_arrived)
        out = []
        for role in ("pad", "heli"):          # the pad first, as the SITL's MAVLink stream sends it
            if role in newest:
                (pos, q), t_arrived = newest[role]
                pos, q = to_ned(self._frame_lab, pos, q)
                t_rx = now_s - (t_wall - t_arrived) if self.realtime else now_s
                out.append(PoseSample(role, t_rx - self.lab.latency_s, pos, q, t_rx))
        return out

    def health(self) -> dict:
        return {"kind": self.kind, "frames": self.received, "lost": dict(self.lost), "repeated": dict(self.repeated),
                "superseded": self.superseded, "client_errors": self.bad, "queue_max_s": round(self.queue_max_s, 6),
                "latency_s": self.lab.latency_s, "leaked": self.leaked}

    def _wake(self) -> None:
        if self.kind != "qualisys":
            return                             # other clients return on their stream's next frame
        body = struct.pack("<qII", 0, 0, 0)
        frame = struct.pack("<II", 8 + len(body), 3) + body
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.sendto(frame, ("127.0.0.1", QUALISYS_CLIENT_UDP_PORT))
            except OSError:
                pass

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._wake()
        self._thread.join(JOIN_S)
        if self._thread.is_alive():
            self.leaked = True                 # it may still write: keep the pipe and the client
            return
        os.close(self._r)
        os.close(self._w)
        self._mc = None                        # the client disconnects (and frees its UDP port)


LAB_SCHEMES = ("vicon", "optitrack", "qualisys", "vrpn", "mock")


def open_mocap(uri: str, signing_key: bytes | None = None, lab: LabConfig = LabConfig(),
               connect_wait_s: float = 0.0, alive=None, realtime: bool = True) -> MocapSource:
    """The source a URI names: ``mavlink-udp://HOST:PORT`` (or ``HOST:PORT``), or
    ``vicon://HOST``, ``optitrack://HOST``, ``qualisys://HOST[:BASE_PORT]``, ``vrpn://HOST``
    (the ``motioncapture`` client; ``lab`` names its bodies and axes; ``realtime``: False in
    lockstep, where a pose is stamped with the poll's simulated time)."""
    u = urlparse(uri if "://" in uri else f"mavlink-udp://{uri}")
    if u.scheme == "mavlink-udp":
        return MavlinkMocapSource(u.hostname or "127.0.0.1", u.port if u.port is not None else 14570, signing_key)
    if u.scheme not in LAB_SCHEMES:
        raise ValueError(f"unknown mocap scheme {u.scheme!r} in {uri!r} (mavlink-udp, {', '.join(LAB_SCHEMES)})")
    return MotionCaptureSource(u.scheme, u.hostname or "", u.port, lab, connect_wait_s, alive, realtime=realtime)


def wait_readable(fds: list[int], timeout_s: float) -> list[int]:
    try:
        r, _, _ = select.select(fds, [], [], max(0.0, timeout_s))
    except (OSError, ValueError):
        return []
    return r
