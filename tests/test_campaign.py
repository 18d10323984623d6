"""``gcs campaign``, ``gcs sweep`` and ``gcs run --max-sim-time`` (gcs/app/campaign.py, gcs/app/judge.py).

The judge's rules (docs/campaign.md) as pure functions on fixture summaries; then real lockstep
campaigns: local processes, a dask ``LocalCluster``, and a dask scheduler and worker started as
separate processes on loopback; a sweep; the simulated-time and wall-time limits.
"""
from __future__ import annotations

import csv
import json
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from scipy.stats import binomtest

from gcs.app import campaign, judge
from gcs.app.cli import EXIT_TIMEOUT, main
from gcs.control.corridor import Corridor
from gcs.mission.missionfile import load_mission
from procs import MISSIONS, ROOT, run_gcs

SLOPE10 = MISSIONS / "slope10.yaml"
HOVER = MISSIONS / "hover.yaml"
LAB_MOCAP = {"rate_hz": 100, "pos_sigma_m": 0.0005, "att_sigma_deg": 0.1, "latency_s": 0.008}


def lab_world(tmp_path: Path) -> Path:
    """A world with no pad (the campaign adds the mission's survey), as worlds/lab.yaml is, and the
    idealised airframe of worlds/ideal.yaml, which today's flare lands (tests/procs.py, IDEAL)."""
    p = tmp_path / "world.yaml"
    ideal = yaml.safe_load((ROOT / "worlds" / "ideal.yaml").read_text())
    p.write_text(yaml.safe_dump({"name": "test-lab", "mocap": LAB_MOCAP, "airframe": ideal["airframe"]}))
    return p


# ------------------------------------------------------------------ Wilson interval
@pytest.mark.parametrize("k, n, lo, hi", [
    # Newcombe 1998 (Stat. Med. 17:857), Table II, method 3 (score interval without correction)
    (81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718)])
def test_wilson_interval_matches_published_values(k, n, lo, hi):
    got = judge.wilson_ci95(k, n)
    assert got == pytest.approx((lo, hi), abs=6e-5)


