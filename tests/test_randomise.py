"""sitl/app/randomise.py: a world's ``randomise`` section. A seed reproduces the drawn world
exactly, seeds differ, each distribution has its stated spread, a bad entry names the file and
the key, and the pad and start errors go on top of the command line's pad and start."""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sitl.app.randomise import DRAW_STREAM, draw_rng
from sitl.app.worldfile import SCHEMA, WorldError, load_world, parse_world, with_overrides
from sitl.physics.airframe import HeliParams
from sitl.physics.pad import PadGeometry

ROOT = Path(__file__).resolve().parents[1]
N = 2000
NOMINAL = HeliParams()
SURVEY = PadGeometry(np.array([4.5, 0.0, -1.2]), math.radians(60.0))

RAW = {
    "name": "r",
    "pad": {"center_ned_m": [4.5, 0.0, -1.2], "pitch_deg": 60},
    "randomise": {
        "airframe.mass_kg": {"rel_sigma": 0.05},
        "airframe.inertia_kg_m2": {"rel_uniform": 0.10},
        "airframe.drag_area_frd_m2": {"sigma": [0.005, 0.0, 0.01]},
        "mocap.pos_sigma_m": {"uniform": [0.0003, 0.0008]},
        "mocap.dropout_prob": {"sigma": 0.3},          # clipped to the schema's 0 .. 0.5
        "pad.position_error_m": {"sigma": [0.002, 0.002, 0.002]},
        "pad.pitch_error_deg": {"sigma": 0.3},
        "start.position_error_m": {"sigma": [0.02, 0.02, 0.0]},
        "start.yaw_error_deg": {"uniform": [-3.0, 3.0]},
    },
}


def draws(raw=RAW, n=N):
    return [parse_world("w.yaml", raw, seed) for seed in range(n)]


@pytest.fixture(scope="module")
def worlds():
    return draws()


def test_a_seed_reproduces_the_drawn_world_exactly():
    a, b = parse_world("w.yaml", RAW, 11), parse_world("w.yaml", RAW, 11)
    assert dict(a.drawn) == dict(b.drawn) and a.airframe == b.airframe and a.mocap == b.mocap
    fa, fb = with_overrides(a), with_overrides(b)
    assert np.array_equal(fa.pad.center_ned_m, fb.pad.center_ned_m) and fa.pad.pitch_rad == fb.pad.pitch_rad
    assert np.array_equal(fa.start_ned_m, fb.start_ned_m) and fa.start_yaw_rad == fb.start_yaw_rad
    assert set(a.drawn) == set(RAW["randomise"])
    assert json.loads(json.dumps(dict(a.drawn))) == dict(a.drawn)      # plain floats and lists, as in the truth JSON


def test_different_seeds_draw_different_worlds(worlds):
    for key in set(RAW["randomise"]) - {"mocap.dropout_prob"}:        # that one is clipped at 0 half the time
        values = {json.dumps(w.drawn[key]) for w in worlds[:20]}
        assert len(values) == 20, key


def test_the_draw_is_its_own_stream_in_file_order():
    """An oracle: the first entry is the world's value times 1 + the first normal of
    default_rng([seed, 1]); the SITL's noise stream default_rng(seed) is never touched."""
    for seed in (0, 5, 123):
        want = NOMINAL.mass_kg * (1.0 + np.random.default_rng([seed, DRAW_STREAM]).normal(0.0, 0.05))
        assert parse_world("w.yaml", RAW, seed).drawn["airframe.mass_kg"] == want
        assert draw_rng(seed).random() != np.random.default_rng(seed).random()


def test_no_randomise_section_draws_nothing():
    w = parse_world("w.yaml", {"name": "plain"}, 3)
    assert dict(w.drawn) == {} and w.airframe == NOMINAL
    flown = with_overrides(w, pad=SURVEY)
    assert np.array_equal(flown.pad.center_ned_m, SURVEY.center_ned_m) and flown.pad.pitch_rad == SURVEY.pitch_rad


