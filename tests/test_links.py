"""Links (issue 13): the URI grammar, and every transport (UDP, TCP, a serial line on a pair of
pseudo-terminals) carrying a real MAVLink exchange between the ground station's link and the
SITL's link with its autopilot emulator: heartbeats both ways, a command and its ACK. Garbage
on a serial line is dropped and counted, never fatal; a stream keeps frames split across reads."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import pytest

from contract.ids import GUIDED_NOGPS
from contract.links import DEFAULT_BAUD, LinkSpec, parse_link
from contract.mav import mavlink
from contract.transport import Receiver
from gcs.io.link import VehicleLink
from gcs.io.vehicle_events import CommandResult, VehicleStatus, fold_all
from procs import ROOT
from ptyradio import PtyRadio
from sitl.autopilot.emulator import Autopilot
from sitl.io.link import VehicleLink as SitlLink
from sitl.physics.world import Battery

VEHICLE = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


# ================================================================= the URI grammar
@pytest.mark.parametrize("uri, spec", [
    ("udpin:127.0.0.1:14550", LinkSpec("udpin", ("127.0.0.1", 14550))),
    ("udp:0.0.0.0:14550", LinkSpec("udpin", ("0.0.0.0", 14550))),
    ("127.0.0.1:14550", LinkSpec("udpin", ("127.0.0.1", 14550))),
    ("udpout:10.0.0.2:14550", LinkSpec("udpout", ("10.0.0.2", 14550))),
    ("tcp:127.0.0.1:5760", LinkSpec("tcp", ("127.0.0.1", 5760))),
    ("tcpin:0.0.0.0:5760", LinkSpec("tcpin", ("0.0.0.0", 5760))),
    ("/dev/ttyUSB0:57600", LinkSpec("serial", "/dev/ttyUSB0", 57600)),
    ("/dev/ttyUSB0,921600", LinkSpec("serial", "/dev/ttyUSB0", 921600)),
    ("serial:/dev/ttyACM0:115200", LinkSpec("serial", "/dev/ttyACM0", 115200)),
    ("/dev/serial/by-id/usb-3DR_Radio-if00", LinkSpec("serial", "/dev/serial/by-id/usb-3DR_Radio-if00", DEFAULT_BAUD)),
])
def test_link_uris(uri, spec):
    assert parse_link(uri) == spec


@pytest.mark.parametrize("uri", ["tcp:5760", "udpin:host:port", "/dev/ttyUSB0:fast", "/dev/ttyUSB0,0", "ttyUSB0",
                                 "tcpin:127.0.0.1:70000"])
def test_bad_link_uris_say_why(uri):
    with pytest.raises(ValueError, match=repr(uri).strip("'")[:6]):
        parse_link(uri)


def test_serial_rate_is_exposed_for_the_bandwidth_check():
    spec = parse_link("/dev/ttyUSB0:57600")
    assert spec.stream and spec.baud == 57600 and spec.bytes_per_s == 5760.0
    assert not parse_link("udpin:127.0.0.1:0").stream and parse_link("udpin:127.0.0.1:0").bytes_per_s is None


# ================================================================= a real exchange over each transport
class Vehicle:
    """The SITL's own link and autopilot emulator, stepped by hand (no physics)."""

    def __init__(self, uri: str):
        self.link = SitlLink(uri)
        self.ap = Autopilot(self.link.mav, 0.56, 2600.0)
        self.heard: list = []

    def step(self, t_s: float) -> None:
        for m in self.link.poll(0.0):
            self.heard.append(m.get_type())
            self.ap.handle(m, t_s)
        for m in self.ap.telemetry(t_s, None, 0.0, Battery(), False):
            self.link.send(m)


def exchange(gcs: VehicleLink, vehicle: Vehicle, seconds: float = 3.0, until_done: bool = True):
    """Both ends at 100 Hz until the vehicle has heard the ground station's heartbeat and the
    ground station has the result of its SET_MODE (or for ``seconds``); returns (status, results)."""
    status, results, t0 = VehicleStatus(), [], time.monotonic()
    commanded = False
    while time.monotonic() - t0 < seconds:
        t = time.monotonic() - t0
        vehicle.step(t)
        events = gcs.poll(t)
        status = fold_all(status, events, t)
        results += [e for e in events if isinstance(e, CommandResult)]
        gcs.service(t)
        if gcs.vehicle_seen and not commanded:
            gcs.set_mode(GUIDED_NOGPS, t)
            commanded = True
        if until_done and results and "HEARTBEAT" in vehicle.heard:
            break
        time.sleep(0.01)
    return status, results


