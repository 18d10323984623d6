"""One lockstep slope60 flight per injected fault (real gcs + sitl processes): the vehicle ends
safe and the summary names the reason. docs/reliability.md tabulates these runs."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.app.config import build_config
from gcs.mission.missionfile import load_mission
from procs import IDEAL, MISSIONS, ROOT, run_gcs

pytestmark = pytest.mark.integration
SLOPE60 = MISSIONS / "slope60.yaml"

# fault, expected outcome, expected abort reason, SITL verdict
CASES = [
    ("mocap_dropout@liftoff+5.1s:1s", "failsafe", "mocap_lost", "landed"),       # in the hover
    # in the approach, 0.1 s before the flare: the switch comes on the dead-reckoned estimate
    # (its velocity carried by the attitude's acceleration), the loss is declared in the flare
    # and the brake from the flare's pitch-up stops the vehicle (issue 11; a rotor strike on the
    # pad at 2.8 to 3.3 m/s while the dead reckoning held the velocity constant)
    ("mocap_dropout@liftoff+7.9s:1s", "failsafe", "mocap_lost", "landed"),
    ("mocap_freeze@liftoff+7.8s:0.5s", "failsafe", "mocap_lost", "landed"),   # repeated timestamps
    ("mocap_jump@liftoff+7.6s", "bonded", "landing_sequence", "bonded"),       # one 1.5 m outlier, rejected
    # short loss in the hover, ridden out, then the landing as without the fault (it missed by
    # 0.07 m/s along the plate until the flare model was re-identified, issue 11's third session)
    ("link_loss@liftoff+5.1s:1s", "bonded", "landing_sequence", "bonded"),
    ("link_loss@liftoff+5.1s:5s", "failsafe", "link_lost", "landed"),            # vehicle GUID_TIMEOUT lands it
    ("battery_low@liftoff+6.6s", "aborted", "low_battery", "landed"),          # no landing attempt below reserve
    ("battery_low@liftoff+7.4s", "aborted", "low_battery", "landed"),          # low battery during the approach
    # a gust in the approach pushes the vehicle across the pad's centre line: no flare off the line
    # (the switch requires it, issue 11); the abort brakes, the recovery's corridor look-ahead
    # is the reason recorded. Before, the flare started 0.62 m off the line and the rotor struck
    # the plate's side edge.
    ("gust@liftoff+7.3s:1s", "aborted", "corridor", "landed"),
]


@pytest.mark.parametrize("fault,outcome,reason,verdict", CASES)
def test_fault_during_slope60_ends_safe(tmp_path, fault, outcome, reason, verdict):
    code, s, log = run_gcs(tmp_path, SLOPE60, "--lockstep", *IDEAL, "--inject", fault)
    assert s is not None, log
    assert (s["outcome"], s["abort_reason"]) == (outcome, reason), log
    assert s["sitl_truth"]["verdict"] == verdict, log
    assert not any(e["kind"] == "crash" for e in s["sitl_truth"]["events"])
    assert code == (1 if outcome == "failsafe" else 0)
    if outcome in ("aborted", "bonded"):
        assert s["corridor"]["violated"] is False
    if fault.startswith("mocap_jump"):
        assert s["mocap"]["rejected"] >= 1
    # a 1 s loss is one gap in the helicopter's poses; a flight without one has none
    assert s["mocap"]["gaps"] == (1 if fault.startswith("mocap_dropout") else 0)
    if fault.startswith("battery_low@liftoff+6.6"):
        assert "APPROACH" not in [p["name"] for p in s["phases"]]


def test_strong_gust_in_the_hover_is_an_abort_and_the_breach_is_recorded(tmp_path):
    """At the corridor's narrow end a 0.43 g step gust pushes the vehicle out before the
    cascade can hold it (docs/reliability.md): the abort still recovers, and the summary says so."""
    code, s, log = run_gcs(tmp_path, SLOPE60, "--lockstep", *IDEAL, "--inject", "gust@liftoff+5.1s:2s")
    assert code == 0, log
    assert (s["outcome"], s["abort_reason"]) == ("aborted", "corridor")
    assert s["corridor"]["violated"] is True and s["corridor"]["max_excursion_m"] > 0.0
    assert s["sitl_truth"]["verdict"] == "landed"


def test_link_loss_in_the_last_second_of_the_approach_is_reported_as_the_crash_it_is(tmp_path):
    """The one window the table calls unavoidable: the vehicle cannot hear the abort."""
    code, s, log = run_gcs(tmp_path, SLOPE60, "--lockstep", *IDEAL, "--inject", "link_loss@liftoff+7.7s:1s")
    assert code == 1
    assert s["outcome"] == "crashed" and s["sitl_truth"]["verdict"] == "crashed"


@pytest.mark.xfail(strict=True, reason=(
    "issue 11: on the default helicopter this loss falls in the flare, not the approach: the vehicle touches the "
    "pad, misses, and the recovery's corridor abort is the reason recorded (safe, landed)"))
def test_link_loss_in_lockstep_trips_the_stale_link_rule(tmp_path):
    """Regression: the lockstep frame marker used to travel on MAVLink and count as vehicle
    telemetry, which hid an injected link loss from the stale-link rule (``link_fresh``): this
    approach went on blind for 2 s and the vehicle struck the pad. With lockstep on its own
    channel the ground station sees the silence: 0.3 s into the loss (``LINK_STALE_S``) the
    approach aborts (link_lost); the vehicle, which hears nothing, levels on its GUID_TIMEOUT,
    and once the link is back it is recovered and landed away from the pad."""
    code, s, log = run_gcs(tmp_path, SLOPE60, "--lockstep", *IDEAL, "--inject", "link_loss@liftoff+7.2s:2s")
    assert s is not None, log
    assert (s["outcome"], s["abort_reason"]) == ("aborted", "link_lost"), log
    phases = {p["name"]: p["t_start_s"] for p in s["phases"]}
    loss = next(e["t_s"] for e in s["sitl_truth"]["events"] if e["kind"] == "liftoff") + 7.2
    assert phases["APPROACH"] < loss
    # the stale-link rule (within a 10 ms frame of 0.3 s), not the 3 s heartbeat
    assert loss + 0.3 - 0.011 <= phases["ABORT"] <= loss + 0.3 + 0.05
    assert "FLARE" not in phases and "BONDED" not in phases and "LINK_LOST" not in phases
    assert s["sitl_truth"]["verdict"] == "landed"
    assert not any(e["kind"] == "crash" for e in s["sitl_truth"]["events"])
    assert s["corridor"]["violated"] is False
    assert code == 0


def test_preflight_refuses_to_arm_without_the_pad_in_mocap(tmp_path):
    m = MISSIONS / "slope60.yaml"
    code, s, log = run_gcs(tmp_path, m, "--lockstep", "--inject", "pad_hidden@0s")
    assert code == 2, log                                   # refused: nothing was armed
    assert s["abort_reason"] == "preflight" and s["preflight_failure"] == "pad"
    names = [p["name"] for p in s["phases"]]
    assert "ARM" not in names
    assert "Arming motors" not in log


def _start(tmp_path, *extra):
    cmd = [sys.executable, "-m", "gcs", "run", "--mission", str(SLOPE60), "--no-dashboard",
           "--summary-json", str(tmp_path / "summary.json"), "--log-dir", str(tmp_path / "log"), *IDEAL, *extra]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))


def _sitl_pid(gcs_pid: int) -> int:
    out = subprocess.run(["pgrep", "-P", str(gcs_pid), "-f", "m sitl run"], capture_output=True, text=True).stdout
    return int(out.split()[0])


def test_sitl_killed_mid_flight_is_noticed_and_reported(tmp_path):
    proc = _start(tmp_path, "--lockstep")
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if "phase TAKEOFF -> HOVER" in line:
            break
    os.kill(_sitl_pid(proc.pid), signal.SIGKILL)
    t_kill = time.monotonic()
    rest = proc.communicate(timeout=60)[0]
    assert "SITL process exited" in rest
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["outcome"] == "failsafe" and s["abort_reason"] == "link_lost"
    assert proc.returncode == 1
    assert time.monotonic() - t_kill < 30
    # the logs written so far are readable
    ticks = (tmp_path / "log" / "ticks.csv").read_text().splitlines()
    assert len(ticks) > 500 and ticks[0].startswith("t_s,")


def _fly_until(proc, marker: str) -> tuple[int | None, list[str]]:
    """Read the ground station's output until ``marker``; the SITL's pid as soon as it runs."""
    sitl, lines = None, []
    for line in proc.stdout:
        lines.append(line)
        if sitl is None:
            out = subprocess.run(["pgrep", "-P", str(proc.pid), "-f", "m sitl run"],
                                 capture_output=True, text=True).stdout.split()
            sitl = int(out[0]) if out else None
        if marker in line:
            return sitl, lines
    return None, lines                       # the flight ended before the marker


@pytest.mark.realtime
def test_gcs_killed_mid_flight_leaves_readable_logs_and_a_vehicle_that_lands_itself(tmp_path):
    """Real time, so the orphaned SITL flies its failsafe on its own. As in the other real-time
    flights, a flight that ended before the hover while the SITL was stalled past half the mocap
    timeout (a busy machine, not the ground station) is flown again, at most three times."""
    attempts = []
    for k in range(3):
        run = tmp_path / f"flight{k}"
        run.mkdir()
        proc = _start(run)
        sitl, lines = _fly_until(proc, "phase TAKEOFF -> HOVER")
        if sitl is not None:
            break
        proc.wait(timeout=60)
        summary = run / "summary.json"
        s = json.loads(summary.read_text()) if summary.exists() else None
        lag = s["sitl_truth"]["realtime_lag_max_s"] if s and s.get("sitl_truth") else None
        attempts.append((proc.returncode, s and s["outcome"], s and s["abort_reason"], lag))
        if lag is None or lag < 0.5 * build_config(load_mission(SLOPE60)).mocap_timeout_s:
            pytest.fail(f"the flight ended before the hover with the SITL keeping time: {attempts}\n"
                        + "".join(lines))
    else:
        pytest.skip(f"machine too busy for a real-time flight: {attempts}")
    time.sleep(1.5)
    proc.kill()
    proc.wait()
    # the SITL notices its parent is gone, flies the setpoint-timeout failsafe and exits once disarmed
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if subprocess.run(["kill", "-0", str(sitl)], capture_output=True).returncode != 0:
            break
        time.sleep(0.5)
    else:
        os.kill(sitl, signal.SIGKILL)
        pytest.fail("orphaned SITL did not exit")
    tlog = run / "log" / "telemetry.tlog"
    mlog = mavutil.mavlink_connection(str(tlog))
    n = 0
    while mlog.recv_match() is not None:
        n += 1
    assert n > 100                                  # everything up to the last flush is readable
    rows = (run / "log" / "ticks.csv").read_text().splitlines()
    last_t = float(rows[-1].split(",")[0]) if len(rows) > 1 else 0.0
    assert last_t > 8.0                             # at most the last second lost


def _tlog(path) -> list:
    mlog = mavutil.mavlink_connection(str(path))
    out = []
    while (m := mlog.recv_match()) is not None:
        out.append(m)
    return out


def test_a_stream_that_never_arrives_refuses_to_arm(tmp_path):
    """The vehicle ACKs the EXTENDED_SYS_STATE request but never sends it (stream_refused): the
    ground station re-requests it, never arms, and names the stream."""
    m = yaml.safe_load(SLOPE60.read_text())
    m["limits"] = {**m.get("limits", {}), "preflight_timeout_s": 5.0}
    m["vehicle"] = str(MISSIONS.parent / "vehicles" / "eolo-pro.yaml")     # the copy lives elsewhere
    mission = tmp_path / "slope60_short_preflight.yaml"
    mission.write_text(yaml.safe_dump(m))
    code, s, log = run_gcs(tmp_path, mission, "--lockstep", "--inject", "stream_refused@0s")
    assert code == 2, log                                   # refused before arming: nothing was armed
    assert (s["outcome"], s["abort_reason"]) == ("aborted", "preflight"), log
    assert s["preflight_failure"] == "streams (EXTENDED_SYS_STATE 0.0 Hz of 2 Hz)"
    assert "preflight failed: streams (EXTENDED_SYS_STATE 0.0 Hz of 2 Hz)" in log
    assert [p["name"] for p in s["phases"]] == ["PREFLIGHT", "DONE"]
    msgs = _tlog(tmp_path / "log" / "telemetry.tlog")
    asks = [x for x in msgs if x.get_type() == "COMMAND_LONG" and x.command == 511
            and int(x.param1) == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE]
    assert len(asks) >= 2                                   # asked at connect, asked again at the retry
    assert not any(x.get_type() == "EXTENDED_SYS_STATE" for x in msgs)
    assert not any(x.get_type() == "COMMAND_LONG" and x.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM for x in msgs)   # never armed
    assert s["sitl_truth"]["verdict"] != "crashed"


def test_a_required_parameter_the_vehicle_cannot_take_refuses_the_flight(tmp_path):
    """The vehicle file needs a parameter this autopilot does not have (an older firmware, a
    typo): PARAM_SET goes unanswered, so preflight refuses with the fix named, exit 2, and
    nothing is ever armed."""
    v = yaml.safe_load((ROOT / "vehicles" / "eolo-pro.yaml").read_text())
    v["autopilot_params"] = {**v["autopilot_params"], "FS_OPTIONS": 16}
    vehicle = tmp_path / "eolo-pro-fs-options.yaml"
    vehicle.write_text(yaml.safe_dump(v))
    m = yaml.safe_load(SLOPE60.read_text())
    m["limits"] = {**m.get("limits", {}), "preflight_timeout_s": 5.0}
    m["vehicle"] = str(vehicle)
    mission = tmp_path / "slope60.yaml"
    mission.write_text(yaml.safe_dump(m))
    code, s, log = run_gcs(tmp_path, mission, "--lockstep")
    assert code == 2, log
    assert (s["outcome"], s["abort_reason"]) == ("aborted", "preflight"), log
    fix = "FS_OPTIONS not reported, needs 16: set FS_OPTIONS to 16 on the autopilot"
    assert fix in s["preflight_failure"] and fix in log
    assert "nothing was armed" in log
    assert [p["name"] for p in s["phases"]] == ["PREFLIGHT", "DONE"]
    msgs = _tlog(tmp_path / "log" / "telemetry.tlog")
    sets = [x for x in msgs if x.get_type() == "PARAM_SET" and x.param_id == "FS_OPTIONS"]
    assert len(sets) >= 2                                   # written, and written again at the retry
    assert not any(x.get_type() == "COMMAND_LONG" and x.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM for x in msgs)
    assert s["sitl_truth"]["verdict"] != "crashed"