def test_distributions_have_their_stated_spread(worlds):
    def stat(values, mean, sigma):
        v = np.asarray(values, dtype=float)
        assert v.mean() == pytest.approx(mean, abs=4 * sigma / math.sqrt(N) + 1e-15)
        assert v.std() == pytest.approx(sigma, rel=0.08)
    stat([w.airframe.mass_kg for w in worlds], NOMINAL.mass_kg, 0.05 * NOMINAL.mass_kg)
    inertia = np.array([w.airframe.inertia_kg_m2 for w in worlds])
    base = np.array(NOMINAL.inertia_kg_m2)
    assert np.all(inertia >= 0.9 * base) and np.all(inertia <= 1.1 * base)
    for i in range(3):
        stat(inertia[:, i], base[i], 0.1 * base[i] / math.sqrt(3))
    assert abs(np.corrcoef(inertia[:, 0], inertia[:, 1])[0, 1]) < 0.1     # elements drawn independently
    drag = np.array([w.airframe.drag_area_frd_m2 for w in worlds])
    stat(drag[:, 0], NOMINAL.drag_area_frd_m2[0], 0.005)
    assert np.all(drag[:, 1] == NOMINAL.drag_area_frd_m2[1])             # a zero sigma leaves it alone
    stat(drag[:, 2], NOMINAL.drag_area_frd_m2[2], 0.01)
    sig = [w.mocap.pos_sigma_m for w in worlds]
    assert 0.0003 <= min(sig) and max(sig) <= 0.0008
    stat(sig, 0.00055, 0.0005 / math.sqrt(12))
    drop = np.array([w.mocap.dropout_prob for w in worlds])
    assert drop.min() == 0.0 and drop.max() <= 0.5 and np.mean(drop == 0.0) == pytest.approx(0.5, abs=0.05)
    flown = [with_overrides(w) for w in worlds]
    pad = np.array([f.pad.center_ned_m for f in flown]) - RAW["pad"]["center_ned_m"]
    for i in range(3):
        stat(pad[:, i], 0.0, 0.002)
    stat([math.degrees(f.pad.pitch_rad) - 60.0 for f in flown], 0.0, 0.3)
    start = np.array([f.start_ned_m for f in flown])
    stat(start[:, 0], 0.0, 0.02)
    assert np.all(start[:, 2] == 0.0)
    yaw = np.degrees([f.start_yaw_rad for f in flown])
    assert yaw.min() >= -3.0 and yaw.max() <= 3.0
    stat(yaw, 0.0, 6.0 / math.sqrt(12))


def test_pad_and_start_errors_go_on_top_of_the_command_line():
    """`gcs run` without `--world` passes the survey as `--pad`; with `--world` as
    `--pad-default`, used only when the world has no pad: either way true pad = survey + error."""
    raw = {"randomise": {"pad.position_error_m": {"sigma": [0.002, 0.002, 0.002]},
                         "pad.pitch_error_deg": {"sigma": 0.3},
                         "start.position_error_m": {"sigma": [0.02, 0.02, 0.0]}}}
    w = parse_world("w.yaml", raw, 4)
    err = np.array(w.drawn["pad.position_error_m"])
    for flown in (with_overrides(w, pad=SURVEY), with_overrides(w, pad_default=SURVEY)):
        assert np.allclose(flown.pad.center_ned_m, SURVEY.center_ned_m + err, atol=1e-15)
        assert flown.pad.pitch_rad == pytest.approx(SURVEY.pitch_rad + math.radians(w.drawn["pad.pitch_error_deg"]))
    own = parse_world("w.yaml", raw | {"pad": {"center_ned_m": [6.0, 0.0, -1.0], "pitch_deg": 30}}, 4)
    flown = with_overrides(own, pad_default=SURVEY)                      # the world's own pad wins over the default
    assert np.allclose(flown.pad.center_ned_m, np.array([6.0, 0.0, -1.0]) + err, atol=1e-15)
    start = with_overrides(w, start_ned_m=[1.0, 2.0, 0.0], start_yaw_rad=0.5)
    assert np.allclose(start.start_ned_m, np.array([1.0, 2.0, 0.0]) + w.drawn["start.position_error_m"])
    assert start.start_yaw_rad == 0.5
    assert with_overrides(w, start_default=(3.0, 0.0, 0.0, 0.2)).start_ned_m[0] == pytest.approx(
        3.0 + w.drawn["start.position_error_m"][0])
    fixed = parse_world("w.yaml", raw | {"start_ned_m": [0.5, 0.0, 0.0]}, 4)   # a world with its own start keeps it
    assert with_overrides(fixed, start_default=(3.0, 0.0, 0.0, 0.2)).start_ned_m[0] == pytest.approx(
        0.5 + w.drawn["start.position_error_m"][0])
    steep = parse_world("w.yaml", {"randomise": {"pad.pitch_error_deg": {"uniform": [5.0, 5.0]}}}, 0)
    assert with_overrides(steep, pad=PadGeometry(np.zeros(3), math.radians(88.0))).pad.pitch_rad == math.pi / 2


