"""sitl/app/worldfile.py: the world is the SITL's alone. The shipped worlds load, a mission key
in a world is refused (exit 2, naming file and key), the airframe a world gives is the one
JSBSim integrates, and the ground station hands a world to its SITL without reading it."""
from __future__ import annotations

import builtins
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from contract.schema import MISSION_KEYS, WORLD_KEYS
from sitl.app.worldfile import WorldError, load_world
from sitl.physics.airframe import HeliParams
from sitl.physics.fdm import Fdm

ROOT = Path(__file__).resolve().parents[1]
WORLDS = sorted((ROOT / "worlds").glob("*.yaml"))
SLUG_FT2_KG_M2 = 1.3558179483314
SLUG_KG = 14.593902937


# Worlds without a pad of their own: the true pad is the mission's survey (`gcs run --world`
# hands it over as `--pad-default`), plus the drawn pad error where the world draws one.
SURVEYED_PAD = {"lab.yaml", "stress.yaml", "ideal.yaml", "row_mocap_att03.yaml", "row_mocap_att05.yaml",
                "row_mocap_pos2mm.yaml", "row_mocap_burst.yaml", "row_servo_40ms.yaml", "row_tpp_lag_010.yaml",
                "row_mocap_att03_ideal.yaml", "row_mocap_pos2mm_ideal.yaml"}
RANDOMISED = {"lab.yaml", "stress.yaml"}


@pytest.mark.parametrize("path", WORLDS, ids=lambda p: p.name)
def test_shipped_worlds_load(path):
    for seed in (0, 1):
        w = load_world(path, seed)
        assert w.file == str(path) and (w.pad is None) == (path.name in SURVEYED_PAD)
        assert bool(w.drawn) == (path.name in RANDOMISED)
    if path.name in RANDOMISED:
        a, b = load_world(path, 0), load_world(path, 1)
        assert dict(a.drawn) != dict(b.drawn)
        # the truer helicopter's own effects are drawn too: actuator delay, CG, wind
        assert {"airframe.servo_delay_s", "airframe.cg_offset_frd_m", "wind.mean_ned_m_s"} <= set(a.drawn)
        assert a.airframe.servo_delay_s == a.drawn["airframe.servo_delay_s"] and not a.wind.still


