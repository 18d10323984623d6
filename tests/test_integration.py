"""End-to-end: gcs and the SITL as separate processes, MAVLink over loopback UDP, lockstep.

Each flight asserts on the physical outcome and checks that the SITL's own verdict agrees."""
from __future__ import annotations

import math
import os
import signal
import time

import pytest
import yaml

from gcs.app.config import build_config
from gcs.mission.missionfile import load_mission
from procs import IDEAL, MISSIONS, ROOT, children, run_gcs

pytestmark = pytest.mark.integration


@pytest.fixture
def gcs(tmp_path):
    def _run(mission, *extra, **kw):
        return run_gcs(tmp_path, mission, *extra, **kw)
    return _run


def test_hover_mission_lands_with_small_hover_error(gcs):
    code, s, log = gcs(MISSIONS / "hover.yaml", "--lockstep")
    assert code == 0, log
    assert s["outcome"] == "landed"
    assert s["hover_error_m"]["rms"] < 0.10
    assert s["sitl_truth"]["verdict"] == "landed"
    names = [p["name"] for p in s["phases"]]
    assert names == ["PREFLIGHT", "ARM", "SPOOL_UP", "TAKEOFF", "HOVER", "LAND", "DISARM", "DONE"]
    assert s["sim_time_s"] > 10.0          # the 10 s hold really happened


_SERVO = "servo dynamics (10 ms delay + 2nd order 38.2 rad/s, zeta 0.51: 37 ms effective)"


@pytest.mark.parametrize("name,pitch", [
    ("slope10", 10), ("slope25", 25), ("slope45", 45), ("slope60", 60), ("slope75", 75),
])
def test_slope_missions_bond(gcs, name, pitch):
    """The truer default helicopter (docs/model.md), judged on its first pad contact. slope75
    flies the response probe first: the delay it reads is the planner's (the default world's
    servos are faster than the lab's, so it reads at most the file's)."""
    code, s, log = gcs(MISSIONS / f"{name}.yaml", "--lockstep")
    _bonds_on_first_contact(code, s, log, pitch)
    names = [p["name"] for p in s["phases"]]
    if name == "slope75":
        assert names[names.index("HOVER"):names.index("APPROACH")] == ["HOVER", "PROBE", "HOVER"]
        probe = s["probe"]
        assert probe["fitted"] and probe["ticks"] == 110 and probe["extra_delay_s"] <= 0.0, probe
        assert probe["delay_s"] == pytest.approx(0.10 + probe["extra_delay_s"])
        assert f"probe: response delay {probe['delay_s']:.2f} s" in log
    else:
        assert "PROBE" not in names and s["probe"] is None


def test_a_pad_facing_south_east_bonds(gcs):
    """slope60 turned by 135 deg (issue 11, "pads anywhere, facing any way"): the SITL's pad and
    the helicopter's start face the approach heading; the ground station flies in its approach
    frame and turns only mocap in and the attitude target and forwarded poses out."""
    code, s, log = gcs(MISSIONS / "slope60_yaw135.yaml", "--lockstep")
    _bonds_on_first_contact(code, s, log, 60)
    assert s["approach_heading_deg"] == 135.0
    assert "pos x " in log and "pos N " not in log             # the status line names its frame


def test_slope60_bonds_through_the_qualisys_protocol(gcs, qualisys_client_turn):
    """The embedded SITL serves its poses in QTM's RT protocol and the ground station reads them
    through the motioncapture client a lab flight uses (issue 13): it bonds as it does on
    ATT_POS_MOCAP, every served frame counted in lockstep (none written off), and a seed
    reproduces the flight."""
    runs = []
    for _ in range(2):
        code, s, log = gcs(MISSIONS / "slope60.yaml", "--lockstep", "--mocap", "qualisys://127.0.0.1")
        _bonds_on_first_contact(code, s, log, 60)
        src = s["mocap"]["source"]
        assert src["kind"] == "qualisys" and not src["leaked"]
        assert src["frames"] == s["mocap"]["received"] > 2000           # 100 Hz, a frame holds both bodies
        assert src["lost"] == {"heli": 0, "pad": 0} and src["client_errors"] == 0
        assert s["lockstep"]["straggler_timeouts"] == 0 and s["lockstep"]["written_off"]["mocap"] == 0
        runs.append((s["touchdown"], s["sitl_truth"]["first_contact"], s["mocap"]["received"]))
    assert runs[0] == runs[1]


