"""Third-party ground stations against `sitl run`: do they see the SITL as they would see ArduPilot?

Issue 9's "done when": MAVProxy shows no fence breach against `sitl run`, and MAVSDK reads yaw 0
at heading 0. Each test starts a real-time `sitl run` (no lockstep, bounded by `--max-sim-time`)
on loopback UDP and points an unmodified ground station at it, as a user would point it at an
ArduPilot vehicle (docs/interop.md). The vehicle sits on the ground, disarmed.

What each check needs from the emulator is said in its failure messages, with the ArduPilot
source it must follow. Every wait is bounded; every child process is ended in a ``finally``.
"""
from __future__ import annotations

import asyncio
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.integration

# MAVProxy re-sends its stream request (REQUEST_DATA_STREAM, MAV_DATA_STREAM_ALL at its
# `streamrate`, 4 Hz) every 15 s (mavproxy.py: msg_period = periodic_event(1.0/15), started just
# after it prints "Connect"), and once at start-up only if a vehicle heartbeat is already waiting
# then. A vehicle that starts beside it is therefore asked within 15 s, not at once: the window
# runs that long after "Connect", plus a margin; MAVPROXY_START_S bounds its start-up.
MAVPROXY_STREAM_REREQUEST_S = 15.0
MAVPROXY_MARGIN_S = 6.0
MAVPROXY_START_S = 15.0
MIN_STREAMED = 4                # SYS_STATUS and ATTITUDE copies that must reach MAVProxy
YAW_TOL_DEG = 1.0
MAVSDK_SAMPLES = 5
MAVSDK_PROBE_TIMEOUT_S = 25.0   # the whole MAVSDK client process, start to exit
SITL_MAX_SIM_TIME_S = 30.0      # the SITL ends by itself even if a test is killed


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_sitl(tmp_path: Path, mav_port: int, world: Path | None = None) -> subprocess.Popen:
    """`sitl run` in real time, sending its MAVLink to 127.0.0.1:mav_port (as `gcs run` starts it,
    gcs/app/cli.py _start_sitl, without lockstep or mocap)."""
    cmd = [sys.executable, "-m", "sitl", "run", "--mavlink", f"udpout:127.0.0.1:{mav_port}",
           "--mocap-out", f"127.0.0.1:{_free_udp_port()}", "--max-sim-time", str(SITL_MAX_SIM_TIME_S),
           "--exit-with-parent"]
    if world is not None:
        cmd += ["--world", str(world)]
    log = open(tmp_path / "sitl.log", "w")
    try:
        return subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"))
    finally:
        log.close()


def _stop(proc: subprocess.Popen | None) -> None:
    """End a child we started: SIGTERM to its process group, then SIGKILL if it lingers."""
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5.0)
    except ProcessLookupError:
        pass


def _tail(path: Path, n: int = 30) -> str:
    """The last n lines of a child's output, up to its shutdown (MAVProxy's "Unloading module"
    list and its log thread's EOFError at SIGTERM say nothing about the vehicle)."""
    lines = path.read_text(errors="replace").splitlines() if path.exists() else []
    end = next((i for i, line in enumerate(lines) if line.startswith("Unloading module")), len(lines))
    return "\n".join(lines[:end][-n:])


class MissingArduPilotBehaviour(AssertionError):
    """The emulator lacks an ArduPilot behaviour the third-party tool relies on (the message names it)."""


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise MissingArduPilotBehaviour(message)


# ---------------------------------------------------------------------------------------- MAVProxy

