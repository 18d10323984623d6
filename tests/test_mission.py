"""gcs/mission/missionfile.py: every shipped mission loads; every broken one is refused with file, key and reason.

The corpus of broken missions is tests/missions_bad/*.yaml; tests/missions_bad/index.tsv says, for
each file, which key the error must name and a fragment of the reason.
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path
from types import MappingProxyType

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.mission.missionfile import SCHEMA, F, MissionError, load_mission
from gcs.app.config import build_config

from conftest import BAD_MISSIONS, MISSIONS


def _index() -> dict[str, tuple[str, str]]:
    rows = {}
    for line in (BAD_MISSIONS / "index.tsv").read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        name, key, reason = line.split("\t")
        assert name not in rows, f"duplicate row for {name}"
        rows[name] = (key, reason)
    return rows


INDEX = _index()
VEHICLE = MISSIONS.parent / "vehicles" / "eolo-pro.yaml"
MINIMAL = f"name: t\nvehicle: {VEHICLE}\nhover:\n  position_ned_m: [0.0, 0.0, -1.5]\n"


def _load_text(text: str, name: str = "m.yaml"):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / name
        p.write_text(text)
        return load_mission(p)


# ---------------------------------------------------------------- the broken corpus
def test_corpus_and_index_agree():
    on_disk = {p.name for p in BAD_MISSIONS.glob("*.yaml")}
    assert on_disk == set(INDEX)
    assert (BAD_MISSIONS / "empty.yaml").stat().st_size == 0     # really empty, not just a comment


@pytest.mark.parametrize("name", sorted(INDEX))
def test_broken_mission_is_refused_naming_file_key_and_reason(name):
    key, reason = INDEX[name]
    path = BAD_MISSIONS / name
    with pytest.raises(MissionError) as info:
        load_mission(path)
    e = info.value
    text = str(e)
    assert e.file == str(path)
    assert text.startswith(f"{path}: {key}")
    assert name in text and key in text and reason in text
    assert e.reason and e.reason in text


def test_section_that_is_not_a_mapping_names_the_section_key():
    with pytest.raises(MissionError) as info:
        load_mission(BAD_MISSIONS / "section_not_mapping.yaml")
    assert info.value.key == "gains"


def test_missing_file():
    path = BAD_MISSIONS / "does_not_exist.yaml"
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert info.value.key == "<file>" and "cannot read" in str(info.value) and str(path) in str(info.value)


# ---------------------------------------------------------------- the shipped missions
SHIPPED = sorted(MISSIONS.glob("*.yaml"))


def test_missions_folder_is_not_empty():
    assert {"hover.yaml", "slope60.yaml"} <= {p.name for p in SHIPPED}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_mission_loads_and_builds(path):
    m = load_mission(path)
    raw = yaml.safe_load(path.read_text())
    assert m.file == str(path) and m.raw_text == path.read_text()
    assert m.has_pad == ("pad" in raw)
    c = build_config(m)
    cfg, model, gains = c.seq, c.model, c.gains
    assert cfg.has_pad == m.has_pad
    assert cfg.corridor.margin_m(cfg.hover_pos_ned_m) >= 0.0
    assert cfg.corridor.margin_m(cfg.recover_pos_ned_m) >= 0.0
    assert model.mass_kg > 0 and gains.tilt_max_rad > 0


def test_defaults_are_filled_in_and_the_mission_is_immutable():
    m = load_mission(MISSIONS / "hover.yaml")
    assert not m.has_pad and m.section("pad") is None
    assert m.get("gains", "lambda_p") == SCHEMA["gains"]["lambda_p"].default
    assert m.vehicle.mass_kg == 1.3 and m.vehicle.file.endswith("vehicles/eolo-pro.yaml")
    assert m.get("hover", "position_ned_m") == (0.0, 0.0, -1.5)
    assert m.get("approach", "x_switch_m") is None
    assert isinstance(m.data, MappingProxyType) and isinstance(m.section("hover"), MappingProxyType)
    with pytest.raises(TypeError):
        m.data["name"] = "x"
    with pytest.raises(TypeError):
        m.section("hover")["hold_s"] = 1.0


def test_slope60_values():
    m = load_mission(MISSIONS / "slope60.yaml")
    assert m.name == "slope60"
    assert m.get("pad", "pitch_deg") == 60.0
    assert m.get("pad", "center_ned_m") == (4.5, 0.0, -1.2)
    assert m.get("flare", "mode") == "closed_loop"
    assert isinstance(m.get("hover", "hold_s"), float)        # ints in YAML become floats


# ---------------------------------------------------------------- the schema itself
def _fields(spec=SCHEMA, prefix=""):
    for k, f in spec.items():
        if isinstance(f, dict):
            yield from _fields(f, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", f


FLOAT_FIELDS = [(k, f) for k, f in _fields() if f.kind == "float"]


@pytest.mark.parametrize("key, f", list(_fields()), ids=lambda v: v if isinstance(v, str) else "")
def test_schema_defaults_are_valid(key, f: F):
    assert f.doc, f"{key} has no doc string"
    if f.kind == "float" and f.default not in (None, ...):
        assert f.lo <= f.default <= f.hi
    if isinstance(f.kind, tuple) and f.default is not ...:
        assert f.default in f.kind


# gains and the limits that no cross-field check uses: any in-range value must load
FREE = [(k, f) for k, f in FLOAT_FIELDS if k.startswith(("gains.", "limits.", "approach.glide"))]


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(FREE), st.data())
def test_in_range_values_load_and_out_of_range_values_are_refused(field, data):
    key, f = field
    section, name = key.split(".")
    value = data.draw(st.floats(f.lo, f.hi))
    m = _load_text(MINIMAL + f"{section}:\n  {name}: {value:.17e}\n")   # YAML 1.1 floats need the dot
    assert m.get(section, name) == pytest.approx(value)
    bad = data.draw(st.one_of(st.floats(f.hi, f.hi + 1e3, exclude_min=True),
                              st.floats(f.lo - 1e3, f.lo, exclude_max=True)))
    with pytest.raises(MissionError) as info:
        _load_text(MINIMAL + f"{section}:\n  {name}: {bad:.17e}\n")
    assert info.value.key == key
    assert "must be" in info.value.reason


@pytest.mark.parametrize("text, key", [
    (MINIMAL.replace("-1.5", "-0.3"), None),                                    # exactly the minimum altitude
    (MINIMAL.replace("-1.5", "-0.29"), "hover.position_ned_m"),
    (MINIMAL.replace("-1.5", "-3.0"), None),                                    # exactly the ceiling
    (MINIMAL.replace("-1.5", "-3.01"), "hover.position_ned_m"),
    (MINIMAL.replace("0.0, 0.0", "-1.0, 0.5"), None),       # on the wall at x_min (default half width 0.5)
    (MINIMAL.replace("0.0, 0.0", "-1.0, 0.51"), "hover.position_ned_m"),
    (MINIMAL.replace("0.0, 0.0", "5.0, -1.5"), None),       # on the wall at x_max (default half width 1.5)
    (MINIMAL.replace("0.0, 0.0", "5.0, -1.51"), "hover.position_ned_m"),
    (MINIMAL.replace("0.0, 0.0", "-1.01, 0.0"), "hover.position_ned_m"),
    (MINIMAL.replace("0.0, 0.0", "5.01, 0.0"), "hover.position_ned_m"),
])
def test_corridor_boundaries(text, key):
    if key is None:
        _load_text(text)
    else:
        with pytest.raises(MissionError) as info:
            _load_text(text)
        assert info.value.key == key


def test_no_world_truth_in_a_mission():
    """Every key of a world file that is not also a mission key is refused, naming the world file's job."""
    from contract.schema import MISSION_KEYS, WORLD_KEYS
    for key in sorted(WORLD_KEYS - MISSION_KEYS) + ["sim"]:
        with pytest.raises(MissionError) as info:
            _load_text(MINIMAL + f"{key}: {{}}\n")
        assert info.value.key == key and "world" in info.value.reason