def _bonds_on_first_contact(code, s, log, pitch):
    assert code == 0, log
    assert s["outcome"] == "bonded", log
    assert s["pad_pitch_deg"] == pitch
    truth = s["sitl_truth"]
    assert truth["verdict"] == "bonded"                       # the SITL agrees
    assert truth["bounces"] == 0                              # bonded on the first touch
    assert "sitl truth: bonded, first contact" in log and ", 0 bounces" in log    # told to the operator
    # the exit report (what stays on screen when the dashboard closes)
    assert f"first contact (ground station): t {s['touchdown']['t_s']:.2f} s" in log
    assert "corridor: never left" in log and "failsafes: none" in log and f"logs: {s['log_dir']}" in log
    first = truth["first_contact"]
    assert first["normal_speed_m_s"] == truth["touchdown"]["normal_speed_m_s"]   # one touch, the bond's
    assert first["alignment_deg"] < 30.0                      # BondLimits.alignment_rad
    assert first["normal_speed_m_s"] < 1.5                    # BondLimits.normal_speed_m_s
    assert first["tangential_speed_m_s"] < 1.0
    assert truth["touchdown"]["alignment_deg"] < 5.0          # seated on the plate
    td = s["touchdown"]                                       # the ground station's own view
    assert td["att_err_deg"] < 5.0
    assert td["normal_speed_m_s"] < 1.5
    assert not s["corridor"]["violated"]
    names = [p["name"] for p in s["phases"]]
    assert names.index("APPROACH") < names.index("FLARE") < names.index("ABORT") < names.index("BONDED")
    _extnav_fused(s)


def _extnav_fused(s):
    """Issue 13: the pose reached the autopilot's estimator at the forwarding rate, none refused,
    the origin set by its one message (the SITL counts what an ArduPilot EKF3 would have fused)."""
    x, sent = s["sitl_truth"]["extnav"], s["extnav"]
    assert x["fused_rate_hz"] == pytest.approx(sent["rate_hz"], rel=0.03), x
    assert (x["rejected"], x["too_fast"], x["ignored"]) == (0, 0, 0), x
    assert x["fused"] + x["before_ekf"] == x["received"] and sent["sent"] - x["received"] <= 2, (x, sent)
    assert x["origin_set"] and x["origin_messages"] == 1 and sent["origin_sent"] and sent["origin_confirmed"]


def test_abort_demo_misses_and_recovers_inside_corridor(gcs):
    code, s, log = gcs(MISSIONS / "abort_demo.yaml", "--lockstep", "--world", str(ROOT / "worlds" / "abort_demo.yaml"))
    assert code == 0, log
    assert s["outcome"] == "aborted"
    assert s["corridor"]["violated"] is False
    assert s["corridor"]["max_excursion_m"] == 0.0
    assert s["sitl_truth"]["verdict"] == "landed"
    names = [p["name"] for p in s["phases"]]
    assert "RECOVER" in names and names[-1] == "DONE" and "BONDED" not in names


def _displaced_world(tmp_path, offset):
    """worlds/slope60.yaml (the mission's true helicopter, lab mocap) with its pad moved by
    ``offset`` (NED m) from where the mission's survey says, unannounced."""
    w = yaml.safe_load((ROOT / "worlds" / "slope60.yaml").read_text())
    w["name"] = "slope60_displaced"
    w["pad"]["center_ned_m"] = [c + d for c, d in zip(w["pad"]["center_ned_m"], offset)]
    world = tmp_path / "displaced.yaml"
    world.write_text(yaml.safe_dump(w))
    return world