@pytest.mark.parametrize("k, n", [(0, 1), (1, 1), (3, 3), (2, 3), (7, 50), (499, 1000)])
def test_wilson_interval_agrees_with_scipy(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert judge.wilson_ci95(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)


def test_wilson_interval_edges():
    assert judge.wilson_ci95(0, 0) == (0.0, 1.0)
    lo, hi = judge.wilson_ci95(10, 10)
    assert hi == 1.0 and 0.69 < lo < 0.73
    with pytest.raises(ValueError):
        judge.wilson_ci95(4, 3)


# ------------------------------------------------------------------ the judge on fixture summaries
CORRIDOR = Corridor(x_min_m=-0.5, x_max_m=5.5, half_width_start_m=0.5, half_width_end_m=1.5, ceiling_m=3.0)


def _truth(verdict, *, first=None, touchdown=None, bounces=None, track=None, final=(4.5, 0.0, -0.6), drawn=None):
    t = {"verdict": verdict, "touchdown": touchdown, "final_pos_ned_m": list(final)}
    if first is not None:
        t["first_contact"] = first
    if bounces is not None:
        t["bounces"] = bounces
    if track is not None:
        t["track_ned_m"] = track
    if drawn is not None:
        t["drawn"] = drawn
    return t


def _contact(up, lat, align, vn, vt):
    return {"pos_pad_m": [up, lat, 0.16], "alignment_deg": align, "normal_speed_m_s": vn,
            "tangential_speed_m_s": vt, "body_rate_rad_s": 0.5}


def _rec(i, outcome, truth, status="ok"):
    return {"index": i, "seed": 100 + i, "status": status, "exit": 0,
            "summary": None if outcome is None else {"outcome": outcome, "abort_reason": "none", "sim_time_s": 30.0,
                                                     "sitl_truth": truth},
            "wall_s": 10.0 + i}


INSIDE = [[0.0, 0.0, 0.0, -0.2], [1.0, 1.0, 0.0, -1.5], [2.0, 4.4, 0.0, -0.6]]
# at x = 2.5 the half width is 0.5 + (3/6) * 1.0 = 1.0 m: y = 1.3 is 0.3 m outside
OUTSIDE = INSIDE + [[3.0, 2.5, 1.3, -1.0]]


def _fixture_runs():
    return [
        # bonded; a first contact that is not the final touchdown (a bounce, then a re-contact)
        _rec(0, "bonded", _truth("bonded", first=_contact(0.3, 0.4, 10.0, 0.9, 0.3), bounces=1,
                                 touchdown=_contact(0.0, 0.0, 1.0, 0.1, 0.0), track=INSIDE,
                                 drawn={"airframe.mass_kg": 2.1, "airframe.cg_offset_frd_m": [0.001, -0.002, 0.0]})),
        # crashed, and out of the corridor by truth
        _rec(1, "crashed", _truth("crashed", first=_contact(-0.06, 0.08, 30.0, 1.5, 0.9), bounces=0,
                                  track=OUTSIDE, drawn={"airframe.mass_kg": 2.4})),
        # the ground station ran out of simulated time with the vehicle bonded: a disagreement
        _rec(2, "timeout", _truth("bonded", touchdown=_contact(0.0, 0.2, 20.0, 1.2, 0.6))),
        # the ground station says bonded, the SITL does not: a disagreement
        _rec(3, "bonded", _truth("landed", bounces=2, track=INSIDE)),
        # killed at the wall limit, no summary; and one whose process left nothing
        _rec(4, None, None, status="hang"),
        _rec(5, None, None, status="error"),
    ]


def test_judge_rows_follow_the_rules():
    rows = [judge.judge_run(r, CORRIDOR, has_pad=True) for r in _fixture_runs()]
    assert [r["success"] for r in rows] == [True, False, False, False, False, False]
    assert [r["disagreement"] for r in rows] == [False, False, True, True, False, False]
    assert [r["contact_from"] for r in rows] == ["first_contact", "first_contact", "touchdown", None, None, None]
    assert rows[0]["pos_err_m"] == pytest.approx(0.5)                   # hypot(0.3, 0.4): the first contact's
    assert rows[0]["misalignment_deg"] == 10.0
    assert rows[1]["corridor_excursion_m"] == pytest.approx(0.3) and rows[1]["corridor_violated"]
    assert rows[0]["corridor_excursion_m"] == 0.0 and rows[0]["corridor_from"] == "track"
    assert rows[2]["corridor_from"] == "final_position"                 # no track in this truth JSON
    assert rows[4]["outcome"] == "hang" and rows[4]["verdict"] is None
    assert rows[0]["drawn:airframe.cg_offset_frd_m[1]"] == -0.002 and rows[1]["drawn:airframe.mass_kg"] == 2.4


def test_report_aggregates_fixture_runs():
    rows = [judge.judge_run(r, CORRIDOR, has_pad=True) for r in _fixture_runs()]
    rep = judge.aggregate(rows, has_pad=True, wall_time_s=120.0)
    assert rep["runs"] == 6 and rep["successes"] == 1
    assert rep["success_rate"] == pytest.approx(1 / 6)
    assert rep["success_ci95"] == list(judge.wilson_ci95(1, 6))
    assert rep["outcomes"]["sitl_verdict"] == {"None": 2, "bonded": 2, "crashed": 1, "landed": 1}
    assert rep["outcomes"]["gcs_outcome"] == {"None": 1, "bonded": 2, "crashed": 1, "hang": 1, "timeout": 1}
    assert rep["outcomes"]["run_status"] == {"error": 1, "hang": 1, "ok": 4}
    td = rep["touchdown"]
    assert td["runs_with_contact"] == 3 and td["from"] == {"first_contact": 2, "touchdown": 1}
    errs = sorted([0.5, math.hypot(0.06, 0.08), 0.2])
    assert td["pos_err_m"]["p50"] == pytest.approx(errs[1]) and td["pos_err_m"]["max"] == pytest.approx(errs[2])
    assert td["misalignment_deg"]["max"] == 30.0 and td["normal_speed_m_s"]["p50"] == 1.2
    assert rep["bounces"] == {"total": 3, "runs_with_bounce": 2, "runs_judged": 3}
    cv = rep["corridor_violations"]
    assert cv["runs"] == 1 and cv["violating_runs"] == [1] and cv["runs_judged"] == 4
    assert cv["from"] == {"final_position": 1, "track": 3} and cv["max_excursion_m"] == pytest.approx(0.3)
    assert rep["truth_disagreements"]["runs"] == 2
    assert [c["run"] for c in rep["truth_disagreements"]["cases"]] == [2, 3]
    assert (rep["crashes"], rep["hangs"], rep["timeouts"], rep["errors"]) == (1, 1, 1, 1)
    assert rep["runs_per_min"] == pytest.approx(3.0)


def test_hover_success_is_landed_and_mapping_is_total():
    row = judge.judge_run(_rec(0, "landed", _truth("landed")), CORRIDOR, has_pad=False)
    assert row["success"] and not row["disagreement"]
    on_the_ground = judge.judge_run(_rec(0, "timeout", _truth("landed")), CORRIDOR, has_pad=False)
    assert not on_the_ground["success"] and not on_the_ground["disagreement"]     # timed out before take-off
    assert judge.judge_run(_rec(0, "landed", _truth("landed")), CORRIDOR, has_pad=True)["success"] is False
    from gcs.mission.sequencer import Outcome
    assert {o.value for o in Outcome} | {"timeout"} == set(judge.CLAIMED_VERDICTS)
    assert judge.disagrees("failsafe", "bonded") and not judge.disagrees("failsafe", "landed")
    assert judge.disagrees("timeout", "crashed") and not judge.disagrees("timeout", "landed")


def test_figures_from_fixture_runs(tmp_path):
    from gcs.view.campaign import plot_campaign
    rows = [judge.judge_run(r, CORRIDOR, has_pad=True) for r in _fixture_runs()]
    files = plot_campaign(rows, str(tmp_path), 1.2, "fixture")
    assert [Path(f).name for f in files] == ["touchdown.png", "histograms.png", "drawn.png"]
    assert all(Path(f).stat().st_size > 10_000 for f in files)
    (tmp_path / "none").mkdir()
    no_contact = plot_campaign(rows[3:], str(tmp_path / "none"), None, "no contact")
    assert [Path(f).name for f in no_contact] == ["touchdown.png", "histograms.png"]     # nothing drawn


# ------------------------------------------------------------------ files
def test_values_grammar():
    assert campaign.parse_values("0:90:15") == [0, 15, 30, 45, 60, 75, 90]
    assert campaign.parse_values("0.02:0.05:0.01") == [0.02, 0.03, 0.04, 0.05]
    assert campaign.parse_values("0.1,0.3, 0.5") == [0.1, 0.3, 0.5]
    for bad in ("1:0:1", "0:1:0", "a,b", ""):
        with pytest.raises(campaign.CampaignError):
            campaign.parse_values(bad)


def test_derived_world_adds_the_survey_only_where_the_world_has_none():
    m = load_mission(SLOPE10)
    w = campaign.derived_world({"mocap": LAB_MOCAP}, m)
    assert w["pad"] == {"center_ned_m": [4.5, 0.0, -0.5], "pitch_deg": 10.0, "size_m": 1.2, "yaw_deg": 0.0}
    assert w["start_ned_m"] == [0.0, 0.0, 0.0] and w["mocap"] == LAB_MOCAP
    own = {"pad": {"center_ned_m": [6.5, 0.0, -0.5], "pitch_deg": 10}, "start_ned_m": [0.1, 0, 0]}
    w = campaign.derived_world(own, m)
    assert w["pad"] == own["pad"] and w["start_ned_m"] == [0.1, 0, 0]
    assert "pad" not in campaign.derived_world({}, load_mission(HOVER))
    campaign.set_key(w, "airframe.servo_delay_s", 0.03)
    assert w["airframe"] == {"servo_delay_s": 0.03}


def test_pad_pitch_sweep_moves_the_survey_and_the_true_pad(tmp_path):
    m = load_mission(SLOPE10)
    mp, wp = campaign.sweep_files(str(SLOPE10), m, {"mocap": LAB_MOCAP}, "pad.pitch_deg", 25.0, tmp_path / "v")
    assert load_mission(mp).section("pad")["pitch_deg"] == 25.0            # loads: the vehicle path resolved
    assert yaml.safe_load(Path(wp).read_text())["pad"]["pitch_deg"] == 25.0
    mp2, wp2 = campaign.sweep_files(str(SLOPE10), m, {}, "mocap.att_sigma_deg", 0.3, tmp_path / "w")
    assert mp2 == str(SLOPE10.resolve()) and yaml.safe_load(Path(wp2).read_text())["mocap"]["att_sigma_deg"] == 0.3
    with pytest.raises(campaign.CampaignError):
        campaign.sweep_files(str(HOVER), load_mission(HOVER), {}, "pad.pitch_deg", 25.0, tmp_path / "x")


def test_bad_input_flies_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["campaign", "--mission", str(SLOPE10), "--world", str(tmp_path / "none.yaml"), "--runs", "1",
                 "--out", str(out)]) == 2
    assert main(["campaign", "--mission", str(SLOPE10), "--world", str(lab_world(tmp_path)), "--runs", "0",
                 "--out", str(out)]) == 2
    assert main(["sweep", "--mission", str(SLOPE10), "--world", str(lab_world(tmp_path)), "--param", "pad.pitch_deg",
                 "--values", "9:1:1", "--out", str(out)]) == 2
    assert "gcs campaign:" in capsys.readouterr().err
    assert not (out / "runs").exists()