def assert_exchanged(gcs: VehicleLink, vehicle: Vehicle, status, results) -> None:
    assert status.sysid == 1 and gcs.vehicle_seen, "no vehicle heartbeat at the ground station"
    assert "HEARTBEAT" in vehicle.heard, "no ground-station heartbeat at the vehicle"
    assert [(r.kind, r.accepted) for r in results] == [("MODE GUIDED_NOGPS", True)]
    assert vehicle.ap.mode == GUIDED_NOGPS
    assert gcs.bad_packets == 0 and vehicle.link.bad_packets == 0


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_udp_link_exchange():
    gcs = VehicleLink("udpin:127.0.0.1:0")
    vehicle = Vehicle(f"udpout:127.0.0.1:{gcs.local_port}")
    try:
        assert_exchanged(gcs, vehicle, *exchange(gcs, vehicle))
    finally:
        gcs.close()
        vehicle.link.close()


@pytest.mark.parametrize("server", ["vehicle", "gcs"])
def test_tcp_link_exchange(server):
    port = free_port()
    if server == "vehicle":          # sitl run --mavlink tcpin:...; gcs run --connect tcp:...
        vehicle = Vehicle(f"tcpin:127.0.0.1:{port}")
        gcs = VehicleLink(f"tcp:127.0.0.1:{port}")
    else:
        gcs = VehicleLink(f"tcpin:127.0.0.1:{port}")
        vehicle = Vehicle(f"tcp:127.0.0.1:{port}")
    fd = gcs.fileno()
    try:
        assert_exchanged(gcs, vehicle, *exchange(gcs, vehicle))
        assert gcs.fileno() == fd        # one descriptor for the link's life: a loop selects on it once
        assert gcs.peer.startswith("127.0.0.1:")
    finally:
        gcs.close()
        vehicle.link.close()


def test_tcp_connect_refused_is_an_oserror():
    with pytest.raises(OSError):
        VehicleLink(f"tcp:127.0.0.1:{free_port()}")


def test_serial_link_exchange_over_a_pty_pair():
    radio = PtyRadio()
    gcs = VehicleLink(f"{radio.a}:57600")
    vehicle = Vehicle(f"{radio.b},57600")      # pymavlink's comma form too
    try:
        assert gcs.baud == 57600 and gcs.peer == f"{radio.a}:57600"
        assert_exchanged(gcs, vehicle, *exchange(gcs, vehicle))
    finally:
        gcs.close()
        vehicle.link.close()
        radio.close()


def test_serial_garbage_is_dropped_and_counted_never_fatal():
    """Line noise on the vehicle-to-ground direction: bursts of junk between frames, a false
    0xFD start marker (a frame of up to 280 bytes announced by noise), and a byte flipped inside
    a frame. The link drops and counts them, and the exchange still completes."""
    seen = {"n": 0}

    def noise(direction: int, data: bytes) -> bytes:
        if direction != 1 or not data:
            return data
        seen["n"] += 1
        if seen["n"] % 7 == 3:
            return b"\x00\xffjunk\xfd\x30\x00" + data      # junk and a false start marker
        if seen["n"] % 7 == 5 and len(data) > 12:
            return data[:10] + bytes([data[10] ^ 0x55]) + data[11:]
        return data

    radio = PtyRadio(garbage=noise)
    gcs = VehicleLink(f"{radio.a}:57600")
    vehicle = Vehicle(f"{radio.b}:57600")
    try:
        status, results = exchange(gcs, vehicle, seconds=2.5, until_done=False)
        assert gcs.vehicle_seen and [r.accepted for r in results] == [True]
        assert gcs.bad_packets > 0 and vehicle.link.bad_packets == 0
        assert gcs.rx_count > 0
    finally:
        gcs.close()
        vehicle.link.close()
        radio.close()


def test_serial_device_that_goes_away_is_counted_and_not_fatal():
    radio = PtyRadio()
    gcs = VehicleLink(f"{radio.a}:57600")
    radio.close()                       # the "radio" unplugged: reads fail with EIO
    try:
        for k in range(300):
            gcs.poll(k * 0.01)
            gcs.service(k * 0.01)
        assert gcs.link_errors >= 1
    finally:
        gcs.close()


def test_missing_serial_device_is_an_oserror():
    with pytest.raises(OSError):
        VehicleLink("/dev/no-such-radio:57600")


# ================================================================= stream framing
def test_a_stream_keeps_a_frame_split_across_reads():
    frame = VEHICLE.heartbeat_encode(2, 3, 0, 0, 4).pack(VEHICLE)
    rx = Receiver(stream=True)
    assert rx.parse(frame[:7]) == [] and rx.bad == 0
    assert [m.get_type() for m in rx.parse(frame[7:] + frame[:3])] == ["HEARTBEAT"]
    assert [m.get_type() for m in rx.parse(frame[3:])] == ["HEARTBEAT"] and rx.bad == 0