@pytest.mark.parametrize("offset", [[0.2, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, -0.2, 0.0], [0.0, 0.0, -0.2]])
def test_displaced_pad_is_still_hit_at_60_degrees(gcs, tmp_path, offset):
    """The mission says one place, mocap sees another, 0.2 m away (inside the survey
    tolerance): the closed-loop flare follows mocap and bonds on its first touch, on the real
    pad's centre line (not the surveyed one's, 0.2 m to the side in the lateral cases)."""
    code, s, log = gcs(MISSIONS / "slope60.yaml", "--lockstep", "--world", str(_displaced_world(tmp_path, offset)))
    _bonds_on_first_contact(code, s, log, 60)
    up, lateral, _ = s["sitl_truth"]["touchdown"]["pos_pad_m"]       # from the real pad's centre
    assert abs(lateral) < 0.08 and abs(up) < 0.3


def test_a_pad_nearer_than_surveyed_is_missed_safely(gcs, tmp_path):
    """0.2 m towards the approach: the first touch slides over the Velcro's limit (1.02 m/s along
    the plate, 1.0 allowed), the pull-off finds it loose and the vehicle lands: a miss, safe,
    and the ground station says so (issue 11: bonded, or aborted safely)."""
    code, s, log = gcs(MISSIONS / "slope60.yaml", "--lockstep", "--world", str(_displaced_world(tmp_path, [-0.2, 0, 0])))
    assert code == 0, log
    assert s["sitl_truth"]["verdict"] == "landed" and s["outcome"] == "aborted", log
    assert not s["corridor"]["violated"]


