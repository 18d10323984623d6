"""A pad facing any way (issue 11): the SITL's pad has a heading, the mission gives one, and the
ground station flies in the approach frame (gcs/estimation/approach_frame.py), turning only
at its edges. The flight itself is tests/test_integration.py's slope60_yaw135."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_euler, q_wxyz_from_rotation, rotation_from_q_wxyz
from gcs.app.config import build_config
from gcs.estimation.approach_frame import ApproachFrame
from gcs.estimation.estimator import PoseSample, estimate_step, pad_step
from gcs.mission.checks import measured_pad_problem
from gcs.mission.missionfile import MissionError, load_mission
from sitl.physics.airframe import HeliParams
from sitl.physics.pad import ContactParams, PadGeometry, pad_contacts

from conftest import MISSIONS

heading = st.floats(-math.pi, math.pi)
pitch = st.floats(0.0, math.pi / 2)
POINTS = HeliParams().structure_points_frd_m()


# ---------------------------------------------------------------- the SITL's pad
@settings(max_examples=50, deadline=None)
@given(pitch, heading)
def test_a_turned_pad_is_the_pad_turned(a, psi):
    """Its axes are a sitting vehicle's (forward up the slope, right along the plate, down into
    it) and equal the unturned pad's turned by the heading about down."""
    pad, flat = PadGeometry(np.zeros(3), a, 1.2, psi), PadGeometry(np.zeros(3), a)
    dcm = pad.rotation.as_matrix()
    np.testing.assert_allclose(dcm[:, 0], pad.upslope_ned, atol=1e-12)
    np.testing.assert_allclose(dcm[:, 1], pad.lateral_ned, atol=1e-12)
    np.testing.assert_allclose(dcm[:, 2], -pad.normal_ned, atol=1e-12)
    turn = Rotation.from_euler("z", psi)
    for v, w in ((pad.normal_ned, flat.normal_ned), (pad.upslope_ned, flat.upslope_ned),
                 (pad.lateral_ned, flat.lateral_ned)):
        np.testing.assert_allclose(v, turn.apply(w), atol=1e-12)
    np.testing.assert_allclose(rotation_from_q_wxyz(pad.q_wxyz).as_matrix(), dcm, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(heading, st.floats(-0.05, 0.02), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_contact_on_a_turned_pad_is_the_same_contact(psi, lift, up, lat):
    """The same touch, the world turned about the pad's centre by the heading: the same body
    forces and moments, the same contacts (the penalty contact uses the pad's own axes)."""
    a, c = math.radians(60.0), np.array([4.5, 0.0, -1.2])
    flat, pad = PadGeometry(c, a), PadGeometry(c, a, 1.2, psi)
    turn = Rotation.from_euler("z", psi)
    pos = c + (0.16 + lift) * flat.normal_ned + up * flat.upslope_ned + lat * flat.lateral_ned
    att = Rotation.from_euler("ZYX", [0.1, a + 0.05, 0.02])
    vel, omega = np.array([1.0, 0.1, -0.5]), np.array([0.1, 0.5, 0.0])
    f0, m0, k0 = pad_contacts(flat, pos, vel, att.as_matrix(), omega, POINTS, ContactParams())
    f1, m1, k1 = pad_contacts(pad, c + turn.apply(pos - c), turn.apply(vel), (turn * att).as_matrix(), omega,
                              POINTS, ContactParams())
    np.testing.assert_allclose(f1, f0, atol=1e-9)
    np.testing.assert_allclose(m1, m0, atol=1e-9)
    assert [k.name for k in k1] == [k.name for k in k0]
    if lift < -0.03:                       # pressed into the plate: the comparison is of a real touch
        assert k0 and np.linalg.norm(f0) > 1.0


# ---------------------------------------------------------------- the approach frame
@settings(max_examples=50, deadline=None)
@given(heading, st.lists(st.floats(-10, 10), min_size=3, max_size=3),
       st.floats(-1.0, 1.0), st.floats(-1.4, 1.4), heading)
def test_the_approach_frame_turns_in_and_back(psi, v, roll, pitch_, yaw):
    f = ApproachFrame(psi)
    v = np.array(v)
    np.testing.assert_allclose(f.vec_out(f.vec_in(v)), v, atol=1e-12)
    np.testing.assert_allclose(f.vec_in(v), Rotation.from_euler("z", psi).inv().apply(v), atol=1e-12)
    q = q_wxyz_from_euler(roll, pitch_, yaw)
    r_in = rotation_from_q_wxyz(f.q_in(q))
    np.testing.assert_allclose(r_in.as_matrix(), (Rotation.from_euler("z", -psi) * rotation_from_q_wxyz(q)).as_matrix(),
                               atol=1e-12)
    np.testing.assert_allclose(rotation_from_q_wxyz(f.q_out(f.q_in(q))).as_matrix(),
                               rotation_from_q_wxyz(q).as_matrix(), atol=1e-12)
    assert f.yaw_out(f.yaw_in(yaw)) == pytest.approx(math.remainder(yaw, 2 * math.pi), abs=1e-9) or \
        abs(abs(f.yaw_out(f.yaw_in(yaw))) - math.pi) < 1e-9


def test_the_forwarded_estimate_is_the_lab_ned_estimate():
    """What the autopilot's estimator receives is the lab's NED state, whatever frame the ground
    station flies in: an estimate built in the approach frame and turned back equals the one
    built from the lab poses (position, velocity, attitude)."""
    f = ApproachFrame(math.radians(135.0))
    ned = app = None
    for k in range(20):
        t = 0.01 * k
        s = PoseSample("heli", t, np.array([1.0 + 2.0 * t, -0.5 + t, -1.0 - 0.3 * t]),
                       q_wxyz_from_euler(0.05, 0.2 + 0.5 * t, 0.3 + t), t)
        ned, app = estimate_step(ned, s), estimate_step(app, f.sample_in(s))
    out = f.estimate_out(app)
    np.testing.assert_allclose(out.pos_ned_m, ned.pos_ned_m, atol=1e-12)
    np.testing.assert_allclose(out.vel_ned_m_s, ned.vel_ned_m_s, atol=1e-9)
    np.testing.assert_allclose(out.euler, ned.euler, atol=1e-9)
    np.testing.assert_allclose(out.rot.as_matrix(), ned.rot.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(out.dcm, ned.dcm, atol=1e-12)
    np.testing.assert_allclose(app.omega_frd_rad_s, ned.omega_frd_rad_s, atol=1e-9)   # body rates: no frame


def test_garbage_poses_pass_the_frame_unturned_to_be_refused():
    f = ApproachFrame(1.0)
    bad = PoseSample("heli", 0.0, np.array([math.nan, 0.0, 0.0]), np.array([1.0, 0.0, 0.0, 0.0]))
    assert np.isnan(f.sample_in(bad).pos_ned_m[0])
    odd = PoseSample("heli", 0.0, "not a vector", np.array([1.0, 0.0, 0.0, 0.0]))
    assert f.sample_in(odd) is odd and estimate_step(None, odd) is None


@pytest.mark.parametrize("pitch_deg", [5.0, 30.0, 60.0, 75.0, 89.9, 90.0])
@pytest.mark.parametrize("yaw_deg", [-170.0, -45.0, 0.0, 135.0, 180.0])
def test_the_measured_pad_heading_holds_from_flat_to_vertical(pitch_deg, yaw_deg):
    """Not the Euler yaw (undefined for a wall): the heading is right up to 90 deg of pitch."""
    pad = None
    for k in range(5):
        pad = pad_step(pad, PoseSample("pad", 0.01 * k, np.zeros(3),
                                       q_wxyz_from_euler(0.0, math.radians(pitch_deg), math.radians(yaw_deg))))
    assert math.remainder(pad.heading_rad - math.radians(yaw_deg), 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    assert pad.pitch_rad == pytest.approx(math.radians(pitch_deg), abs=1e-6)


# ---------------------------------------------------------------- the mission
def test_the_turned_mission_is_slope60_in_its_approach_frame():
    """slope60_yaw135's configuration, in its approach frame, is slope60's."""
    a, b = build_config(load_mission(MISSIONS / "slope60.yaml")), build_config(load_mission(MISSIONS / "slope60_yaw135.yaml"))
    assert b.frame.yaw_rad == pytest.approx(math.radians(135.0)) and a.frame.identity
    for key in ("hover_pos_ned_m", "recover_pos_ned_m", "pad_nominal_center_ned_m"):
        np.testing.assert_allclose(getattr(b.seq, key), getattr(a.seq, key), atol=1e-3, err_msg=key)
    assert b.seq.hover_yaw_rad == pytest.approx(0.0, abs=1e-12)       # the hover faces the pad
    assert b.seq.corridor == a.seq.corridor and b.seq.pad_nominal_pitch_rad == a.seq.pad_nominal_pitch_rad


def _turned(tmp_path, **change):
    d = yaml.safe_load((MISSIONS / "slope60_yaw135.yaml").read_text())
    d["vehicle"] = str(MISSIONS.parent / "vehicles" / "eolo-pro.yaml")
    for key, value in change.items():
        section, k = key.split("__")
        d[section][k] = value
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_a_hover_heading_away_from_the_pad_is_refused(tmp_path):
    with pytest.raises(MissionError) as e:
        load_mission(_turned(tmp_path, hover__yaw_deg=0.0))
    assert e.value.key == "hover.yaw_deg" and "-135.0 deg from pad.yaw_deg" in str(e.value)
    assert load_mission(_turned(tmp_path, hover__yaw_deg=137.0)).hover_yaw_rad == pytest.approx(math.radians(137.0))


def test_the_corridor_is_along_the_approach(tmp_path):
    """The same lab positions with the pad heading left at 0: the pad lies outside a corridor that
    runs north; with its heading the mission loads."""
    with pytest.raises(MissionError) as e:
        load_mission(_turned(tmp_path, pad__yaw_deg=0.0, hover__yaw_deg=0.0))
    assert e.value.key in ("start_ned_m", "hover.position_ned_m", "pad.center_ned_m") and "corridor" in str(e.value)


def test_a_pad_turned_from_its_survey_is_refused():
    """Before the approach, in the approach frame (the survey's heading is 0 there)."""
    kw = dict(survey_center_ned_m=np.array([4.5, 0.0, -1.2]), survey_pitch_rad=math.radians(60.0), tolerance_m=0.3,
              tolerance_rad=math.radians(5.0), corridor=build_config(load_mission(MISSIONS / "slope60.yaml")).seq.corridor,
              hover_ned_m=np.array([2.0, 0.0, -2.64]), skid_depth_m=0.16)
    ok = measured_pad_problem(np.array([4.5, 0.0, -1.2]), math.radians(60.0), measured_heading_rad=math.radians(4.0), **kw)
    turned = measured_pad_problem(np.array([4.5, 0.0, -1.2]), math.radians(60.0), measured_heading_rad=math.radians(-8.0),
                                  **kw)
    assert ok is None and "heading is -8.0 deg from its survey" in turned


def test_the_sitl_is_handed_the_pad_heading():
    import argparse
    from gcs.app.cli import _world_args
    args = _world_args(argparse.Namespace(world=None), load_mission(MISSIONS / "slope60_yaw135.yaml"))
    pad = next(a for a in args if a.startswith("--pad="))
    assert pad.split("=")[1].split(",")[-1] == "135.0"
    start = next(a for a in args if a.startswith("--start="))
    assert float(start.split(",")[-1]) == pytest.approx(135.0)          # it starts facing the approach
    from sitl.app.main import _pad_arg
    g = _pad_arg(pad.split("=")[1])
    assert g.yaw_rad == pytest.approx(math.radians(135.0)) and g.size_m == 1.2
    with pytest.raises(argparse.ArgumentTypeError):
        _pad_arg("0,0,-1,60,1.2,200")
    assert q_wxyz_from_rotation(g.rotation) == pytest.approx(g.q_wxyz, abs=1e-12)


def test_the_figures_name_the_logs_frame(tmp_path):
    """gcs plot labels a turned flight's axes along and across its approach, read from the
    summary's approach_heading_deg; the lab's north and east otherwise (and for older logs)."""
    import json
    from gcs.view.plot import load_meta
    (tmp_path / "summary.json").write_text(json.dumps({"mission": "m", "outcome": "bonded",
                                                       "approach_heading_deg": 135.0}))
    assert load_meta(tmp_path).axes == ("approach", "right of approach")
    (tmp_path / "summary.json").write_text(json.dumps({"mission": "m", "outcome": "bonded"}))
    assert load_meta(tmp_path).axes == ("north", "east")
