"""Mocap sources behind one small interface, chosen by URI.

* ``mavlink-udp://HOST:PORT`` (default): ATT_POS_MOCAP datagrams from a mocap bridge, one
  MAVLink component id per rigid body (1 = helicopter, 2 = pad). This is what the SITL's
  emulator sends and what a Vicon/OptiTrack-to-MAVLink bridge sends in the lab.
* ``vicon://HOST``, ``optitrack://HOST``, ``qualisys://HOST``, ``vrpn://HOST`` ...: a real
  system through the ``motioncapture`` library (optional extra ``gcs[lab]``), with rigid
  bodies named ``heli`` and ``pad`` and a z-up world converted to NED (x north kept).
"""
from __future__ import annotations

import os
import select
import socket
from typing import Protocol
from urllib.parse import urlparse

import numpy as np

from contract.mocap_wire import decode
from contract.signing import Verifier
from contract.transport import Receiver
from gcs.estimation.estimator import PoseSample
from gcs.io.clock import unix_time_s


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


class MotionCaptureSource:  # pragma: no cover - needs a real mocap system on the network
    """A real lab system through the ``motioncapture`` library (Vicon, OptiTrack, Qualisys, VRPN...)."""

    def __init__(self, kind: str, host: str, clock):
        import threading

        import motioncapture  # optional dependency: pip install 'gcs[lab]'
        from scipy.spatial.transform import Rotation
        self._mc = motioncapture.connect(kind, {"hostname": host})
        self._clock = clock
        self._lock = threading.Lock()
        self._pending: list[PoseSample] = []
        # z-up world (x north, y west, z up) -> NED: a rotation of pi about x.
        self._r_ned_from_world = Rotation.from_euler("x", np.pi)
        self._r, self._w = os.pipe()
        os.set_blocking(self._r, False)
        threading.Thread(target=self._loop, daemon=True).start()

    def _loop(self) -> None:
        from scipy.spatial.transform import Rotation
        while True:
            self._mc.waitForNextFrame()
            now = self._clock.now()
            for name, body in self._mc.rigidBodies.items():
                if name not in ("heli", "pad"):
                    continue
                q = body.rotation
                r_world = Rotation.from_quat([q.x, q.y, q.z, q.w])
                r_ned = self._r_ned_from_world * r_world * self._r_ned_from_world.inv()
                pos = self._r_ned_from_world.apply(np.asarray(body.position, float))
                with self._lock:
                    self._pending.append(PoseSample(name, now, pos, r_ned.as_quat(scalar_first=True), now))
            os.write(self._w, b"x")

    def fileno(self) -> int:
        return self._r

    def poll(self, now_s: float) -> list[PoseSample]:
        try:
            os.read(self._r, 4096)
        except BlockingIOError:
            pass
        with self._lock:
            out, self._pending = self._pending, []
        return out

    def close(self) -> None:
        os.close(self._r)
        os.close(self._w)


def open_mocap(uri: str, clock, signing_key: bytes | None = None) -> MocapSource:
    u = urlparse(uri if "://" in uri else f"mavlink-udp://{uri}")
    if u.scheme == "mavlink-udp":
        return MavlinkMocapSource(u.hostname or "127.0.0.1", u.port if u.port is not None else 14570, signing_key)
    return MotionCaptureSource(u.scheme, u.hostname or "", clock)


def wait_readable(fds: list[int], timeout_s: float) -> list[int]:
    try:
        r, _, _ = select.select(fds, [], [], max(0.0, timeout_s))
    except (OSError, ValueError):
        return []
    return r