@pytest.mark.parametrize("offset", [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
def test_a_pad_far_from_its_survey_is_refused_before_the_approach(gcs, tmp_path, offset):
    """Issue 11's unannounced displacements (2 m along the approach, 1 m sideways): the measured
    pad is refused against its survey before the approach, the vehicle lands where it is, and
    nothing touches the pad."""
    code, s, log = gcs(MISSIONS / "slope60.yaml", "--lockstep", "--world", str(_displaced_world(tmp_path, offset)))
    assert code == 0, log
    assert s["outcome"] == "aborted" and s["abort_reason"] == "pad_check", log
    assert "from its survey" in log
    truth = s["sitl_truth"]
    assert truth["verdict"] == "landed" and truth.get("first_contact") is None, truth
    names = [p["name"] for p in s["phases"]]
    assert "APPROACH" not in names and "FLARE" not in names


def _stall_both(proc) -> None:
    """Mid-flight, stop the ground station for 11 s of wall time, then its SITL for 1.5 s: longer
    than any wait the lockstep handshake once had (10 s, 0.5 s, 50 ms), as a loaded machine might."""
    deadline = time.monotonic() + 60.0
    while not children(proc.pid) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(2.5)                                  # into the flight
    for pid, seconds in ((proc.pid, 11.0), *((c, 1.5) for c in children(proc.pid))):
        try:
            os.kill(pid, signal.SIGSTOP)
            time.sleep(seconds)
        finally:
            os.kill(pid, signal.SIGCONT)


def test_lockstep_is_repeatable_for_a_seed(gcs, tmp_path):
    """A seed fixes the whole flight, the randomised lab world's draw included, whatever its
    outcome, and whatever the machine does meanwhile: the second flight has its ground station
    stopped for 11 s and its SITL for 1.5 s in mid-flight, and flies the same flight."""
    runs = []
    for during in (None, _stall_both):
        code, s, log = gcs(MISSIONS / "slope45.yaml", "--lockstep", "--seed", "7", "--world",
                           str(ROOT / "worlds" / "lab.yaml"), during=during)
        assert s is not None, log
        runs.append((code, s))
    assert runs[1][1]["wall_time_s"] > 12.5           # the stalls did happen
    (ca, a), (cb, b) = runs
    assert ca == cb and a["outcome"] == b["outcome"]
    assert a["phases"] == b["phases"]
    assert a["touchdown"] == b["touchdown"]
    assert a["sitl_truth"]["drawn"] == b["sitl_truth"]["drawn"] and a["sitl_truth"]["drawn"]
    # the whole flight, as the truth saw it; not `final_pos_ned_m`, taken when the SITL process is
    # stopped after the ground station has finished, so after the lockstep (wall-clock dependent)
    for k in ("touchdown", "first_contact", "bounces", "track_ned_m"):
        assert a["sitl_truth"][k] == b["sitl_truth"][k], k


def test_broken_mission_exits_2_and_starts_nothing(gcs, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"name: x\nvehicle: {ROOT / 'vehicles' / 'eolo-pro.yaml'}\n"
                   "hover:\n  position_ned_m: [0, 0, -1.5]\n  hold_s: -3\n")
    code, s, log = gcs(bad, "--lockstep", timeout=30)
    assert code == 2
    assert s is None
    assert "bad.yaml" in log and "hover.hold_s" in log and ">= 0" in log
    assert not (tmp_path / "log").exists()


@pytest.mark.realtime
@pytest.mark.parametrize("name,outcome,world", [("hover", "landed", ()), ("slope60", "bonded", IDEAL)])
def test_real_time_flight_without_lockstep(gcs, name, outcome, world):
    """The Done-when of the foundation and landing issues, in real time (not lockstep).

    A free-running SITL that the machine stalls freezes its simulated vehicle while the ground
    station's clock runs on: a pose gap no real vehicle causes. The SITL measures how far it fell
    behind (``realtime_lag_max_s``); a flight that failed while the SITL was more than half the
    mocap timeout behind is not a verdict on the ground station and is flown again (at most
    three flights). A flight that failed with the SITL keeping time fails the test at once. If
    every flight was stalled so (a machine too busy to run anything in real time), the test is
    skipped and says so; a SITL more than 2 s behind is too slow for real time itself, a failure."""
    timeout_s = build_config(load_mission(MISSIONS / f"{name}.yaml")).mocap_timeout_s
    attempts = []
    for _ in range(3):
        code, s, log = gcs(MISSIONS / f"{name}.yaml", *world)
        lag = s["sitl_truth"]["realtime_lag_max_s"] if s and s.get("sitl_truth") else None
        attempts.append((code, s and s["outcome"], s and s["abort_reason"], lag))
        if code == 0 and s["outcome"] == outcome:
            break
        if lag is None or lag < 0.5 * timeout_s:
            break
        assert lag < 2.0, f"the SITL cannot keep real time: {attempts}\n{log}"
    else:
        pytest.skip(f"machine too busy for a real-time flight: the SITL stalled past half the mocap timeout "
                    f"in each of 3 flights (code, outcome, reason, lag): {attempts}")
    assert code == 0, f"{attempts}\n{log}"
    assert s["outcome"] == outcome, f"{attempts}\n{log}"
    assert s["sitl_truth"]["verdict"] == outcome
    assert s["wall_time_s"] >= 0.9 * s["sim_time_s"]       # it really ran in real time
    if name == "hover":
        assert s["hover_error_m"]["rms"] < 0.10


def test_flight_log_is_readable_by_pymavlink(gcs, tmp_path):
    from pymavlink import mavutil
    code, s, log = gcs(MISSIONS / "slope10.yaml", "--lockstep")
    assert code == 0, log
    counts: dict[str, int] = {}
    asked, acked = [], []                  # SET_MESSAGE_INTERVAL: (message id, interval us), ACK results
    guid = []                              # the GUID_OPTIONS exchange, in order
    mlog = mavutil.mavlink_connection(str(tmp_path / "log" / "telemetry.tlog"))
    while (m := mlog.recv_match()) is not None:
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
        if m.get_type() in ("PARAM_REQUEST_READ", "PARAM_SET", "PARAM_VALUE") and m.param_id == "GUID_OPTIONS":
            guid.append((m.get_type(), getattr(m, "param_value", None)))
        if m.get_type() == "COMMAND_LONG" and m.command == mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            asked.append((int(m.param1), int(m.param2)))
        if m.get_type() == "COMMAND_ACK" and m.command == mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            acked.append(m.result)
    # the streams were asked for once each, at connect, and each was ACKed ACCEPTED
    from gcs.io.streams import STREAMS
    assert asked == [(getattr(mavutil.mavlink, f"MAVLINK_MSG_ID_{x.name}"), round(1e6 / x.rate_hz)) for x in STREAMS]
    assert acked == [mavutil.mavlink.MAV_RESULT_ACCEPTED] * len(STREAMS)
    _every_command_answered_or_reported(tmp_path / "log" / "telemetry.tlog", s["commands"])
    # GUID_OPTIONS read (ArduPilot's default 0), written with bit 3 and the other bits kept, read back
    assert guid[:3] == [("PARAM_REQUEST_READ", None), ("PARAM_VALUE", 0.0), ("PARAM_SET", 8.0)], guid
    assert ("PARAM_VALUE", 8.0) in guid[3:] and all(v == 8.0 for k, v in guid[3:] if k == "PARAM_VALUE")
    ticks = (tmp_path / "log" / "ticks.csv").read_text().splitlines()
    # one setpoint per control tick (minus the final DONE ticks that send nothing)
    assert abs(counts["SET_ATTITUDE_TARGET"] - (len(ticks) - 1)) <= 3
    assert counts["HEARTBEAT"] >= 2 * int(s["sim_time_s"]) - 2      # ours and the vehicle's, 1 Hz each
    assert counts["COMMAND_ACK"] >= 4                                # mode, arm, interlock, disarm
    assert counts["SCALED_IMU"] >= 9 * int(s["sim_time_s"])


def test_commands_lost_with_the_link_are_retried_and_reported(gcs, tmp_path):
    """A 6 s link loss across the preflight's requests: their copies are retried, whatever got no
    ACK after the last try is reported (printed and in the summary), and the flight goes on."""
    code, s, log = gcs(MISSIONS / "slope10.yaml", "--lockstep", "--inject", "link_loss@1.2s:6s")
    assert code == 0, log
    c = s["commands"]
    assert c["copies"] > c["sent"]                                   # retries went out
    for f in c["failures"]:
        tries = f"{f['tries']} {'try' if f['tries'] == 1 else 'tries'}"
        assert (f"vehicle did not answer {f['command']} ({tries})" in log
                or f"vehicle refused {f['command']}: {f['result']} (after {tries})" in log), f
    assert log.count("vehicle did not answer") + log.count("vehicle refused") == c["failed"]
    _every_command_answered_or_reported(tmp_path / "log" / "telemetry.tlog", c)

def _every_command_answered_or_reported(tlog, commands: dict) -> None:
    """Issue 9: no command left without an ACK or a reported failure. In the tlog a COMMAND_LONG
    with confirmation 0 starts an instance, a higher one is its retry; the ground station keeps
    one instance per command id in flight, so an ACK answers the latest instance of its id."""
    from pymavlink import mavutil
    from gcs.io.commands import kind_of, result_name
    instances: list[dict] = []
    latest: dict[int, dict] = {}
    mlog = mavutil.mavlink_connection(str(tlog))
    while (m := mlog.recv_match(type=["COMMAND_LONG", "COMMAND_ACK"])) is not None:
        if m.get_type() == "COMMAND_LONG":
            params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
            if m.confirmation == 0:
                latest[m.command] = {"kind": kind_of(m.command, params), "copies": 0, "results": []}
                instances.append(latest[m.command])
            latest[m.command]["copies"] += 1
        elif m.result != mavutil.mavlink.MAV_RESULT_IN_PROGRESS:
            assert m.command in latest, f"ACK of {m.command} with no command of that id sent"
            latest[m.command]["results"].append(m.result)
    assert instances and commands["sent"] == len(instances)
    assert commands["copies"] == sum(i["copies"] for i in instances)
    assert all(len(i["results"]) <= i["copies"] for i in instances)   # each copy answered at most once
    failures = sorted((f["command"], f["result"]) for f in commands["failures"])
    expected = sorted((i["kind"], result_name(i["results"][-1] if i["results"] else None)) for i in instances
                      if mavutil.mavlink.MAV_RESULT_ACCEPTED not in i["results"])
    if commands["open"] == 0:
        assert failures == expected
    else:                                  # an instance still in flight at the end is neither
        assert [f for f in failures if f[1] != "unanswered"] == [f for f in expected if f[1] != "unanswered"]
    assert commands["acked"] == sum(1 for i in instances if i["results"])
