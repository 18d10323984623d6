"""The SITL's QTM RT server (sitl/io/qualisys.py) read by the real client, the motioncapture
package's qualisys backend, through gcs.io.mocap.MotionCaptureSource: the poses arrive in NED/FRD
as served, an untracked body is no pose (counted), and the reader thread starts and stops
cleanly, again and again (no exception, no thread left, its pipe closed).

motioncapture.connect holds the GIL while it handshakes, so the server runs in a child process."""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from contract.frames import q_wxyz_from_euler
from contract.mocap_axes import lab_frame
from gcs.io.mocap import LabConfig, MotionCaptureSource, open_mocap

pytest.importorskip("motioncapture")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HELI_NED = np.array([1.0, -0.5, -1.2])
HELI_Q = q_wxyz_from_euler(0.05, 0.2, 1.0)
PAD_NED = np.array([3.0, 0.2, -0.5])
PAD_Q = q_wxyz_from_euler(0.0, 1.047, 0.0)

# A bounded server: up to 30 s of 100 Hz frames (the pad untracked in every 4th), or until its stdin closes.
SERVER = f"""
import socket, sys, threading, time
import numpy as np
from contract.mocap_axes import lab_frame
from sitl.io.qualisys import QtmServer
from sitl.sensors.mocap import PoseSample
with socket.socket() as s:
    s.bind(("127.0.0.1", 0)); base = s.getsockname()[1] - 1
srv = QtmServer("127.0.0.1", base, ("copter", "plate"), lab_frame("z_up", (0.5, 0.0, 0.0), 30.0), 100.0)
print(base, flush=True)
done = threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), done.set()), daemon=True).start()
for k in range(3000):
    if done.is_set():
        break
    t = 0.01 * k
    due = [PoseSample(1, t, np.array({list(HELI_NED)}), np.array({list(HELI_Q)}))]
    if k % 4:
        due.append(PoseSample(2, t, np.array({list(PAD_NED)}), np.array({list(PAD_Q)})))
    srv.send_all(due)
    time.sleep(0.01)
srv.close()
"""

LAB = LabConfig(heli_body="copter", pad_body="plate", origin_ned_m=(0.5, 0.0, 0.0), heading_offset_deg=30.0)


@pytest.fixture
def server(qualisys_client_turn):
    proc = subprocess.Popen([sys.executable, "-c", SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONPATH=ROOT))
    try:
        yield int(proc.stdout.readline())
    finally:
        proc.stdin.close()
        proc.wait(timeout=10)


def _collect(src, n_frames: int, timeout_s: float = 10.0) -> list:
    out, deadline = [], time.monotonic() + timeout_s
    while src.received < n_frames and time.monotonic() < deadline:
        time.sleep(0.02)
        out += src.poll(time.monotonic())
    return out


def test_served_poses_arrive_in_ned_through_the_real_client(server):
    src = open_mocap(f"qualisys://127.0.0.1:{server}", lab=LAB, connect_wait_s=10.0)
    try:
        samples = _collect(src, 40)
    finally:
        src.close()
    heli = [s for s in samples if s.body == "heli"]
    pad = [s for s in samples if s.body == "pad"]
    assert heli and pad
    for s in heli:             # float32 millimetres and degrees on the wire
        assert np.allclose(s.pos_ned_m, HELI_NED, atol=1e-5)
        assert np.allclose(s.q_wxyz, HELI_Q, atol=1e-5)
        assert s.t_s == s.t_rx_s               # the client gives no capture time; latency_s 0
    for s in pad:
        assert np.allclose(s.pos_ned_m, PAD_NED, atol=1e-5)
        assert np.allclose(s.q_wxyz, PAD_Q, atol=1e-5)
    h = src.health()
    assert h["lost"]["pad"] >= 1 and h["lost"]["heli"] == 0      # every 4th frame: the pad untracked
    # the poses never change: all but the first of each body are repeats, never passed on twice
    assert h["repeated"]["heli"] >= 1
    assert h["leaked"] is False


def test_reader_thread_starts_and_stops_cleanly_again_and_again(server):
    threads0 = {t.ident for t in threading.enumerate()}
    for _ in range(3):
        src = MotionCaptureSource("qualisys", "127.0.0.1", server, LAB, connect_wait_s=10.0)
        _collect(src, 5)
        assert src.received >= 5
        r, w = src.fileno(), src._w
        src.close()
        src.close()                                 # twice is harmless
        assert not src._thread.is_alive() and not src.leaked
        for fd in (r, w):                           # the pipe closed, after the thread ended
            with pytest.raises(OSError):
                os.fstat(fd)
    assert {t.ident for t in threading.enumerate()} == threads0


def test_a_dead_server_before_close_is_reported_not_hidden():
    """The library's wait never returns once its server is gone (it spins): close() says so
    and keeps the pipe the thread may still write, rather than closing it under the thread."""
    class Stuck:
        rigidBodies = {}

        def waitForNextFrame(self):
            time.sleep(3.0)

    src = MotionCaptureSource("vicon", "127.0.0.1", None, LAB, mc_connect=lambda kind, cfg: Stuck())
    src.close()
    assert src.leaked and src.health()["leaked"]
    os.fstat(src.fileno())                          # still open


@pytest.mark.parametrize("realtime", [True, False])
def test_a_lab_pose_is_stamped_at_its_arrival_in_real_time(realtime):
    """In real time a pose's receive time is its frame's arrival at the reader thread, not the
    poll that hands it over later (so a latency check can see the jitter); in lockstep the
    poll's simulated time (a seed stays a flight)."""
    from gcs.io.clock import monotonic_s

    class Body:
        position = (1.0, 2.0, 0.5)
        rotation = type("Q", (), {"w": 1.0, "x": 0.0, "y": 0.0, "z": 0.0})()

    class OneFrame:
        def __init__(self):
            self.sent = False
            self.rigidBodies = {}

        def waitForNextFrame(self):
            if self.sent:
                time.sleep(0.05)
                return
            self.sent, self.rigidBodies = True, {LAB.heli_body: Body()}

    src = MotionCaptureSource("vicon", "127.0.0.1", None, LAB, mc_connect=lambda kind, cfg: OneFrame(),
                              realtime=realtime)
    try:
        t_arrived = monotonic_s()
        time.sleep(0.3)                             # the frame waits for its poll
        now = monotonic_s()
        (s,) = [p for p in src.poll(now) if p.body == "heli"]
    finally:
        src.close()
    if realtime:
        assert now - s.t_rx_s >= 0.25 and s.t_rx_s >= t_arrived - 0.05
    else:
        assert s.t_rx_s == now
    assert s.t_s == pytest.approx(s.t_rx_s - LAB.latency_s)
