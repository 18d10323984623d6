"""The Velcro verdict on the first contact (sitl/physics/world.py ``World._pad_contact_logic``).

A touch begins at its first contact, its bond is decided once from the first contact's state
and the skids' seating within the engagement window, and losing contact without a bond is a
bounce. Checked against the paper's piloted experiments: a helicopter held level and dropped
onto a 25 deg pad by lowering the collective bonded "successfully and systematically"."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.physics.airframe import HeliParams
from sitl.physics.fdm import FT_M, Fdm
from sitl.physics.pad import BondLimits, PadGeometry
from sitl.physics.rotor import RotorControls, RotorState
from sitl.physics.servo import Swashplate
from sitl.physics.world import Verdict, World

P = HeliParams()
ZERO_THRUST = P.collective_for_thrust(0.0)     # collective "brought down": no thrust


def level_above(pad: PadGeometry, drop_m: float, pitch_rad: float = 0.0, vel_down_m_s: float = 0.0,
                q_rad_s: float = 0.0) -> World:
    """A world with the vehicle above the pad's centre, heading north (up the slope), pitched
    ``pitch_rad``, its lowest skid end ``drop_m`` above the plate (vertically), rotor at speed."""
    return place(World(P, pad), drop_m, pitch_rad, vel_down_m_s, q_rad_s)


def place(w: World, drop_m: float, pitch_rad: float = 0.0, vel_down_m_s: float = 0.0,
          q_rad_s: float = 0.0) -> World:
    """Put the vehicle of ``w`` back in the air above its pad (the world's history kept)."""
    pad = w.pad
    pts = P.structure_points_frd_m()
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    dcm = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    n = pad.normal_ned
    # height above the plate along the vertical of each skid end, with the CG at the centre
    heights = [float((dcm @ pts[k]) @ n) / -n[2] for k in ("SKID_LF", "SKID_LA")]
    lift = drop_m - min(heights)
    start = pad.center_ned_m + np.array([0.0, 0.0, -lift])
    w.fdm = Fdm(start_ned_m=start)
    f = w.fdm._f
    f["ic/theta-rad"] = pitch_rad
    f["ic/w-fps"] = vel_down_m_s / FT_M * math.cos(pitch_rad)
    f["ic/u-fps"] = -vel_down_m_s / FT_M * math.sin(pitch_rad)
    f["ic/q-rad_sec"] = q_rad_s
    f.run_ic()
    w.truth = w.fdm.truth()
    w.rotor = RotorState(spool=1.0)
    w.swash = Swashplate(P, w.dt_s, ZERO_THRUST)
    w.verdict = Verdict.FLYING
    w._on_ground = False
    return w


def fly(w: World, seconds: float, collective: float = ZERO_THRUST, until=None) -> None:
    for _ in range(int(round(seconds / w.dt_s))):
        w.step(RotorControls(collective, 0.0, 0.0, 0.0), True)
        if until is not None and until(w):
            return


PAD25 = PadGeometry(np.array([3.0, 0.0, -1.5]), math.radians(25.0))


@pytest.mark.parametrize("drop_m", [0.02, 0.04, 0.06])
def test_a_level_drop_onto_a_25_degree_pad_bonds_on_its_first_touch(drop_m):
    """The paper's piloted drops: level, collective down, a few cm above a 25 deg pad."""
    w = level_above(PAD25, drop_m)
    fly(w, 1.0)
    kinds = [e.kind for e in w.events]
    assert w.verdict is Verdict.BONDED, [e.text for e in w.events]
    assert kinds.count("pad_contact") == 1 and w.bounces == 0 and "no_bond" not in kinds
    fc = w.first_contact
    assert fc.alignment_rad == pytest.approx(math.radians(25.0), abs=math.radians(1.0))   # level at first contact
    assert fc.normal_speed_m_s == pytest.approx(math.sqrt(2 * 9.80665 * drop_m) * math.cos(PAD25.pitch_rad), rel=0.1)
    assert w.bonded_at_s - w.events[kinds.index("pad_contact")].t_s <= BondLimits().engagement_window_s


def test_a_fast_contact_does_not_bond_on_its_touch():
    w = level_above(PAD25, 0.01, vel_down_m_s=2.2)            # 2.0 m/s into the plate
    fly(w, 0.5, until=lambda w: w.bounces > 0)
    fc = w.first_contact
    assert fc.normal_speed_m_s > BondLimits().normal_speed_m_s
    assert w.verdict is not Verdict.BONDED                    # the touch is over or still failed
    assert any(e.kind == "no_bond" and "normal speed" in e.text for e in w.events)


def test_a_tumbling_contact_does_not_bond_on_its_touch():
    w = level_above(PAD25, 0.001, q_rad_s=-5.0)               # pitching down at 5 rad/s
    fly(w, 0.5, until=lambda w: w.bounces > 0)
    assert w.first_contact.body_rate_rad_s > BondLimits().body_rate_rad_s
    assert w.verdict is not Verdict.BONDED
    assert any(e.kind == "no_bond" and "body rate" in e.text for e in w.events)


def test_the_decision_is_final_for_the_touch_even_when_it_later_seats():
    """A tumbling first contact that then lies flat on the plate, never losing contact, stays unbonded."""
    w = level_above(PadGeometry(np.array([3.0, 0.0, -1.5]), 0.0), 0.005, q_rad_s=3.0)
    fly(w, 1.0)
    assert w.bounces == 0 and [e.kind for e in w.events].count("pad_contact") == 1
    assert w.verdict is not Verdict.BONDED
    assert w.truth.vel_ned_m_s @ w.truth.vel_ned_m_s < 0.01     # at rest on the plate, all skids down


def test_a_bounce_is_counted_and_the_first_contact_is_what_is_reported():
    """A failed touch, a lift off the plate (a bounce), a gentle re-contact that bonds."""
    w = level_above(PAD25, 0.001, q_rad_s=-5.0)
    fly(w, 0.3, until=lambda w: any(e.kind == "no_bond" for e in w.events))
    first = w.first_contact
    assert first is not None and first.body_rate_rad_s > 2.5
    fly(w, 1.5, collective=0.75, until=lambda w: w.bounces > 0)     # climb away: contact lost
    assert w.bounces == 1
    assert [e.kind for e in w.events].count("bounce") == 1
    place(w, 0.02)                                                  # held level over the pad again
    fly(w, 1.0, until=lambda w: w.verdict is Verdict.BONDED)        # and dropped: a new touch
    assert w.first_contact is first                                 # the first touch's figures stay
    assert w.verdict is Verdict.BONDED, [e.text for e in w.events]
    td = w.touchdown                                                # the bonding touch: its first-contact
    assert td.normal_speed_m_s == pytest.approx(math.sqrt(2 * 9.80665 * 0.02) * math.cos(PAD25.pitch_rad), rel=0.15)
    assert td.alignment_rad < math.radians(2.0) and td.skids_in_contact == 4   # normal speed, then seated
    assert [e.kind for e in w.events].count("pad_contact") == 2