def test_a_world_with_a_repeated_key_is_bad_input(tmp_path, capsys):
    """The campaign reads the world itself (to add the survey): a doubled key is refused there too."""
    w = tmp_path / "dup.yaml"
    w.write_text("name: dup\nname: again\n")
    out = tmp_path / "out"
    assert main(["campaign", "--mission", str(SLOPE10), "--world", str(w), "--runs", "1", "--out", str(out)]) == 2
    assert f"gcs campaign: {w}: name: duplicate key at line 2 (first at line 1)" in capsys.readouterr().err
    assert not (out / "runs").exists()

def test_an_unreachable_scheduler_is_bad_input(tmp_path):
    spec = campaign.RunSpec(0, 0, str(SLOPE10), str(lab_world(tmp_path)), str(tmp_path / "r"), None, 60.0)
    with pytest.raises(campaign.CampaignError, match="cannot reach the dask scheduler"):
        campaign.execute([spec], 1, f"tcp://127.0.0.1:{_free_port()}", lambda rec: None, connect_timeout_s=1.0)
    assert not (tmp_path / "r").exists()


# ------------------------------------------------------------------ real campaigns
def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _check_campaign(out: Path, runs: int, seed: int) -> dict:
    rep = json.loads((out / "report.json").read_text())
    rows = _read_csv(out / "runs.csv")
    assert rep["runs"] == runs == len(rows)
    assert rep["seeds"] == [seed + k for k in range(runs)] == [int(r["seed"]) for r in rows]
    assert sum(rep["outcomes"]["sitl_verdict"].values()) == runs == sum(rep["outcomes"]["gcs_outcome"].values())
    assert rep["successes"] == sum(r["verdict"] == "bonded" and r["outcome"] != "timeout" for r in rows) \
        == sum(r["success"] == "True" for r in rows)
    assert rep["success_ci95"] == list(judge.wilson_ci95(rep["successes"], runs))
    assert rep["crashes"] == sum(r["verdict"] == "crashed" for r in rows)
    for k in range(runs):
        s = json.loads((out / "runs" / f"{k:03d}" / "summary.json").read_text())
        assert s["sitl_truth"]["verdict"] == rows[k]["verdict"] and s["outcome"] == rows[k]["outcome"]
        assert (out / "runs" / f"{k:03d}" / "log" / "ticks.csv").exists()
    for png in ("touchdown.png", "histograms.png"):
        assert (out / png).stat().st_size > 10_000
    assert rep["wall_time_s"] > 0 and rep["runs_per_min"] > 0
    return rep


