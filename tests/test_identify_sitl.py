"""``gcs identify`` on SITL flights of missions/identify.yaml in three randomised lab worlds:
each constant that maps one to one onto the SITL's rotor model within 10 % of the drawn truth.

The truth of each constant, from the drawn airframe (sitl/physics/airframe.py, docs/model.md):
k_coll = T_max (theta_max - theta_min) / theta_max and delta_0 = -theta_min / (theta_max -
theta_min) (the rotor's thrust is exactly of the paper's form); k_zdot = m Z_w plus the best
linear fit of the fuselage's vertical flat-plate drag 1/2 rho C_D S_z |w| w over the vertical
speeds flown (the SITL's vertical damping is not purely linear); k_du, k_dv = 1/2 rho C_D S
(the fuselage's flat-plate drag is the paper's quadratic form). The mass is given as weighed
(``--mass-kg``, the drawn mass): it is not identifiable (docs/control.md). The drags within
three standard errors too: the errors the sidecar states for them are honest."""
from __future__ import annotations

import fcntl
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sitl.app.worldfile import load_world

pytestmark = pytest.mark.integration

RHO = 1.225
SEEDS = (11, 12, 13)
TOL = 0.10


def truth(seed: int, vz_m_s: np.ndarray) -> dict:
    a = load_world("worlds/lab.yaml", seed).airframe
    lo, hi = a.blade_pitch_min_rad, a.blade_pitch_max_rad
    cz = 0.5 * RHO * a.drag_area_frd_m2[2]
    w = vz_m_s[np.isfinite(vz_m_s)]
    return {"collective.thrust_per_unit_n": a.thrust_max_n * (hi - lo) / hi,
            "collective.zero_thrust": -lo / (hi - lo),
            "drag.heave_damping_n_s_m": a.mass_kg * a.heave_damping_per_s + cz * np.sum(np.abs(w) ** 3) / np.sum(w ** 2),
            "drag.u_n_s2_m2": 0.5 * RHO * a.drag_area_frd_m2[0],
            "drag.v_n_s2_m2": 0.5 * RHO * a.drag_area_frd_m2[1]}


def _fly_and_fit(d: Path, seed: int) -> dict:
    log = d / "log"
    r = subprocess.run([sys.executable, "-m", "gcs", "run", "--mission", "missions/identify.yaml", "--lockstep",
                        "--world", "worlds/lab.yaml", "--seed", str(seed), "--log-dir", str(log), "--quiet",
                        "--max-sim-time", "120"], capture_output=True, text=True, timeout=600)
    summary = json.loads((log / "summary.json").read_text())
    assert summary["outcome"] == "landed", (r.stdout, r.stderr)
    assert not summary["corridor"]["violated"]
    mass = summary["sitl_truth"]["drawn"]["airframe.mass_kg"]
    r = subprocess.run([sys.executable, "-m", "gcs", "identify", str(log), "--out", str(d / "v.yaml"),
                        "--mass-kg", repr(mass)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    side = json.loads((d / "v.identify.json").read_text())
    from gcs.app.identify import read_ticks, record, with_steps
    from gcs.estimation.identify import smooth
    rec = record([with_steps(read_ticks(log))])
    sm = smooth(rec)
    slow = np.hypot(sm.vel[:, 0], sm.vel[:, 1]) < 0.5
    return {"side": side, "truth": {k: float(v) for k, v in truth(seed, np.where(sm.valid & slow, sm.vel[:, 2],
                                                                                   np.nan)).items()},
            "vehicle": str(d / "v.yaml")}


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    """The three identification flights and their fits, flown once per test run: the xdist
    workers share them through a directory of the run and a lock (whichever comes first flies;
    the other reads), so the suite pays for three flights, not six."""
    root = tmp_path_factory.getbasetemp()
    root = root.parent if os.environ.get("PYTEST_XDIST_WORKER") else root
    shared = root / "identify-flights"
    shared.mkdir(exist_ok=True)
    with open(shared / "lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            done = shared / "fits.json"
            if not done.exists():
                data = {str(seed): _fly_and_fit(shared / f"ident{seed}", seed) for seed in SEEDS}
                done.write_text(json.dumps(data))
            data = json.loads(done.read_text())
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return {int(seed): (v["side"], v["truth"], Path(v["vehicle"])) for seed, v in data.items()}


@pytest.mark.parametrize("key", ["collective.thrust_per_unit_n", "collective.zero_thrust",
                                 "drag.heave_damping_n_s_m",
                                 "drag.u_n_s2_m2", "drag.v_n_s2_m2"])
def test_each_fitted_constant_is_within_10_percent_of_the_drawn_truth(fits, key):
    rows = []
    for seed, (side, tr, _) in fits.items():
        f = side["fitted"][key]
        rows.append((seed, f["value"], f["se"], tr[key], f["value"] / tr[key] - 1.0))
    print(key, [(s, round(v, 5), round(se, 5), round(t, 5), f"{e:+.1%}") for s, v, se, t, e in rows])
    assert all(abs(e) <= TOL for *_, e in rows), rows
    if key.startswith("drag.u") or key.startswith("drag.v"):
        # the drags' standard errors are honest: the truth within three of them (the collective
        # map's are not: its 2.5 % comes from modelling the servo as a delay, docs/control.md)
        assert all(abs(v - t) <= 3 * se for _, v, se, t, _ in rows), rows


def test_the_attitude_response_is_kept_when_the_model_cannot_follow_the_doublets(fits):
    """The planner's pitch model on the EXCITE phase's doublets: its fit is not good enough to
    write (docs/control.md, Identification), and gcs identify says so rather than writing it."""
    from gcs.app.identify import ATTITUDE_RMS_MAX_DEG
    for side, _, path in fits.values():
        att = side["attitude"]
        print(att["rms_deg"], att["fit"])
        assert not att["written"] and (att["at_bound"] or att["rms_deg"] > ATTITUDE_RMS_MAX_DEG)
        assert "attitude_response.gain_per_s" not in side["fitted"]
        assert any(s.startswith("attitude_response (") for s in side["not_identified"])


def test_the_written_vehicle_file_loads_and_keeps_the_base_keys(fits):
    from gcs.mission.vehiclefile import load_vehicle
    side, _, path = next(iter(fits.values()))
    v, base = load_vehicle(path), load_vehicle("vehicles/eolo-pro.yaml")
    assert v.thrust_per_collective_n == pytest.approx(side["fitted"]["collective.thrust_per_unit_n"]["value"], rel=1e-3)
    assert (v.skid_depth_m, v.governed_rpm, v.autopilot_params) == (base.skid_depth_m, base.governed_rpm,
                                                                     base.autopilot_params)
    assert v.mass_kg == pytest.approx(side["mass_kg"]["value"], rel=1e-3)
    assert "identified" in path.read_text()
