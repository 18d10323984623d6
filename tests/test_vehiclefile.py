"""gcs/mission/vehiclefile.py: the shipped vehicle loads and is what the ground station uses;
every broken vehicle file is refused with file, key and reason."""
from __future__ import annotations

from pathlib import Path

import pytest

from gcs.app.config import build_config
from gcs.mission.missionfile import MissionError, load_mission
from gcs.mission.vehiclefile import SCHEMA, load_vehicle
from contract.schema import FileError

ROOT = Path(__file__).resolve().parents[1]
BAD = Path(__file__).resolve().parent / "vehicles_bad"
INDEX = {name: (key, reason) for name, key, reason in
         (line.split("\t") for line in (BAD / "index.tsv").read_text().splitlines()
          if line.strip() and not line.startswith("#"))}


def test_corpus_and_index_agree():
    assert {p.name for p in BAD.glob("*.yaml") if not p.name.startswith("mission_")} == set(INDEX)


@pytest.mark.parametrize("name", sorted(INDEX))
def test_broken_vehicle_file_is_refused_naming_file_key_and_reason(name):
    key, reason = INDEX[name]
    with pytest.raises(FileError) as info:
        load_vehicle(BAD / name)
    assert info.value.file == str(BAD / name) and info.value.key == key and reason in info.value.reason
    assert str(info.value).startswith(f"{BAD / name}: {key}: ")


def test_a_mission_naming_a_bad_vehicle_file_names_that_file():
    with pytest.raises(MissionError) as info:
        load_mission(BAD / "mission_naming_bad_vehicle.yaml")
    e = info.value
    assert e.file == str(BAD / "out_of_range_high.yaml") and e.key == "mass_kg"
    assert "mission_naming_bad_vehicle.yaml" in e.reason


def test_no_vehicle_constant_has_a_default_in_the_ground_station():
    def fields(spec):
        for f in spec.values():
            yield from (fields(f) if isinstance(f, dict) else [f])
    assert all(f.required for f in fields(SCHEMA))


def test_every_vehicle_constant_reaches_the_configuration(tmp_path):
    """Change each number of the vehicle file and see the ground station's configuration change."""
    mission = (ROOT / "missions" / "slope60.yaml").read_text()
    text = (ROOT / "vehicles" / "eolo-pro.yaml").read_text()

    def flown(vehicle_text: str) -> str:
        """Everything the ground station flies with, as text (the mission text aside)."""
        (tmp_path / "v.yaml").write_text(vehicle_text)
        (tmp_path / "m.yaml").write_text(mission.replace("../vehicles/eolo-pro.yaml", "v.yaml"))
        c = build_config(load_mission(tmp_path / "m.yaml"))
        return repr((c.seq, c.model, c.gains, dict(c.vehicle_params), c.governed_rpm))

    changes = {"mass_kg: 1.3": "mass_kg: 1.4", "skid_depth_m: 0.16": "skid_depth_m: 0.18",
               "zero_thrust: 0.2": "zero_thrust: 0.25", "thrust_per_unit_n: 35.06": "thrust_per_unit_n: 40.0",
               "u_n_s2_m2: 0.012": "u_n_s2_m2: 0.02", "v_n_s2_m2: 0.036": "v_n_s2_m2: 0.04",
               "heave_damping_n_s_m: 0.78": "heave_damping_n_s_m: 0.9", "governed_rpm: 2600": "governed_rpm: 1500",
               "gain_per_s: 8.9": "gain_per_s: 10.0", "rate_lag_s: 0.005": "rate_lag_s: 0.08",
               "pitch_rate_max_rad_s: 4.05": "pitch_rate_max_rad_s: 3.0", "drag_per_s: 0.1": "drag_per_s: 0.2",
               "rate_ff_gain: 1.57": "rate_ff_gain: 1.0", "  delay_s: 0.10": "  delay_s: 0.06", "thrust_delay_s: 0.12": "thrust_delay_s: 0.08",
               "radius_m: 0.435": "radius_m: 0.5", "hub_height_m: 0.096": "hub_height_m: 0.12",
               "GUID_TIMEOUT: 0.5": "GUID_TIMEOUT: 1.0"}
    base = flown(text)
    assert flown(text) == base
    for old, new in changes.items():
        assert old in text, old
        assert flown(text.replace(old, new)) != base, f"{old} -> {new} changed nothing"
