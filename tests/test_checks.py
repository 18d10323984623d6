"""gcs/mission/checks.py: the start, the approach and the measured pad against the corridor.

The approach check looks at two points only (the corridor is convex); the oracle here walks the
whole path the sequencer flies (hover point -> onto the approach line -> down the glide line to
the touchdown point) in small steps and asks the corridor itself (``Corridor.margin_m``, plus
the floor) at each.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.approach import glide_angle_rad, glide_z
from gcs.control.corridor import Corridor
from gcs.estimation.pad_frame import touchdown_point
from gcs.mission.checks import (START_FLOOR_TOL_M, approach_problem, measured_pad_problem, outside_reason,
                                start_problem)
from gcs.mission.missionfile import load_mission

from conftest import MISSIONS

C = Corridor(-0.5, 5.5, 0.5, 1.5, 3.0)          # the shipped slope missions' corridor
SKID_M = 0.16


class _Skid:
    skid_depth_m = SKID_M


def _inside(p) -> bool:
    return C.margin_m(np.asarray(p)) >= -1e-9 and float(p[2]) <= 1e-9


def _flown_path(hover, center, pitch, glide):
    """Points along the approach as the sequencer flies it, endpoints included."""
    p_td, _ = touchdown_point(np.asarray(center), pitch, _Skid())
    gamma = glide_angle_rad(pitch, glide)
    join = np.array([hover[0], center[1], glide_z(hover[0], p_td, gamma)])
    s = np.linspace(0.0, 1.0, 201)[:, None]
    return p_td, np.vstack([np.asarray(hover) + s * (join - hover), join + s * (p_td - join)])


coord = st.floats(-1.0, 6.0)
@settings(max_examples=400)
@given(hx=st.floats(-0.5, 5.5), hy=st.floats(-0.6, 0.6), hz=st.floats(-3.2, -0.3),
       cx=coord, cy=st.floats(-1.6, 1.6), cz=st.floats(-3.2, 0.0), pitch_deg=st.floats(0.0, 90.0),
       glide_deg=st.one_of(st.none(), st.floats(0.0, 80.0)))
def test_approach_check_agrees_with_walking_the_path(hx, hy, hz, cx, cy, cz, pitch_deg, glide_deg):
    hover, center = np.array([hx, hy, hz]), np.array([cx, cy, cz])
    if not _inside(hover):
        return                                      # the hover point has its own check
    pitch, glide = math.radians(pitch_deg), None if glide_deg is None else math.radians(glide_deg)
    p_td, path = _flown_path(hover, center, pitch, glide)
    flyable = _inside(center) and p_td[0] > hx and all(_inside(p) for p in path)
    problem = approach_problem(C, hover, center, pitch, SKID_M, glide)
    assert (problem is None) == flyable, (problem, p_td)
    if problem is not None:
        assert problem.key in ("pad.center_ned_m", "approach.glide_deg") and problem.reason


def test_every_shipped_landing_is_flyable_and_its_start_on_the_floor():
    for path in sorted(MISSIONS.glob("*.yaml")):
        m = load_mission(path)
        c = m.section("corridor")
        corr = Corridor(c["x_min_m"], c["x_max_m"], c["half_width_start_m"], c["half_width_end_m"], c["ceiling_m"])
        f = m.frame                  # the checks ask in the approach frame
        assert start_problem(corr, f.vec_in(m.data["start_ned_m"])) is None
        if m.has_pad:
            pad, glide = m.section("pad"), m.get("approach", "glide_deg")
            assert approach_problem(corr, f.vec_in(m.get("hover", "position_ned_m")), f.vec_in(pad["center_ned_m"]),
                                    math.radians(pad["pitch_deg"]), m.vehicle.skid_depth_m,
                                    None if glide is None else math.radians(glide)) is None, path.name


@pytest.mark.parametrize("z, ok", [(0.0, True), (-START_FLOOR_TOL_M, True), (START_FLOOR_TOL_M, True),
                                   (-START_FLOOR_TOL_M - 0.01, False), (START_FLOOR_TOL_M + 0.01, False),
                                   (-1.0, False)])
def test_start_must_be_on_the_floor(z, ok):
    p = start_problem(C, (0.0, 0.0, z))
    assert (p is None) == ok
    if not ok:
        assert p.key == "start_ned_m" and ("above the floor" in p.reason) == (z < 0)


@pytest.mark.parametrize("start, ok", [((-0.5, 0.5, 0.0), True), ((-0.51, 0.0, 0.0), False),
                                       ((-0.5, 0.51, 0.0), False), ((5.5, -1.5, 0.0), True),
                                       ((5.51, 0.0, 0.0), False)])
def test_start_must_be_inside_the_corridor(start, ok):
    assert (start_problem(C, start) is None) == ok


def test_outside_reason_says_which_wall():
    assert outside_reason(C, (2.0, 0.0, -1.0)) is None
    assert "outside the corridor [-0.5, 5.5]" in outside_reason(C, (6.0, 0.0, -1.0))
    assert "half width" in outside_reason(C, (2.0, 1.0, -1.0))
    assert "altitude 3.5 m" in outside_reason(C, (2.0, 0.0, -3.5))
    assert "altitude -0.1 m" in outside_reason(C, (2.0, 0.0, 0.1))


# ---------------------------------------------------------------- the measured pad, before the approach
SURVEY = np.array([4.5, 0.0, -1.2])
PITCH = math.radians(60.0)
HOVER = np.array([2.0, 0.0, -2.64])


def _measured(center, pitch=PITCH, tol_m=0.3, tol_deg=5.0):
    return measured_pad_problem(center, pitch, survey_center_ned_m=SURVEY, survey_pitch_rad=PITCH,
                                tolerance_m=tol_m, tolerance_rad=math.radians(tol_deg), corridor=C,
                                hover_ned_m=HOVER, skid_depth_m=SKID_M)


def test_the_surveyed_pad_and_lab_errors_are_accepted():
    assert _measured(SURVEY) is None
    assert _measured(SURVEY + [0.005, -0.005, 0.005], PITCH + math.radians(1.0)) is None   # the stress set's


@pytest.mark.parametrize("offset, words", [
    ((2.0, 0.0, 0.0), "2.00 m from its survey (ahead +2.00"),         # issue 11: 2 m farther north
    ((0.0, 1.0, 0.0), "1.00 m from its survey (ahead +0.00, right +1.00"),   # 1 m sideways
    ((-2.0, 0.0, 0.0), "2.00 m from its survey"),
    ((0.0, 0.0, 0.31), "0.31 m from its survey"),
])
def test_a_pad_away_from_its_survey_is_refused(offset, words):
    why = _measured(SURVEY + np.array(offset))
    assert why is not None and words in why and "tolerance 0.3 m" in why


def test_a_pad_pitched_away_from_its_survey_is_refused():
    why = _measured(SURVEY, PITCH + math.radians(6.0))
    assert why is not None and "+6.0 deg from its survey" in why
    assert _measured(SURVEY, PITCH - math.radians(4.9)) is None


@pytest.mark.parametrize("offset, words", [
    ((1.1, 0.0, 0.0), "x = 5.6 m is outside the corridor"),                   # past the corridor's end
    ((0.0, 1.0, 0.0), "leaves the corridor above the hover point: y = 1 m"),  # the approach line at y = 1 m
])
def test_within_tolerance_but_unreachable_is_refused(offset, words):
    """A generous tolerance does not let a pad through that the approach cannot reach."""
    why = _measured(SURVEY + np.array(offset), tol_m=3.0)
    assert why is not None and why.startswith("the measured pad: ") and words in why