@pytest.mark.integration
def test_local_campaign_of_three_lockstep_landings(tmp_path):
    out = tmp_path / "out"
    code = main(["campaign", "--mission", str(SLOPE10), "--world", str(lab_world(tmp_path)), "--runs", "3",
                 "--seed", "7", "--workers", "2", "--out", str(out), "--no-progress"])
    assert code == 0
    rep = _check_campaign(out, 3, 7)
    assert rep["fan_out"] == {"local_workers": 2}
    # today's ground station in the idealised lab world bonds slope10 (docs/performance.md);
    # the figures are the first contact's and lie on the pad
    assert rep["outcomes"]["sitl_verdict"] == {"bonded": 3} and rep["truth_disagreements"]["runs"] == 0
    assert rep["touchdown"]["runs_with_contact"] == 3 and rep["touchdown"]["pos_err_m"]["max"] < 0.6
    assert rep["corridor_violations"]["runs"] == 0 and rep["corridor_violations"]["runs_judged"] == 3
    world = yaml.safe_load((out / "world.yaml").read_text())
    assert world["pad"]["pitch_deg"] == 10.0 and world["mocap"] == LAB_MOCAP


@pytest.mark.integration
def test_campaign_on_a_dask_local_cluster(tmp_path):
    from distributed import LocalCluster
    out = tmp_path / "out"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address=None) as cluster:
        code = main(["campaign", "--mission", str(SLOPE10), "--world", str(lab_world(tmp_path)), "--runs", "2",
                     "--seed", "3", "--scheduler", cluster.scheduler_address, "--out", str(out), "--no-progress"])
    assert code == 0
    rep = _check_campaign(out, 2, 3)
    assert rep["fan_out"] == {"scheduler": cluster.scheduler_address}
    assert rep["outcomes"]["run_status"] == {"ok": 2}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.integration
