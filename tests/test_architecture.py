"""The architecture holds: the import-linter contracts in pyproject.toml (gcs and sitl share only
`contract`; each side is layered; pymavlink, JSBSim and rich stay in their modules), and no
vehicle constant is written in the ground station's code."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    proc = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "BROKEN" not in proc.stdout and "Contracts: " in proc.stdout and " 0 broken" in proc.stdout


def test_the_contracts_key_lists_are_the_three_schemas():
    """contract/schema.py names each kind of file's top-level keys (for "this key belongs in a
    world file" messages); they must be exactly the keys each loader accepts."""
    from contract.schema import MISSION_KEYS, VEHICLE_KEYS, WORLD_KEYS
    from gcs.mission.missionfile import SCHEMA as MISSION
    from gcs.mission.vehiclefile import SCHEMA as VEHICLE
    from sitl.app.worldfile import SCHEMA as WORLD
    assert (MISSION_KEYS, VEHICLE_KEYS, WORLD_KEYS) == (set(MISSION), set(VEHICLE), set(WORLD))


def test_no_vehicle_constant_in_ground_station_code():
    """The Eolo Pro's numbers live in vehicles/eolo-pro.yaml (and, as the SITL's truth, in
    sitl/physics/airframe.py); the ground station's code must not repeat them."""
    constants = {"2600": "governed rpm", "0.16": "skid depth", "35.06": "thrust per collective",
                 "8.9": "attitude gain", "0.012": "drag k_du", "0.036": "drag k_dv", "0.78": "heave damping"}
    pattern = re.compile(r"(?<![\w.])(" + "|".join(re.escape(k) for k in constants) + r")(?![\w.])")
    found = []
    for path in sorted((ROOT / "gcs").rglob("*.py")) + sorted((ROOT / "contract").rglob("*.py")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            for m in pattern.finditer(code):
                found.append(f"{path.relative_to(ROOT)}:{n}: {m.group(1)} ({constants[m.group(1)]})")
    assert not found, "\n".join(found)
    vehicle = (ROOT / "vehicles" / "eolo-pro.yaml").read_text()
    assert all(k in vehicle for k in constants)