def test_vehicle_path_is_relative_to_the_mission_file(tmp_path):
    (tmp_path / "v").mkdir()
    (tmp_path / "v" / "heli.yaml").write_text(VEHICLE.read_text().replace("mass_kg: 1.3", "mass_kg: 1.35"))
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "m.yaml").write_text(MINIMAL.replace(str(VEHICLE), "../v/heli.yaml"))
    m = load_mission(tmp_path / "m" / "m.yaml")
    assert m.vehicle.mass_kg == 1.35 and build_config(m).model.mass_kg == 1.35


def test_pad_lower_edge_exactly_on_the_ground_is_allowed():
    a = math.radians(60.0)
    z = -0.5 * 1.2 * math.sin(a) - 1e-9
    text = (f"name: t\nvehicle: {VEHICLE}\nhover:\n  position_ned_m: [2.0, 0.0, -2.0]\n"
            f"pad:\n  center_ned_m: [4.5, 0.0, {z!r}]\n  pitch_deg: 60\n")
    assert _load_text(text).has_pad
    with pytest.raises(MissionError) as info:
        _load_text(text.replace(repr(z), repr(z + 0.01)))
    assert info.value.key == "pad.center_ned_m" and "below the ground" in info.value.reason


# ---------------------------------------------------------------- duplicate keys (issue 14)
@pytest.mark.parametrize("text,key,line,first", [
    (MINIMAL + "name: again\n", "name", 5, 1),                                        # top level
    (MINIMAL + "  hold_s: 3\n  yaw_deg: 0\n  hold_s: 30\n", "hover.hold_s", 7, 5),    # nested
    (MINIMAL + "gains:\n  lambda_p: 1\n  lambda_p: 2\n", "gains.lambda_p", 7, 6),      # another section
])
def test_a_repeated_key_is_refused_naming_its_line(text, key, line, first):
    """Regression: PyYAML kept the last of two equal keys, so a doubled key silently replaced the first."""
    with pytest.raises(MissionError) as info:
        _load_text(text)
    assert info.value.key == key
    assert info.value.reason == f"duplicate key at line {line} (first at line {first})"


def test_a_repeated_key_is_refused_before_the_schema_sees_it():
    """Even a key the schema would refuse anyway is first refused as a duplicate, wherever it is."""
    from contract.schema import FileError, parse_yaml
    with pytest.raises(FileError) as info:
        parse_yaml("a:\n  - {b: 1}\n  - {c: 1, c: 2}\n", "f.yaml")
    assert (info.value.key, info.value.reason) == ("a[1].c", "duplicate key at line 3 (first at line 3)")


def test_equal_keys_in_different_mappings_and_merge_keys_still_load():
    from contract.schema import parse_yaml
    assert parse_yaml("a: {x: 1}\nb: {x: 2}\n", "f.yaml") == {"a": {"x": 1}, "b": {"x": 2}}
    # a key beside a merge overrides the merged one (YAML's merge rule), it is not a duplicate
    text = "base: &b {x: 1, y: 2}\nc:\n  <<: *b\n  y: 3\nd:\n  <<: [*b, {z: 4}]\n"
    assert parse_yaml(text, "f.yaml") == {"base": {"x": 1, "y": 2}, "c": {"x": 1, "y": 3},
                                          "d": {"x": 1, "y": 2, "z": 4}}
    assert _load_text(MINIMAL + "  hold_s: 3\n").get("hover", "hold_s") == 3.0