def test_mavproxy_sees_streams_and_no_fence_breach(tmp_path):
    """MAVProxy 1.8.74, headless, with its default modules (the fence module among them), until
    the streams have come, or for 21 s after it printed "Connect". Its `--out` relays what the
    vehicle sent to a socket read here; its tlog holds what it sent to the vehicle.

    Needs from the emulator: REQUEST_DATA_STREAM honoured with ArduPilot's stream groups
    (EXT_STAT carries SYS_STATUS, EXTRA1 ATTITUDE), and SYS_STATUS with the GEOFENCE health bit
    set while there is no breach."""
    from contract.mav import mavlink, mavutil
    import MAVProxy  # noqa: F401  (in the test extra: a missing MAVProxy fails the test, never skips it)

    mav_port = _free_udp_port()
    relay = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=254)
    relay_port = relay.port.getsockname()[1]
    out_path = tmp_path / "mavproxy.out"
    sitl = mavproxy = None
    counts: dict[str, int] = {}
    fence_health: list[bool] = []
    first_sys_status_s = None
    try:
        sitl = _start_sitl(tmp_path, mav_port)
        with open(out_path, "w") as out:
            mavproxy = subprocess.Popen(
                [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpin:127.0.0.1:{mav_port}",
                 f"--out=udpout:127.0.0.1:{relay_port}", "--non-interactive",
                 "--state-basedir", str(tmp_path / "mavproxy"), "--aircraft", "sitl",
                 "--cmd", "set flushlogs 1"],   # its tlog is whole when it is killed
                cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                start_new_session=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        t0 = time.monotonic()
        deadline = t0 + MAVPROXY_START_S
        connected = False
        while time.monotonic() < deadline:
            if not connected and "Connect " in out_path.read_text(errors="replace"):
                connected = True
                deadline = time.monotonic() + MAVPROXY_STREAM_REREQUEST_S + MAVPROXY_MARGIN_S
            m = relay.recv_match(blocking=True, timeout=0.2)
            if m is None or m.get_srcSystem() != 1:
                continue
            kind = m.get_type()
            counts[kind] = counts.get(kind, 0) + 1
            if kind == "SYS_STATUS":
                bit = mavlink.MAV_SYS_STATUS_GEOFENCE
                fence_health.append(bool(m.onboard_control_sensors_health & bit))
                if first_sys_status_s is None:
                    first_sys_status_s = time.monotonic()
            enough = min(counts.get("SYS_STATUS", 0), counts.get("ATTITUDE", 0)) >= MIN_STREAMED
            if enough and time.monotonic() - first_sys_status_s > 1.0:
                break               # MAVProxy has had a second to judge the SYS_STATUS it relayed
        window_s = time.monotonic() - t0
    finally:
        _stop(mavproxy)             # a clean SIGTERM exit lists its modules ("Unloading module ...")
        _stop(sitl)
        relay.close()

    output = out_path.read_text(errors="replace")
    shown = f"\n--- MAVProxy output ---\n{_tail(out_path)}\n--- sitl ---\n{_tail(tmp_path / 'sitl.log', 10)}"
    sent = _mavproxy_requests(tmp_path / "mavproxy")

    assert "Detected vehicle 1:1" in output, "MAVProxy never saw the SITL's HEARTBEAT (system 1, component 1)" + shown
    assert "Unloading module fence" in output, "MAVProxy's fence module was not loaded: the check would prove nothing" + shown
    assert sent, (f"MAVProxy sent no REQUEST_DATA_STREAM in {window_s:.1f} s (it re-requests every "
                  f"{MAVPROXY_STREAM_REREQUEST_S:.0f} s): the window is too short for this MAVProxy" + shown)
    _require(counts.get("SYS_STATUS", 0) >= MIN_STREAMED and counts.get("ATTITUDE", 0) >= MIN_STREAMED, (
        f"MAVProxy asked for telemetry with REQUEST_DATA_STREAM {sent} and in {window_s:.1f} s received "
        f"SYS_STATUS x{counts.get('SYS_STATUS', 0)}, ATTITUDE x{counts.get('ATTITUDE', 0)} "
        f"(wanted >= {MIN_STREAMED} each; all received: {counts}). The emulator must honour REQUEST_DATA_STREAM "
        "with ArduPilot's stream groups: MAV_DATA_STREAM_ALL sets every group but PARAMS, EXTENDED_STATUS "
        "(MAVn_EXT_STAT) streams SYS_STATUS, EXTRA1 streams ATTITUDE (GCS_MAVLINK::handle_request_data_stream, "
        "libraries/GCS_MAVLink/GCS_Param.cpp; the STREAM_*_msgs lists in libraries/GCS_MAVLink/GCS_MAVLink_Parameters.cpp)"
        + shown))
    _require("fence breach" not in output, (
        f"MAVProxy reported a fence breach: its fence module (mavproxy_fence.py handle_sys_status) says so when "
        f"SYS_STATUS.onboard_control_sensors_health lacks MAV_SYS_STATUS_GEOFENCE (GEOFENCE health in the "
        f"{len(fence_health)} relayed SYS_STATUS: {sorted(set(fence_health))}). ArduPilot sets that health bit "
        "unless the fence is breached, even with no fence configured (GCS::update_sensor_status_flags, "
        "libraries/GCS_MAVLink/GCS.cpp; AC_Fence::sys_status_failed)" + shown))
    _require(all(fence_health), f"a SYS_STATUS without the GEOFENCE health bit reached MAVProxy: {fence_health}" + shown)


def _mavproxy_requests(state_dir: Path) -> list[tuple[int, int, int]]:
    """(req_stream_id, req_message_rate, start_stop) of every REQUEST_DATA_STREAM MAVProxy sent,
    from its own tlog (which records both directions)."""
    from contract.mav import mavutil
    found = []
    for tlog in sorted(state_dir.rglob("flight.tlog")):
        log = mavutil.mavlink_connection(str(tlog))
        try:
            while (m := log.recv_match(type="REQUEST_DATA_STREAM")) is not None:
                found.append((m.req_stream_id, m.req_message_rate, m.start_stop))
        finally:
            log.close()
    return found


# ------------------------------------------------------------------------------------------ MAVSDK

@pytest.mark.parametrize("start_yaw_deg", [None, 90.0, -90.0, 180.0],
                         ids=["default-world", "yaw90", "yaw-90", "yaw180"])
def test_mavsdk_reads_the_start_yaw(tmp_path, start_yaw_deg):
    """MAVSDK (the native 4.x binding) connects as a ground station, asks for ATTITUDE with
    SET_MESSAGE_INTERVAL (`set_rate_attitude_euler`, what a MAVSDK user does against ArduPilot,
    whose MAVn_* stream rates default to 0) and reads `attitude_euler`: its yaw must be the
    world's start heading. None is the default world, heading 0 (docs/worlds.md); 180 is the
    edge of ATTITUDE.yaw's -pi..pi range; -90 is 270.

    Needs from the emulator: HEARTBEAT as ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA), ATTITUDE on
    MAV_CMD_SET_MESSAGE_INTERVAL with the signed Euler yaw."""
    world = None
    expected_deg = 0.0
    if start_yaw_deg is not None:
        world = tmp_path / "world.yaml"
        world.write_text(f"name: yaw_check\nstart_yaw_deg: {start_yaw_deg}\n")
        expected_deg = start_yaw_deg
    port = _free_udp_port()
    sitl = probe = None
    try:
        sitl = _start_sitl(tmp_path, port, world)
        probe = subprocess.Popen([sys.executable, __file__, "--mavsdk-probe", f"udpin://127.0.0.1:{port}"],
                                 cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            text, _ = probe.communicate(timeout=MAVSDK_PROBE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            _stop(probe)
            text, _ = probe.communicate()
            pytest.fail(f"the MAVSDK client hung past {MAVSDK_PROBE_TIMEOUT_S} s:\n{text[-3000:]}")
    finally:
        _stop(probe)
        _stop(sitl)
    shown = f"\n--- MAVSDK client ---\n{text[-3000:]}\n--- sitl ---\n{_tail(tmp_path / 'sitl.log', 10)}"
    results = [json.loads(line[len("RESULT "):]) for line in text.splitlines() if line.startswith("RESULT ")]
    assert results, "the MAVSDK client printed no result" + shown
    r = results[-1]
    assert r["error"] is None, f"MAVSDK: {r['error']}" + shown
    assert r["autopilot"] == "ARDUPILOT", f"MAVSDK sees the SITL as {r['autopilot']}, not ArduPilot" + shown
    yaws = r["yaw_deg"]
    assert len(yaws) == MAVSDK_SAMPLES, shown
    assert all(-180.0 - YAW_TOL_DEG <= y <= 180.0 + YAW_TOL_DEG for y in yaws), (
        f"MAVSDK read yaw {yaws} deg: outside -180..180, so ATTITUDE.yaw was not the signed Euler yaw in "
        "-pi..pi that ArduPilot sends (GCS_MAVLINK::send_attitude, ahrs.get_yaw_rad())" + shown)
    off = [abs(math.remainder(y - expected_deg, 360.0)) for y in yaws]     # +-180 are one heading
    assert max(off) <= YAW_TOL_DEG, (
        f"MAVSDK read yaw {yaws} deg at start heading {expected_deg} deg (off by up to {max(off):.2f} deg). "
        "ATTITUDE.yaw must be the vehicle's heading in radians, signed, -pi..pi (GCS_MAVLINK::send_attitude "
        "sends ahrs.get_yaw_rad())" + shown)


async def _mavsdk_probe(url: str) -> dict:
    """Connect to ``url``, ask for ATTITUDE at 10 Hz, read MAVSDK_SAMPLES attitude_euler values."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    result = {"error": None, "autopilot": None, "set_rate": None, "yaw_deg": [], "roll_deg": [], "pitch_deg": []}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as m:
        await asyncio.wait_for(m.add_any_connection(url), 5.0)
        system = await asyncio.wait_for(m.first_autopilot(timeout_s=10.0), 12.0)
        if system is None:
            result["error"] = f"no autopilot heartbeat on {url} within 10 s"
            return result
        result["autopilot"] = (await system.autopilot_type()).name
        telemetry = TelemetryAsync(system)
        try:
            # MAVSDK sends MAV_CMD_SET_MESSAGE_INTERVAL(ATTITUDE, 100000 us) and waits for the ACK
            result["set_rate"] = str(await asyncio.wait_for(telemetry.set_rate_attitude_euler(10.0), 8.0))
        except Exception as e:  # noqa: BLE001  (reported, then judged by the test)
            result["error"] = ("set_rate_attitude_euler (MAV_CMD_SET_MESSAGE_INTERVAL for ATTITUDE) failed: "
                               f"{e!r}; the emulator must ACK it ACCEPTED and stream ATTITUDE")
            return result
        stream = telemetry.subscribe_attitude_euler()
        try:
            for _ in range(MAVSDK_SAMPLES):
                e = await asyncio.wait_for(stream.__anext__(), 3.0)
                result["yaw_deg"].append(e.yaw_deg)
                result["roll_deg"].append(e.roll_deg)
                result["pitch_deg"].append(e.pitch_deg)
        except asyncio.TimeoutError:
            result["error"] = (f"attitude_euler: {len(result['yaw_deg'])} of {MAVSDK_SAMPLES} samples, then none "
                               "for 3 s after SET_MESSAGE_INTERVAL(ATTITUDE) was accepted")
        finally:
            await stream.aclose()
    return result


def _mavsdk_probe_main(argv: list[str]) -> int:
    """The MAVSDK client, run as its own process so that a hung native library is killed, not waited on."""
    try:
        result = asyncio.run(asyncio.wait_for(_mavsdk_probe(argv[0]), MAVSDK_PROBE_TIMEOUT_S - 5.0))
    except Exception as e:  # noqa: BLE001
        result = {"error": f"{type(e).__name__}: {e}", "autopilot": None, "yaw_deg": []}
    print("RESULT " + json.dumps(result), flush=True)
    return 0 if result["error"] is None else 1


if __name__ == "__main__":
    if sys.argv[1:2] == ["--mavsdk-probe"]:
        sys.exit(_mavsdk_probe_main(sys.argv[2:]))
    sys.exit("usage: test_third_party.py --mavsdk-probe URL")
