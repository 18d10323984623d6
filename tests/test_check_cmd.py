"""``gcs check`` (issue 13) as a real process: it passes against the embedded SITL and over a
460800-baud serial line, never arming nor raising the interlock; against a misconfigured vehicle
or lab it exits 2 and names each failing item with its fix (a stream never sent, a parameter the
vehicle cannot take, the pad away from its survey, no mocap)."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import pytest
import yaml

from procs import MISSIONS, ROOT
from ptyradio import PtyRadio

pytestmark = pytest.mark.integration
SLOPE60 = MISSIONS / "slope60.yaml"
ENV = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")


def gcs_check(tmp_path, mission, *extra, timeout=90):
    out = tmp_path / "check.json"
    proc = subprocess.run([sys.executable, "-m", "gcs", "check", "--mission", str(mission), "--summary-json", str(out),
                           *extra], cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=ENV)
    data = json.loads(out.read_text()) if out.exists() else None
    return proc.returncode, data, proc.stdout + proc.stderr


def failing(data) -> dict:
    return {i["name"]: i for i in data["items"] if not i["ok"]}


def never_armed(data) -> None:
    sent = set(data["sent"])
    assert {"ARM", "INTERLOCK_HIGH"}.isdisjoint(sent) and not any(k.startswith("MODE") for k in sent), sent
    assert "INTERLOCK_LOW" in sent


def test_check_passes_against_the_embedded_sitl(tmp_path):
    code, data, out = gcs_check(tmp_path, SLOPE60)
    assert code == 0, out
    assert data["passed"] and not failing(data)
    names = [i["name"] for i in data["items"]]
    for want in ("link", "stream ATTITUDE", "stream SYS_STATUS", "stream EXTENDED_SYS_STATE", "parameters",
                 "interlock", "mocap heli", "mocap latency", "mocap pad", "pad pose", "battery",
                 "external navigation", "bandwidth"):
        assert want in names
    assert "B/s needed; a udpin link" in next(i for i in data["items"] if i["name"] == "bandwidth")["detail"]
    assert "PASS  link" in out and "13/13 passed" in out
    never_armed(data)


def test_a_stream_the_vehicle_never_sends_is_named(tmp_path):
    code, data, out = gcs_check(tmp_path, SLOPE60, "--inject", "stream_refused@0s", "--timeout", "6")
    assert code == 2, out
    assert set(failing(data)) == {"stream EXTENDED_SYS_STATE"}, out
    assert "FAIL  stream EXTENDED_SYS_STATE" in out and "fix: the vehicle does not send EXTENDED_SYS_STATE" in out
    never_armed(data)


def test_a_parameter_the_vehicle_cannot_take_is_named_with_its_fix(tmp_path):
    v = yaml.safe_load((ROOT / "vehicles" / "eolo-pro.yaml").read_text())
    v["autopilot_params"] = {**v["autopilot_params"], "FS_OPTIONS": 16}
    (tmp_path / "v.yaml").write_text(yaml.safe_dump(v))
    m = yaml.safe_load(SLOPE60.read_text())
    m["vehicle"] = str(tmp_path / "v.yaml")
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(m))
    code, data, out = gcs_check(tmp_path, tmp_path / "m.yaml", "--timeout", "6")
    assert code == 2, out
    bad = failing(data)
    assert set(bad) == {"parameter FS_OPTIONS"}, out
    assert bad["parameter FS_OPTIONS"]["fix"] == "set FS_OPTIONS to 16 on the autopilot"


def test_a_vehicle_that_ignores_the_forwarded_poses_is_named(tmp_path):
    """ArduPilot's default VISO_TYPE 0 ignores every VISION_POSITION_ESTIMATE: the check says so
    and names the parameters to set (the emulator's own default is 1, docs/autopilot.md)."""
    world = tmp_path / "w.yaml"
    world.write_text("name: viso-off\nautopilot:\n  params: {VISO_TYPE: 0}\n")
    code, data, out = gcs_check(tmp_path, SLOPE60, "--world", str(world), "--timeout", "6")
    assert code == 2, out
    bad = failing(data)
    assert set(bad) == {"external navigation"}, out
    assert "VISO_TYPE 0" in bad["external navigation"]["detail"] and "EK3_SRC1_POSXY" in bad["external navigation"]["fix"]
    never_armed(data)


def test_the_pad_away_from_its_survey_is_named(tmp_path):
    code, data, out = gcs_check(tmp_path, SLOPE60, "--world", str(ROOT / "worlds" / "row_pad_2m_north.yaml"),
                                "--timeout", "6")
    assert code == 2, out
    bad = failing(data)
    assert set(bad) == {"pad pose"}, out
    assert "from its survey" in bad["pad pose"]["detail"] and "survey it again" in bad["pad pose"]["fix"]


def free_port(kind) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sitl_process(mavlink: str, mocap_out: str):
    return subprocess.Popen([sys.executable, "-m", "sitl", "run", "--mavlink", mavlink, "--mocap-out", mocap_out,
                             "--pad", "4.5,0,-1.2,60"], cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def wait_listening(port: int, seconds: float = 30.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            time.sleep(0.2)
    raise AssertionError("the SITL never listened")


def test_no_mocap_is_named_over_a_tcp_link(tmp_path):
    """``sitl run --mavlink tcpin:...`` sending its mocap nowhere the ground station listens:
    the link and the vehicle pass, both rigid bodies fail."""
    port = free_port(socket.SOCK_STREAM)
    proc = sitl_process(f"tcpin:127.0.0.1:{port}", "127.0.0.1:9")
    try:
        wait_listening(port)        # that probe connection is the server's first peer; it comes back to listening
        code, data, out = gcs_check(tmp_path, SLOPE60, "--connect", f"tcp:127.0.0.1:{port}", "--mocap",
                                    f"mavlink-udp://127.0.0.1:{free_port(socket.SOCK_DGRAM)}", "--timeout", "6")
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert code == 2, out
    assert set(failing(data)) == {"mocap heli", "mocap latency", "mocap pad", "pad pose"}, out
    assert "rigid body 'heli'" in failing(data)["mocap heli"]["fix"]
    never_armed(data)


def test_check_passes_over_a_460800_baud_serial_line(tmp_path):
    """A serial line fast enough for slope60 (100 Hz setpoints, 30 Hz forwarded poses, the
    streams: docs/architecture.md, "Bandwidth"): every item passes, bandwidth included."""
    radio = PtyRadio(460800)
    mocap = free_port(socket.SOCK_DGRAM)
    proc = sitl_process(f"{radio.b}:460800", f"127.0.0.1:{mocap}")
    try:
        code, data, out = gcs_check(tmp_path, SLOPE60, "--connect", f"{radio.a}:460800", "--mocap",
                                    f"mavlink-udp://127.0.0.1:{mocap}", "--timeout", "20")
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        radio.close()
    assert code == 0, out
    assert data["baud"] == 460800 and data["link"] == f"{radio.a}:460800"
    assert "460800 baud carries about" in next(i for i in data["items"] if i["name"] == "bandwidth")["detail"]
    never_armed(data)


def test_a_57600_baud_line_is_refused_naming_the_rates_to_lower(tmp_path):
    """slope60 needs about 11 kB/s; a 57600-baud radio carries about 2.6 kB/s: `gcs check` fails
    the bandwidth item and `gcs run` refuses the link before anything is armed (exit 2)."""
    radio = PtyRadio(57600)
    mocap = free_port(socket.SOCK_DGRAM)
    proc = sitl_process(f"{radio.b}:57600", f"127.0.0.1:{mocap}")
    try:
        code, data, out = gcs_check(tmp_path, SLOPE60, "--connect", f"{radio.a}:57600", "--mocap",
                                    f"mavlink-udp://127.0.0.1:{mocap}", "--timeout", "20")
        run = subprocess.run([sys.executable, "-m", "gcs", "run", "--mission", str(SLOPE60), "--connect",
                              f"{radio.a}:57600", "--mocap", f"mavlink-udp://127.0.0.1:{free_port(socket.SOCK_DGRAM)}",
                              "--log-dir", str(tmp_path / "log")], cwd=ROOT, capture_output=True, text=True,
                             timeout=120)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        radio.close()
    assert code == 2 and set(failing(data)) == {"bandwidth"}, out
    assert "SET_ATTITUDE_TARGET" in failing(data)["bandwidth"]["detail"]
    never_armed(data)
    assert run.returncode == 2 and "57600 baud" in run.stderr and "nothing was armed" in run.stderr, run.stderr
    assert "SET_ATTITUDE_TARGET" in run.stderr and not (tmp_path / "log" / "summary.json").exists()


class _Link:
    vehicle_seen = True

    def __init__(self):
        self.interlock = []

    def motor_interlock(self, high, now):
        self.interlock.append((high, now))

    def service(self, now):
        pass

    def param_read(self, name):
        pass


class _Runner:
    """Just what ``Check.tick`` reads and calls, around the real sequencer: a vehicle heard, its
    parameters wrong and a stream missing, so that PREFLIGHT asks for both."""

    def __init__(self, armed: bool):
        from types import SimpleNamespace
        from gcs.app.config import build_config
        from gcs.mission.missionfile import load_mission
        self.cfg = build_config(load_mission(SLOPE60)).seq
        self.vehicle = SimpleNamespace(heartbeat_t_s=0.0, armed=armed, commands={}, params={})
        self.link = _Link()
        self.sent = []

    def _follow_param_reads(self):
        pass

    def _inputs(self, now, dt, abort):
        from gcs.mission.sequencer import Inputs
        return Inputs(t_s=now, est=None, est_fresh=False, pad=None, link_ok=True, armed=self.vehicle.armed,
                      guided=False, landed=True, params_ok=False, params_missing=("GUID_OPTIONS reads 0",),
                      streams_missing=("ATTITUDE 0.0 Hz of 50 Hz",))

    def _requests(self, reqs, now):
        self.sent += list(reqs)


@pytest.mark.parametrize("armed", [True, False])
def test_check_only_listens_to_an_armed_vehicle(armed, monkeypatch):
    """An armed vehicle (in the air, or flown by someone else) gets no parameter write and no
    interlock command, which would stop its rotor: only stream requests. Disarmed, both go out."""
    from gcs.app import check
    from gcs.mission.sequencer import Request
    monkeypatch.setattr(check, "checklist", lambda *a: ())
    r = _Runner(armed)
    c = check.Check(r, tap=None, timeout_s=60.0)
    for k in range(300):
        c.tick(0.01 * k, 0.01)
    assert Request.REQUEST_STREAMS in r.sent
    if armed:
        assert Request.SET_PARAMS not in r.sent and r.link.interlock == []
    else:
        assert Request.SET_PARAMS in r.sent and r.link.interlock == [(False, 0.0)]
