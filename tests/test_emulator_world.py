"""The world's ``autopilot`` section: the vehicle's onboard parameters as its owner left them and
when its EKF is ready (sitl/app/worldfile.py), handed to the emulator by sitl/app/main.py."""
from __future__ import annotations

import pytest

from contract.mav import mavlink
from contract.schema import WORLD_KEYS
from emulator_helpers import ARM, Sim, command
from sitl.app.worldfile import WorldError, load_world
from sitl.autopilot.emulator import EKF_READY_S, Autopilot


def world(tmp_path, text):
    p = tmp_path / "w.yaml"
    p.write_text(text)
    return load_world(p)


def test_default_world_has_stock_parameters_and_a_short_ekf_wait():
    w = load_world(None)
    assert dict(w.autopilot.params) == {} and w.autopilot.ekf_ready_s == EKF_READY_S
    assert EKF_READY_S <= 3.0          # the ground station arms at t = 3.0 s
    assert "autopilot" in WORLD_KEYS


def test_params_and_ekf_ready_reach_the_vehicle(tmp_path):
    w = world(tmp_path, "autopilot:\n  params: {H_RSC_RUNUP_TIME: 4, RPM1_TYPE: 10}\n  ekf_ready_s: 25\n")
    ap = Autopilot(mavlink.MAVLink(None, srcSystem=1), 0.56, 2600.0, params=w.autopilot.params,
                   ekf_ready_s=w.autopilot.ekf_ready_s)
    assert ap.params["H_RSC_RUNUP_TIME"] == 4.0 and ap.params["RPM1_TYPE"] == 10.0
    sim = Sim(ap, 3.0)
    sim.step([command(ARM, 1)])
    assert not ap.armed


@pytest.mark.parametrize("text, key, why", [
    ("autopilot:\n  params: {NO_SUCH_PARAM: 1}\n", "autopilot.params.NO_SUCH_PARAM", "not a parameter"),
    ("autopilot:\n  params: {DISARM_DELAY: 2.5}\n", "autopilot.params.DISARM_DELAY", "not a value of its type"),
    ("autopilot:\n  params: {DISARM_DELAY: 300}\n", "autopilot.params.DISARM_DELAY", "not a value of its type"),
    ("autopilot:\n  ekf_ready_s: -1\n", "autopilot.ekf_ready_s", ">= 0"),
    ("autopilot:\n  bogus: 1\n", "autopilot.bogus", "unknown key"),
])
def test_bad_autopilot_section_names_file_key_reason(tmp_path, text, key, why):
    with pytest.raises(WorldError) as e:
        world(tmp_path, text)
    assert e.value.key == key and why in e.value.reason and e.value.file.endswith("w.yaml")