@pytest.mark.parametrize("entry,key,reason", [
    ({"airframe.mass": {"sigma": 0.1}}, "randomise.airframe.mass", "not a number or vector key"),
    ({"mocap.latency_ms": {"sigma": 0.1}}, "randomise.mocap.latency_ms", "not a number or vector key"),
    ({"airframe.mass_kg.x": {"sigma": 0.1}}, "randomise.airframe.mass_kg.x", "not a number or vector key"),
    ({"name": {"sigma": 0.1}}, "randomise.name", "not a number or vector key"),
    ({"faults": {"sigma": 0.1}}, "randomise.faults", "not a number or vector key"),
    ({"airframe.mass_kg": {"gauss": 0.1}}, "randomise.airframe.mass_kg", "must be one of"),
    ({"airframe.mass_kg": {"sigma": 0.1, "uniform": [1, 2]}}, "randomise.airframe.mass_kg", "must be one of"),
    ({"airframe.mass_kg": 0.1}, "randomise.airframe.mass_kg", "must be one of"),
    ({"airframe.mass_kg": {"sigma": -0.1}}, "randomise.airframe.mass_kg.sigma", ">= 0"),
    ({"airframe.mass_kg": {"sigma": [0.1, 0.1, 0.1]}}, "randomise.airframe.mass_kg.sigma", ">= 0"),
    ({"airframe.mass_kg": {"uniform": [2.0, 1.0]}}, "randomise.airframe.mass_kg.uniform", "low is above high"),
    ({"airframe.mass_kg": {"rel_uniform": 1.5}}, "randomise.airframe.mass_kg.rel_uniform", "[0, 1)"),
    ({"airframe.inertia_kg_m2": {"rel_sigma": [0.1, 0.1]}}, "randomise.airframe.inertia_kg_m2.rel_sigma", "3"),
    ({"airframe.inertia_kg_m2": {"uniform": [[0, 1], [0, 1]]}}, "randomise.airframe.inertia_kg_m2.uniform", "3"),
    ({"pad.pitch_error_deg": {"rel_sigma": 0.1}}, "randomise.pad.pitch_error_deg.rel_sigma", "about zero"),
    ({"pad.pitch_deg": {"sigma": 1.0}}, "randomise.pad.pitch_deg", "no pad section"),
    ({"airframe.thrust_to_weight": {"uniform": [0.5, 0.6]}}, "airframe.thrust_to_weight", "cannot hover"),
])
def test_a_bad_randomise_entry_names_the_file_and_the_key(tmp_path, entry, key, reason):
    p = tmp_path / "bad.yaml"
    p.write_text(json.dumps({"name": "bad", "randomise": entry}))      # JSON is YAML
    with pytest.raises(WorldError) as info:
        load_world(p, seed=2)
    assert info.value.file == str(p) and info.value.key == key and reason in info.value.reason, str(info.value)


