"""Physical sanity of the SITL vehicle: JSBSim really integrating the Eolo Pro model."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from sitl.physics.fdm import CONTACT_NAMES, Fdm
from sitl.physics.pad import PadGeometry
from sitl.physics.rotor import RotorControls, RotorState
from sitl.physics.servo import Swashplate
from sitl.physics.airframe import HeliParams
from sitl.physics.world import Verdict, World

XML = "sitl/physics/aircraft/eolo/eolo.xml"


def test_jsbsim_file_agrees_with_the_python_constants():
    p = HeliParams()
    root = ET.parse(XML).getroot()
    mb = root.find("mass_balance")
    assert float(mb.find("emptywt").text) == pytest.approx(p.mass_kg)
    for axis, value in zip(("ixx", "iyy", "izz"), p.inertia_kg_m2):
        assert float(mb.find(axis).text) == pytest.approx(value)
    pts = p.structure_points_frd_m()
    for c in root.find("ground_reactions"):
        loc = c.find("location")
        x, y, z = (float(loc.find(k).text) for k in ("x", "y", "z"))
        # structural frame (x aft, y right, z up) vs FRD
        assert np.allclose([-x, y, -z], pts[c.get("name")]), c.get("name")
    assert [c.get("name") for c in root.find("ground_reactions")] == list(CONTACT_NAMES)


def test_model_hovers_at_the_trim_collective_docs_predict():
    """docs/model.md: hover collective = (5.45 + 3) / 15 = 0.5636; JSBSim must agree."""
    p = HeliParams()
    assert p.hover_collective == pytest.approx(0.5636, abs=1e-3)
    w = World(p, None, start_ned_m=(0.0, 0.0, 0.0))
    w.fdm = Fdm(start_ned_m=(0.0, 0.0, -5.0))   # in the air
    w.truth = w.fdm.truth()
    w.rotor = RotorState(spool=1.0)
    w.swash = Swashplate(p, w.dt_s, p.hover_collective)   # servos already at the trim
    for _ in range(300):
        w.step(RotorControls(p.hover_collective, 0.0, 0.0, 0.0), True)
    vz0 = w.truth.vel_ned_m_s[2]
    for _ in range(300):
        w.step(RotorControls(p.hover_collective, 0.0, 0.0, 0.0), True)
    a_z = (w.truth.vel_ned_m_s[2] - vz0) / 0.3
    assert abs(a_z) < 0.05 * 9.81                 # neither climbs nor sinks
    # and 10 % more collective climbs, 10 % less sinks
    for c, sign in ((p.hover_collective * 1.1, -1), (p.hover_collective * 0.9, 1)):
        w2 = World(p, None)
        w2.fdm = Fdm(start_ned_m=(0.0, 0.0, -5.0))
        w2.truth = w2.fdm.truth()
        w2.rotor = RotorState(spool=1.0)
        w2.swash = Swashplate(p, w2.dt_s, p.hover_collective)
        for _ in range(300):
            w2.step(RotorControls(c, 0.0, 0.0, 0.0), True)
        assert sign * w2.truth.vel_ned_m_s[2] > 0.2


def test_rotor_needs_spool_up_before_it_lifts():
    p = HeliParams()
    w = World(p, None)
    for _ in range(1000):                        # 1 s of a 3 s run-up at full collective
        w.step(RotorControls(1.0, 0.0, 0.0, 0.0), True)
    assert -w.truth.pos_ned_m[2] < 0.2 and w.verdict is Verdict.LANDED
    for _ in range(3000):
        w.step(RotorControls(1.0, 0.0, 0.0, 0.0), True)
    assert -w.truth.pos_ned_m[2] > 1.0 and w.verdict is Verdict.FLYING


def test_accelerometer_reads_gravity_while_held_down_on_the_pad():
    p = HeliParams()
    w = World(p, None)
    for _ in range(200):
        w.step(RotorControls(0.2, 0.0, 0.0, 0.0), False)
    w.fdm.set_hold_down(True)
    for _ in range(100):
        w.step(RotorControls(0.2, 0.0, 0.0, 0.0), False)
    f = w.fdm.specific_force_frd_m_s2(w.truth)
    assert np.allclose(f, [0.0, 0.0, -w.truth.gravity_m_s2], atol=0.05)   # 1 g up, in FRD


def test_upside_down_on_the_ground_is_a_rotor_strike():
    p = HeliParams()
    w = World(p, None)
    w.fdm = Fdm(start_ned_m=(0.0, 0.0, -0.6))
    w.truth = w.fdm.truth()
    # roll hard without rotor thrust: it falls on its side, the rotor disc touches the ground
    for _ in range(3000):
        w.fdm.set_wrench(np.zeros(3), np.array([0.5, 0.0, 0.0]))
        w.fdm.step()
        w.truth = w.fdm.truth()
        w._ground_logic(False)
    assert w.verdict is Verdict.CRASHED
    assert any("strike" in e.text for e in w.events)


def test_a_gentle_aligned_touchdown_on_the_pad_bonds_and_freezes():
    p = HeliParams()
    a = math.radians(60.0)
    pad = PadGeometry(np.array([4.5, 0.0, -1.2]), a)
    w = World(p, pad)
    n = pad.normal_ned
    start = pad.center_ned_m + 0.17 * n                   # 1 cm above touchdown, aligned
    w.fdm = Fdm(start_ned_m=start)
    w.fdm._f["ic/theta-rad"] = a
    w.fdm._f["ic/u-fps"] = 0.0
    w.fdm._f.run_ic()
    w.truth = w.fdm.truth()
    w.verdict = Verdict.FLYING
    for _ in range(400):
        w.step(RotorControls(0.2, 0.0, 0.0, 0.0), False)   # no thrust: it falls onto the plate
    assert w.verdict is Verdict.BONDED, [e.text for e in w.events]
    held = w.truth.pos_ned_m.copy()
    for _ in range(500):
        w.step(RotorControls(1.0, 0.0, -1.0, 0.0), True)   # the abort cannot move it
    assert np.allclose(w.truth.pos_ned_m, held, atol=1e-6)