def test_mocap_realism_keys_are_checked(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text("mocap:\n  burst_duration_s: 0.1\n  pos_bias_m: 0.001\n  latency_jitter_s: 0.002\n")
    m = load_world(p).mocap
    assert m.burst_duration_s == (0.1, 0.1) and m.pos_bias_m == 0.001 and m.latency_jitter_s == 0.002
    for bad, key in (("burst_duration_s: [0.2, 0.05]", "mocap.burst_duration_s"),
                     ("burst_duration_s: [0.05, -1]", "mocap.burst_duration_s[1]"),
                     ("burst_duration_s: [0.05, 0.1, 0.2]", "mocap.burst_duration_s"),
                     ("freeze_rate_per_s: -1", "mocap.freeze_rate_per_s")):
        p.write_text(f"mocap:\n  {bad}\n")
        with pytest.raises(WorldError) as info:
            load_world(p)
        assert info.value.key == key



def test_a_repeated_key_in_a_world_is_refused_naming_its_line(tmp_path):
    """Regression (issue 14): a doubled key kept its last value; now it is refused like a mission's."""
    p = tmp_path / "w.yaml"
    p.write_text("name: w\nmocap:\n  latency_s: 0.01\n  latency_s: 0.5\n")
    with pytest.raises(WorldError) as info:
        load_world(p)
    assert (info.value.file, info.value.key) == (str(p), "mocap.latency_s")
    assert info.value.reason == "duplicate key at line 4 (first at line 3)"

def test_default_world_is_the_nominal_airframe_without_a_pad():
    w = load_world(None)
    assert w.airframe == HeliParams() and w.pad is None and w.faults == ()


@pytest.mark.parametrize("key", sorted(MISSION_KEYS - WORLD_KEYS) + ["sim"])
def test_a_mission_key_in_a_world_is_refused(tmp_path, key):
    p = tmp_path / "w.yaml"
    p.write_text(f"name: w\n{key}: {{}}\n")
    with pytest.raises(WorldError) as info:
        load_world(p)
    assert info.value.file == str(p) and info.value.key == key and "mission" in info.value.reason


def test_sitl_refuses_a_mission_as_its_world_with_exit_2():
    proc = subprocess.run([sys.executable, "-m", "sitl", "run", "--world", str(ROOT / "missions" / "slope60.yaml"),
                           "--max-sim-time", "0.1"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "slope60.yaml: " in proc.stderr and "is a mission key" in proc.stderr


def test_airframe_from_the_world_is_what_jsbsim_integrates(tmp_path):
    p = tmp_path / "heavy.yaml"
    p.write_text("name: heavy\nairframe:\n  mass_kg: 1.45\n  inertia_kg_m2: [0.010, 0.019, 0.015]\n"
                 "  skid_depth_m: 0.18\n")
    a = load_world(p).airframe
    assert a.mass_kg == 1.45 and a.skid_depth_m == 0.18 and a.rotor_radius_m == HeliParams().rotor_radius_m
    f = Fdm(a)._f
    assert f["inertia/mass-slugs"] * SLUG_KG == pytest.approx(1.45, rel=1e-5)
    for axis, want in zip(("ixx", "iyy", "izz"), a.inertia_kg_m2):
        assert f[f"inertia/{axis}-slugs_ft2"] * SLUG_FT2_KG_M2 == pytest.approx(want, rel=1e-4)
    assert a.structure_points_frd_m()["SKID_LF"][2] == 0.18


def test_world_values_are_checked(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text("name: w\nmocap:\n  pos_sigma_m: -1\n")
    with pytest.raises(WorldError) as info:
        load_world(p)
    assert info.value.key == "mocap.pos_sigma_m"
    p.write_text("name: w\nairframe:\n  no_such_constant: 1\n")
    with pytest.raises(WorldError) as info:
        load_world(p)
    assert info.value.key == "airframe.no_such_constant" and "unknown key" in info.value.reason


@pytest.mark.integration
def test_the_ground_station_hands_the_world_over_unread(tmp_path, monkeypatch):
    """`gcs run --world W`, in this process: every way Python opens a file is watched, and W is
    never opened by the ground station; the SITL (a separate process) flies in W."""
    world = tmp_path / "probe-world.yaml"
    world.write_text("name: probe-world\nstart_ned_m: [0.2, 0.0, 0.0]\n")
    touched = []
    real_open, real_io_open, real_os_open = builtins.open, io.open, os.open

    def watch(real):
        def opener(file, *a, **kw):
            if isinstance(file, (str, os.PathLike)) and Path(file).name == world.name:
                touched.append(str(file))
            return real(file, *a, **kw)
        return opener
    monkeypatch.setattr(builtins, "open", watch(real_open))
    monkeypatch.setattr(io, "open", watch(real_io_open))
    monkeypatch.setattr(os, "open", watch(real_os_open))
    from gcs.app.cli import main
    summary = tmp_path / "summary.json"
    code = main(["run", "--mission", str(ROOT / "missions" / "hover.yaml"), "--world", str(world), "--lockstep",
                 "--no-dashboard", "--quiet", "--summary-json", str(summary), "--log-dir", str(tmp_path / "log")])
    s = json.loads(summary.read_text())
    assert touched == []
    assert code == 0 and s["outcome"] == "landed"
    assert s["sitl_truth"]["world"] == "probe-world"


@pytest.mark.integration
def test_a_world_the_sitl_refuses_is_bad_input_and_nothing_flies(tmp_path):
    world = tmp_path / "bad.yaml"
    world.write_text("name: bad\nhover: {}\n")
    proc = subprocess.run([sys.executable, "-m", "gcs", "run", "--mission", str(ROOT / "missions" / "hover.yaml"),
                           "--world", str(world), "--lockstep", "--no-dashboard",
                           "--log-dir", str(tmp_path / "log")], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "bad.yaml: hover: is a mission key" in proc.stderr
    assert "Arming" not in proc.stdout
    assert not (tmp_path / "log").exists()