def test_a_bad_value_under_a_randomised_key_is_named_as_the_key(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("airframe:\n  mass_kg: heavy\nrandomise:\n  airframe.mass_kg: {rel_sigma: 0.05}\n")
    with pytest.raises(WorldError) as info:
        load_world(p)
    assert info.value.key == "airframe.mass_kg" and "must be a number" in info.value.reason


def test_every_number_and_vector_key_of_the_schema_is_randomisable():
    """The draw works on the raw file by key path, so any key the schema has (including ones
    added later) can be drawn; the drawn value is what the world then holds."""
    def keys(spec, prefix=""):
        for k, f in spec.items():
            if isinstance(f, dict):
                yield from keys(f, f"{prefix}{k}.")
            elif f.kind in ("float", "vec3") and not prefix.startswith("pad."):
                yield f"{prefix}{k}", f
    found = 0
    for key, f in keys(SCHEMA):
        w = parse_world("w.yaml", {"randomise": {key: {"rel_uniform": 0.01}}}, 0)
        assert key in w.drawn, key
        found += 1
    assert found > 40


def test_sitl_refuses_a_bad_randomise_entry_with_exit_2(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: bad\nrandomise:\n  airframe.mass: {sigma: 0.1}\n")
    proc = subprocess.run([sys.executable, "-m", "sitl", "run", "--world", str(p), "--max-sim-time", "0.1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert f"sitl: {p}: randomise.airframe.mass: not a number or vector key" in proc.stderr


def test_gcs_run_with_a_world_hands_the_survey_as_the_default_pad():
    """The ground station still never reads the world: it passes its mission's pad and start
    as defaults, which the SITL uses only if the world has none (gcs/app/cli.py, _world_args)."""
    from gcs.app.cli import _world_args
    from gcs.mission.missionfile import load_mission
    mission = load_mission(ROOT / "missions" / "slope60.yaml")
    with_world = _world_args(argparse.Namespace(world="worlds/lab.yaml"), mission)
    without = _world_args(argparse.Namespace(world=None), mission)
    assert with_world[:2] == ["--world", "worlds/lab.yaml"]
    opts = [a.partition("=") for a in with_world[2:]], [a.partition("=") for a in without]
    assert [o[0] for o in opts[0]] == ["--pad-default", "--start-default"] and [o[0] for o in opts[1]] == ["--pad", "--start"]
    assert [o[2] for o in opts[0]] == [o[2] for o in opts[1]]
    # a value that starts with '-' (a pad south or west of the origin) must not read as an option
    assert opts[1][0][2] == "4.5,0.0,-1.2,60.0,1.2,0.0"


@pytest.mark.integration
def test_a_lab_flight_flies_the_world_its_seed_draws(tmp_path):
    """slope60 in worlds/lab.yaml, seed 0: the SITL flies the world load_world draws for that
    seed (its truth JSON's `drawn`), on the mission's survey plus the drawn pad error. What the
    ground station makes of it is measured, not asserted (docs/worlds.md#what-the-shipped-worlds-give)."""
    from procs import MISSIONS, run_gcs
    code, s, log = run_gcs(tmp_path, MISSIONS / "slope60.yaml", "--lockstep", "--seed", "0",
                           "--world", str(ROOT / "worlds" / "lab.yaml"))
    assert s is not None, log
    truth = s["sitl_truth"]
    assert truth["world"] == "lab"
    assert truth["drawn"] == json.loads(json.dumps(dict(load_world(ROOT / "worlds" / "lab.yaml", 0).drawn)))
    # The world has no pad: without the survey handed over as --pad-default the preflight check
    # `pad` would never pass and nothing would arm.
    assert s["preflight_failure"] is None and "ARM" in [p["name"] for p in s["phases"]], log