def test_campaign_on_a_dask_scheduler_and_worker_in_their_own_processes(tmp_path):
    from distributed import Client
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    logs = open(tmp_path / "dask.log", "w")
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
                              stdout=logs, stderr=subprocess.STDOUT)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "2",
                                       "--no-nanny", "--host", "127.0.0.1", "--no-dashboard"],
                                      stdout=logs, stderr=subprocess.STDOUT, cwd=tmp_path))
        with Client(addr, timeout=30) as c:
            c.wait_for_workers(1, timeout=60)
            (worker_pid,) = c.run(os.getpid).values()
        assert worker_pid == procs[1].pid                    # the runs go to the separate worker process
        out = tmp_path / "out"
        # cut short by the simulated-time limit (the landing through dask is the LocalCluster test's):
        # here the distribution, and timeouts counted as such
        code = main(["campaign", "--mission", str(SLOPE10), "--world", str(lab_world(tmp_path)), "--runs", "2",
                     "--seed", "11", "--scheduler", addr, "--out", str(out), "--no-progress", "--max-sim-time", "8"])
        assert code == 0
        rep = _check_campaign(out, 2, 11)
        assert rep["outcomes"]["run_status"] == {"ok": 2} and rep["outcomes"]["gcs_outcome"] == {"timeout": 2}
        assert rep["timeouts"] == 2 and rep["successes"] == 0 and rep["max_sim_time_s"] == 8.0
    finally:
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        logs.close()


@pytest.mark.integration
def test_sweep_of_pad_pitch_two_values_one_run(tmp_path):
    """The sweep's files and its flights at each value; the flights are cut short at 8 s of
    simulated time (past PREFLIGHT, so the ground station has flown the moved survey) to keep
    this file inside its time budget: landings are the campaign tests'."""
    out = tmp_path / "sweep"
    code = main(["sweep", "--mission", str(SLOPE10), "--world", str(lab_world(tmp_path)), "--param", "pad.pitch_deg",
                 "--values", "10,25", "--runs-per-value", "1", "--seed", "2", "--workers", "2", "--out", str(out),
                 "--no-progress", "--max-sim-time", "8"])
    assert code == 0
    res = json.loads((out / "sweep.json").read_text())
    assert [p["value"] for p in res["points"]] == [10.0, 25.0] and res["seeds"] == [2]
    rows = _read_csv(out / "sweep.csv")
    assert [float(r["value"]) for r in rows] == [10.0, 25.0]
    for g, p in enumerate(res["points"]):
        vdir = out / "values" / f"{g:02d}"
        assert p["runs"] == 1 and p["success_ci95"] == list(judge.wilson_ci95(p["successes"], 1))
        s = json.loads((vdir / "runs" / "000" / "summary.json").read_text())
        assert s["pad_pitch_deg"] == p["value"]                   # the ground station flew the moved survey
        assert yaml.safe_load((vdir / "world.yaml").read_text())["pad"]["pitch_deg"] == p["value"]
        assert p["successes"] == 0 and p["timeouts"] == 1 and s["outcome"] == "timeout"
    assert (out / "sweep.png").stat().st_size > 10_000


def _processes_naming(text: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                if text in (d / "cmdline").read_bytes().decode(errors="replace"):
                    pids.append(int(d.name))
            except OSError:
                pass
    return pids


def _unique_mission(tmp_path: Path, src: Path) -> Path:
    """A copy of a mission under a name no other process uses (the SITL's command line has it)."""
    name = f"campaigntest{os.getpid()}x{time.monotonic_ns()}"
    data = yaml.safe_load(src.read_text())
    data["vehicle"] = str((src.parent / data["vehicle"]).resolve())
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.integration
def test_max_sim_time_ends_the_flight_as_timeout(tmp_path):
    mission = _unique_mission(tmp_path, HOVER)
    code, s, out = run_gcs(tmp_path, mission, "--lockstep", "--max-sim-time", "6", timeout=120)
    assert code == EXIT_TIMEOUT, out
    assert s["outcome"] == "timeout" and s["max_sim_time_s"] == 6.0
    assert 6.0 < s["sim_time_s"] < 6.2 and s["sitl_truth"] is not None
    assert "simulated-time limit 6 s reached" in out
    assert _processes_naming(mission.stem) == []                      # the SITL is gone with the ground station


@pytest.mark.integration
def test_campaign_counts_a_run_past_its_wall_limit_as_a_hang(tmp_path):
    mission = _unique_mission(tmp_path, HOVER)
    out = tmp_path / "out"
    code = main(["campaign", "--mission", str(mission), "--world", str(lab_world(tmp_path)), "--runs", "1",
                 "--run-wall-limit", "4", "--out", str(out), "--no-progress"])
    assert code == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["hangs"] == 1 and rep["successes"] == 0 and rep["outcomes"]["gcs_outcome"] == {"hang": 1}
    assert _processes_naming(mission.stem) == []