def test_a_false_start_marker_does_not_swallow_the_frames_after_it():
    """0xFD with a length of 200 in line noise: pymavlink alone waits for 212 bytes and drops
    them all when the CRC fails; the stream receiver scans them again."""
    frames = b"".join(VEHICLE.heartbeat_encode(2, 3, 0, 0, k).pack(VEHICLE) for k in range(10))
    rx = Receiver(stream=True)
    got = rx.parse(b"\xfd\xc8\x00\x00" + frames) + rx.parse(frames)
    good = [m.system_status for m in got if m.get_type() == "HEARTBEAT"]
    assert good == list(range(10)) * 2 and rx.bad >= 1


# ================================================================= the SITL process on each link
@pytest.mark.integration
@pytest.mark.parametrize("kind", ["tcp", "serial"])
def test_sitl_process_speaks_over(kind, tmp_path):
    """``sitl run --mavlink tcpin:...`` / ``--mavlink /dev/pts/N:57600``: a ground-station link
    hears the SITL's heartbeat and gets its SET_MODE answered."""
    radio = PtyRadio(57600) if kind == "serial" else None
    port = free_port()
    uri_sitl, uri_gcs = ((f"tcpin:127.0.0.1:{port}", f"tcp:127.0.0.1:{port}") if kind == "tcp"
                         else (f"{radio.b}:57600", f"{radio.a}:57600"))
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--mavlink", uri_sitl, "--mocap-out", "127.0.0.1:9"],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    gcs = None
    try:
        t0 = time.monotonic()
        while gcs is None and time.monotonic() - t0 < 20:
            try:
                gcs = VehicleLink(uri_gcs)
            except ConnectionRefusedError:      # the SITL is still starting
                time.sleep(0.2)
        assert gcs is not None, proc.stderr.read() if proc.poll() is not None else "no tcpin"
        status, results, commanded = VehicleStatus(), [], False
        while time.monotonic() - t0 < 30 and not results:
            t = time.monotonic() - t0
            events = gcs.poll(t)
            status = fold_all(status, events, t)
            results += [e for e in events if isinstance(e, CommandResult)]
            gcs.service(t)
            if gcs.vehicle_seen and not commanded:
                gcs.set_mode(GUIDED_NOGPS, t)
                commanded = True
            time.sleep(0.01)
        assert [(r.kind, r.accepted) for r in results] == [("MODE GUIDED_NOGPS", True)]
        assert status.sysid == 1 and gcs.bad_packets == 0
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        if gcs is not None:
            gcs.close()
        if radio is not None:
            radio.close()


def test_a_serial_frame_is_dropped_while_the_line_is_behind(monkeypatch):
    """The output-queue guard (contract.links.MAX_QUEUE_S): with more than 0.1 s of the line's time
    queued a frame is dropped and counted, not queued behind stale ones. A pseudo-terminal does
    not report its queue (TIOCOUTQ reads 0), so the queue is faked here; a UART driver reports it."""
    from contract.links import SerialTransport
    radio = PtyRadio()
    t = SerialTransport(parse_link(f"{radio.a}:57600"))
    try:
        monkeypatch.setattr(t, "_queued", lambda: 577)      # 0.1 s at 5760 B/s is 576 B
        t.write(b"x" * 40)
        assert t.dropped == 1
        monkeypatch.setattr(t, "_queued", lambda: 0)
        t.write(b"y" * 40)
        assert t.dropped == 1
    finally:
        t.close()
        radio.close()


@pytest.mark.realtime
@pytest.mark.integration
def test_hover_mission_flies_over_a_460800_baud_serial_line(tmp_path):
    """``sitl run --mavlink /dev/pts/B:460800`` and ``gcs run --connect /dev/pts/A:460800`` over a
    line relayed at 460800 baud (46 kB/s each way; 57600 is refused by the bandwidth check, as
    the mission's setpoints and forwarded poses need about 9 kB/s up): the hover mission lands,
    at 100 Hz setpoints."""
    from procs import MISSIONS, run_gcs
    baud = 460800
    radio = PtyRadio(baud)
    mocap = free_port(socket.SOCK_DGRAM)
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--mavlink", f"{radio.b}:{baud}",
                             "--mocap-out", f"127.0.0.1:{mocap}"], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        code, s, log = run_gcs(tmp_path, MISSIONS / "hover.yaml", "--connect", f"{radio.a}:{baud}", "--mocap",
                               f"mavlink-udp://127.0.0.1:{mocap}", "--max-wall-time", "150", timeout=200)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        radio.close()
    assert code == 0 and s["outcome"] == "landed", log
    assert s["realtime"]["setpoint_rate_hz"] > 90 and s["link"]["bad_packets"] == 0
    assert radio.moved[0] > 0.5 * 5100 * 20          # the setpoints (5.1 kB/s) really went over the line
