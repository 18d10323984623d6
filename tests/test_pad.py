"""sitl/physics/pad.py: pad geometry, penalty contact and the Velcro bond rule."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from contract.frames import dcm_from_euler
from sitl.physics.pad import (BondLimits, ContactParams, PadGeometry, TouchdownState, alignment_rad, bond_verdict,
                      pad_contacts, seating_time_s, touchdown_state)
from sitl.physics.airframe import SKIDS, HeliParams

SKID_DEPTH_M = 0.16
POINTS = HeliParams().structure_points_frd_m()
SKID_POINTS = {k: POINTS[k] for k in SKIDS}
CENTER = np.array([4.5, 0.0, -1.2])
pitch = st.floats(0.0, math.pi / 2)


def sitting(pad: PadGeometry, lift_m: float = 0.0):
    """CG and attitude of the vehicle resting on the pad (heading north), lifted lift_m along the normal."""
    pos = pad.center_ned_m + (SKID_DEPTH_M + lift_m) * pad.normal_ned
    return pos, dcm_from_euler(0.0, pad.pitch_rad, 0.0)


def skid_heights(pad: PadGeometry, pos, dcm):
    return {k: float(pad.to_pad(pos + dcm @ r)[2]) for k, r in SKID_POINTS.items()}


# ---------------------------------------------------------------- geometry
@given(pitch)
def test_pad_frame_is_orthonormal_and_right_handed(a):
    pad = PadGeometry(CENTER, a)
    basis = np.array([pad.upslope_ned, pad.lateral_ned, pad.normal_ned])
    np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-12)
    # upslope x lateral = -normal: (up, lat, -n) is the body (forward, right, down) of a sitting vehicle
    np.testing.assert_allclose(np.cross(pad.upslope_ned, pad.lateral_ned), -pad.normal_ned, atol=1e-12)


@given(pitch)
def test_sitting_vehicle_axes_match_the_pad(a):
    pad = PadGeometry(CENTER, a)
    dcm = pad.rotation.as_matrix()
    np.testing.assert_allclose(dcm, dcm_from_euler(0.0, a, 0.0), atol=1e-12)
    np.testing.assert_allclose(dcm[:, 0], pad.upslope_ned, atol=1e-12)
    np.testing.assert_allclose(dcm[:, 2], -pad.normal_ned, atol=1e-12)
    assert alignment_rad(pad, dcm) == pytest.approx(0.0, abs=1e-7)


def test_normal_directions():
    np.testing.assert_allclose(PadGeometry(CENTER, 0.0).normal_ned, [0.0, 0.0, -1.0], atol=1e-12)    # flat: up
    np.testing.assert_allclose(PadGeometry(CENTER, math.pi / 2).normal_ned, [-1.0, 0.0, 0.0], atol=1e-12)  # wall: south
    # 60 deg: facing the approach from the south and up
    n = PadGeometry(CENTER, math.radians(60)).normal_ned
    assert n[0] < 0 and n[2] < 0


def test_to_pad_coordinates():
    pad = PadGeometry(CENTER, math.radians(30))
    p = CENTER + 0.2 * pad.upslope_ned - 0.1 * pad.lateral_ned + 0.05 * pad.normal_ned
    np.testing.assert_allclose(pad.to_pad(p), [0.2, -0.1, 0.05], atol=1e-12)


# ---------------------------------------------------------------- a vehicle sitting on the pad
@settings(max_examples=50)
@given(pitch)
def test_vehicle_sitting_on_the_pad_has_all_skids_at_zero_depth(a):
    pad = PadGeometry(CENTER, a)
    pos, dcm = sitting(pad)
    for name, h in skid_heights(pad, pos, dcm).items():
        assert abs(h) < 1e-12, name
    np.testing.assert_allclose(pad.to_pad(pos), [0.0, 0.0, SKID_DEPTH_M], atol=1e-12)
    # and nothing else of the helicopter is inside the plate
    for name, r in POINTS.items():
        assert pad.to_pad(pos + dcm @ r)[2] >= -1e-12, name


def test_vehicle_just_above_the_pad_has_no_contact():
    pad = PadGeometry(CENTER, math.radians(60))
    pos, dcm = sitting(pad, lift_m=0.001)
    f, m, contacts = pad_contacts(pad, pos, np.zeros(3), dcm, np.zeros(3), SKID_POINTS, ContactParams())
    assert contacts == []
    np.testing.assert_array_equal(f, np.zeros(3))
    np.testing.assert_array_equal(m, np.zeros(3))


@pytest.mark.parametrize("pitch_deg", [0.0, 25.0, 60.0, 75.0])
def test_penetrating_vehicle_is_pushed_out_along_the_normal(pitch_deg):
    pad = PadGeometry(CENTER, math.radians(pitch_deg))
    p = ContactParams()
    depth = 0.01
    pos, dcm = sitting(pad, lift_m=-depth)
    f_frd, m_frd, contacts = pad_contacts(pad, pos, np.zeros(3), dcm, np.zeros(3), SKID_POINTS, p)
    assert sorted(c.name for c in contacts) == sorted(SKIDS)
    for c in contacts:
        assert c.depth_m == pytest.approx(depth)
        assert c.normal_speed_m_s == pytest.approx(0.0, abs=1e-12)
    f_ned = dcm @ f_frd
    np.testing.assert_allclose(f_ned, 4 * p.stiffness_n_m * depth * pad.normal_ned, atol=1e-9)
    np.testing.assert_allclose(m_frd, np.zeros(3), atol=1e-9)       # symmetric skids: no moment


def test_contact_damping_and_friction_oppose_motion():
    pad = PadGeometry(CENTER, math.radians(60))
    p = ContactParams()
    pos, dcm = sitting(pad, lift_m=-0.01)
    v_in = -0.5 * pad.normal_ned                                     # moving into the plate
    f_static = dcm @ pad_contacts(pad, pos, np.zeros(3), dcm, np.zeros(3), SKID_POINTS, p)[0]
    f_closing = dcm @ pad_contacts(pad, pos, v_in, dcm, np.zeros(3), SKID_POINTS, p)[0]
    assert f_closing @ pad.normal_ned == pytest.approx(f_static @ pad.normal_ned + 4 * p.damping_n_s_m * 0.5)
    v_slide = 0.4 * pad.upslope_ned
    f_slide = dcm @ pad_contacts(pad, pos, v_slide, dcm, np.zeros(3), SKID_POINTS, p)[0]
    assert f_slide @ pad.upslope_ned < 0.0                            # friction against the slide
    assert abs(f_slide @ pad.upslope_ned) <= p.static_friction * (f_slide @ pad.normal_ned) + 1e-9
    fast = dcm @ pad_contacts(pad, pos, 10 * v_slide, dcm, np.zeros(3), SKID_POINTS, p)[0]
    assert abs(fast @ pad.upslope_ned) == pytest.approx(p.dynamic_friction * (fast @ pad.normal_ned))  # sliding


def test_points_outside_the_plate_or_too_deep_do_not_touch():
    pad = PadGeometry(CENTER, math.radians(60), size_m=1.2)
    pos, dcm = sitting(pad, lift_m=-0.01)
    off = pos + 1.0 * pad.upslope_ned                                  # slid off the top edge
    assert pad_contacts(pad, off, np.zeros(3), dcm, np.zeros(3), SKID_POINTS, ContactParams())[2] == []
    deep, _ = sitting(pad, lift_m=-0.2)                                # behind the plate: not in contact
    assert pad_contacts(pad, deep, np.zeros(3), dcm, np.zeros(3), SKID_POINTS, ContactParams())[2] == []


# ---------------------------------------------------------------- bond rule
GENTLE = TouchdownState(normal_speed_m_s=0.8, tangential_speed_m_s=0.3, body_rate_rad_s=0.5,
                        alignment_rad=math.radians(3.0), skids_in_contact=4)


def test_gentle_aligned_touchdown_bonds():
    assert bond_verdict(GENTLE, BondLimits()) == []


@pytest.mark.parametrize("field, value, word", [
    ("normal_speed_m_s", 1.6, "normal speed"),
    ("tangential_speed_m_s", 1.1, "tangential speed"),
    ("body_rate_rad_s", 2.6, "body rate"),
    ("alignment_rad", math.radians(31.0), "alignment"),
])
def test_each_violated_limit_is_named(field, value, word):
    from dataclasses import replace
    why = bond_verdict(replace(GENTLE, **{field: value}), BondLimits())
    assert len(why) == 1 and why[0].startswith(word)


def test_all_violations_are_listed():
    bad = TouchdownState(3.0, 2.0, 5.0, math.radians(40.0), 0)
    why = bond_verdict(bad, BondLimits(), seated=False)
    assert [w.split(" ")[0] for w in why] == ["skids", "normal", "tangential", "body", "alignment"]


def test_engagement_window_is_the_seating_time_from_the_alignment_limit():
    """docs/model.md: a vehicle on its leading skid ends pivots onto the plate under its weight
    in t = sqrt(2 theta (I_yy + m r^2) / (m g l)); from 30 deg that is the window."""
    lim = BondLimits()
    p = HeliParams()
    assert lim.engagement_window_s == pytest.approx(seating_time_s(p, lim.alignment_rad), abs=0.005)
    assert seating_time_s(p, math.radians(25.0)) < lim.engagement_window_s      # the paper's level drops fit
    # the closed form against a direct integration of the pivot (small steps, constant lever)
    i_p = p.inertia_kg_m2[1] + p.mass_kg * (p.skid_half_length_m ** 2 + p.skid_depth_m ** 2)
    th, om, t, dt = 0.0, 0.0, 0.0, 1e-5
    while th < math.radians(25.0):
        om += p.mass_kg * 9.80665 * p.skid_half_length_m / i_p * dt
        th += om * dt
        t += dt
    assert t == pytest.approx(seating_time_s(p, math.radians(25.0)), rel=1e-3)


def test_pad_and_floor_share_one_set_of_contact_constants():
    p = HeliParams()
    c = ContactParams.from_airframe(p)
    assert (c.stiffness_n_m, c.damping_n_s_m, c.static_friction, c.dynamic_friction) == (
        p.contact_spring_n_m, p.contact_damping_n_s_m, p.static_friction, p.dynamic_friction)
    assert ContactParams() == c                               # the defaults are the airframe's


def test_limits_are_inclusive():
    lim = BondLimits()
    at = TouchdownState(lim.normal_speed_m_s, lim.tangential_speed_m_s, lim.body_rate_rad_s, lim.alignment_rad,
                        lim.skids_in_contact)
    assert bond_verdict(at, lim) == []


def test_touchdown_state_of_an_aligned_descent_onto_the_pad():
    pad = PadGeometry(CENTER, math.radians(60))
    pos, dcm = sitting(pad, lift_m=-0.005)
    vel = -0.8 * pad.normal_ned + 0.2 * pad.lateral_ned
    omega = np.array([0.0, 0.3, 0.0])
    _, _, contacts = pad_contacts(pad, pos, vel, dcm, omega, POINTS, ContactParams())
    td = touchdown_state(pad, pos, vel, dcm, omega, contacts, SKIDS)
    assert td.normal_speed_m_s == pytest.approx(0.8)
    assert td.tangential_speed_m_s == pytest.approx(0.2)
    assert td.body_rate_rad_s == pytest.approx(0.3)
    assert td.alignment_rad == pytest.approx(0.0, abs=1e-7)
    assert td.skids_in_contact == 4
    np.testing.assert_allclose(td.pos_pad_m, [0.0, 0.0, SKID_DEPTH_M - 0.005], atol=1e-12)
    assert bond_verdict(td, BondLimits()) == []


def test_touchdown_nose_level_on_a_60_degree_pad_is_beyond_the_seating_limit():
    pad = PadGeometry(CENTER, math.radians(60))
    dcm = dcm_from_euler(0.0, 0.0, 0.0)
    pos = pad.center_ned_m + 0.3 * pad.normal_ned
    td = touchdown_state(pad, pos, -0.8 * pad.normal_ned, dcm, np.zeros(3), [], SKIDS)
    assert td.alignment_rad == pytest.approx(math.radians(60))
    assert any(w.startswith("alignment") for w in bond_verdict(td, BondLimits()))
