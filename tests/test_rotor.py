"""sitl/physics/rotor.py: physical sanity of the rotor model (trim, authority, sign of every moment)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dataclasses import replace

from sitl.physics.rotor import RotorControls, RotorState, ground_effect_ratio, rotor_step, spool_step
from sitl.physics.airframe import HeliParams

P = HeliParams()
G = 9.80665
DT = 0.001
ZERO = np.zeros(3)
FULL = RotorState(spool=1.0)


def settle(u: RotorControls, omega=ZERO, vel=ZERO, t_s=2.5, state=FULL, running=True, p=P, **kw):
    """Hold the inputs for t_s (12 flybar time constants) and return the last (state, wrench)."""
    s = state
    for _ in range(int(round(t_s / DT))):
        s, w = rotor_step(s, u, np.asarray(omega, float), np.asarray(vel, float), running, p, DT, **kw)
    return s, w


# ---------------------------------------------------------------- thrust
def test_hover_collective_gives_the_weight():
    assert 0.0 < P.hover_collective < 1.0
    assert P.hover_collective == pytest.approx(0.564, abs=0.005)         # the number docs/model.md predicts
    _, w = rotor_step(FULL, RotorControls(collective=P.hover_collective), ZERO, ZERO, True, P, DT)
    assert w.thrust_n == pytest.approx(P.mass_kg * G, rel=0.01)
    assert -w.force_frd_n[2] == pytest.approx(P.mass_kg * G, rel=0.01)   # thrust is up (-z body)
    assert abs(w.force_frd_n[0]) < 1e-9 and abs(w.moment_frd_nm[0]) < 1e-9 and abs(w.moment_frd_nm[1]) < 1e-9
    assert w.power_w > 0.0


def test_zero_spool_gives_zero_thrust():
    s, w = rotor_step(RotorState(spool=0.0), RotorControls(collective=1.0, pitch_cyclic=1.0, rudder=1.0),
                      np.array([0.5, 0.5, 0.5]), ZERO, False, P, DT)
    assert s.spool == 0.0
    assert w.thrust_n == 0.0
    np.testing.assert_array_equal(w.force_frd_n, np.zeros(3))
    np.testing.assert_array_equal(w.moment_frd_nm, np.zeros(3))


def test_thrust_to_weight_at_full_collective():
    _, w = rotor_step(FULL, RotorControls(collective=1.0), ZERO, ZERO, True, P, DT)
    assert w.thrust_n / (P.mass_kg * G) == pytest.approx(2.2, rel=0.01)


@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_thrust_is_monotone_in_collective(c1, c2):
    t1 = rotor_step(FULL, RotorControls(collective=c1), ZERO, ZERO, True, P, DT)[1].thrust_n
    t2 = rotor_step(FULL, RotorControls(collective=c2), ZERO, ZERO, True, P, DT)[1].thrust_n
    if c2 - c1 > 1e-9:
        assert t1 < t2


def test_collective_for_thrust_inverts_the_thrust_law():
    for frac in (0.2, 0.5, 1.0, 1.5, 2.0):
        c = P.collective_for_thrust(frac * P.mass_kg * G)
        _, w = rotor_step(FULL, RotorControls(collective=c), ZERO, ZERO, True, P, DT)
        assert w.thrust_n == pytest.approx(frac * P.mass_kg * G, rel=1e-9)


def test_heave_damping_opposes_vertical_speed():
    """Climbing (w < 0 in FRD) loses thrust, sinking gains it."""
    u = RotorControls(collective=P.hover_collective)
    climb = rotor_step(FULL, u, ZERO, np.array([0.0, 0.0, -1.0]), True, P, DT)[1].thrust_n
    sink = rotor_step(FULL, u, ZERO, np.array([0.0, 0.0, 1.0]), True, P, DT)[1].thrust_n
    assert climb < P.mass_kg * G < sink


def test_spool_ramps_linearly_and_saturates():
    s = 0.0
    for _ in range(int(round(P.runup_time_s / 2 / DT))):
        s = spool_step(s, True, P, DT)
    assert s == pytest.approx(0.5, abs=1e-6)
    for _ in range(int(round(P.runup_time_s / DT))):
        s = spool_step(s, True, P, DT)
    assert s == 1.0
    s = spool_step(s, False, P, P.spooldown_time_s / 4)
    assert s == pytest.approx(0.75)


# ---------------------------------------------------------------- moments
def test_positive_pitch_cyclic_gives_a_nose_up_moment():
    s, w = settle(RotorControls(collective=P.hover_collective, pitch_cyclic=0.5))
    assert s.a1_rad == pytest.approx(0.5 * P.cyclic_max_flap_rad, rel=1e-3)     # flap settled
    assert w.moment_frd_nm[1] > 0.0
    assert w.moment_frd_nm[1] == pytest.approx(P.pitch_flap_moment_per_s2 * P.inertia_kg_m2[1] * s.a1_rad)
    assert w.force_frd_n[0] < 0.0                 # disc tilted back: thrust pulls aft
    s_neg, w_neg = settle(RotorControls(collective=P.hover_collective, pitch_cyclic=-0.5))
    assert w_neg.moment_frd_nm[1] == pytest.approx(-w.moment_frd_nm[1])


def test_positive_roll_cyclic_gives_a_right_roll_moment():
    s, w = settle(RotorControls(collective=P.hover_collective, roll_cyclic=0.5))
    _, w0 = settle(RotorControls(collective=P.hover_collective))
    assert s.b1_rad == pytest.approx(0.5 * P.cyclic_max_flap_rad, rel=1e-3)
    assert w.moment_frd_nm[0] > 0.0
    assert w.force_frd_n[1] > w0.force_frd_n[1]   # disc tilted right: thrust pulls right


def test_flap_has_the_rotor_time_constant():
    no_bar = replace(P, flybar_time_constant_s=0.0)
    u = RotorControls(collective=P.hover_collective, pitch_cyclic=1.0)
    s, _ = settle(u, t_s=P.flap_time_constant_s, p=no_bar)
    assert s.a1_rad / P.cyclic_max_flap_rad == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)
    # with the bar the blade flap answers its (1 - K) share at the flap lag, the rest follows the bar
    s, _ = settle(u, t_s=P.flap_time_constant_s)
    assert s.a1_rad / P.cyclic_max_flap_rad < 1.0 - math.exp(-1.0) - 0.02
    assert s.bar_lon_rad / P.cyclic_max_flap_rad == pytest.approx(
        1.0 - math.exp(-P.flap_time_constant_s / P.flybar_time_constant_s), abs=0.01)


def test_flybar_adds_its_rate_damping_and_keeps_the_cyclic_authority():
    """Steady disc tilt A d - (tau + K tau_s) q: the quasi-steady TPP lag docs/model.md gives."""
    tau_eff = P.flap_time_constant_s + P.flybar_mixing * P.flybar_time_constant_s
    assert tau_eff == pytest.approx(0.068, abs=0.001)          # ArduPilot SIM_Helicopter's 0.068 s
    s, _ = settle(RotorControls(collective=P.hover_collective), omega=[0.0, 1.0, 0.0])
    assert s.a1_rad == pytest.approx(-tau_eff, rel=1e-3)
    s, _ = settle(RotorControls(collective=P.hover_collective), omega=[1.0, 0.0, 0.0])
    assert s.b1_rad == pytest.approx(-tau_eff, rel=1e-3)
    s, _ = settle(RotorControls(collective=P.hover_collective, pitch_cyclic=0.5))
    assert s.a1_rad == pytest.approx(0.5 * P.cyclic_max_flap_rad, rel=1e-3)


def test_ground_effect_is_cheeseman_bennett_and_clipped():
    r = P.rotor_radius_m
    assert ground_effect_ratio(0.6 * r, r) == pytest.approx(1.0 / (1.0 - (1 / 2.4) ** 2))   # +21 %
    assert ground_effect_ratio(0.6 * r, r) == pytest.approx(1.21, abs=0.01)
    assert ground_effect_ratio(0.3 * r, r) == ground_effect_ratio(0.5 * r, r) == pytest.approx(4.0 / 3.0)
    assert ground_effect_ratio(10.0 * r, r) == 1.0
    assert ground_effect_ratio(0.6 * r, r, gain=0.0) == 1.0
    z = np.linspace(0.5 * r, 3 * r, 50)
    assert np.all(np.diff([ground_effect_ratio(float(x), r) for x in z]) < 0)    # falls with height
    u = RotorControls(collective=P.hover_collective)
    _, w_oge = rotor_step(FULL, u, ZERO, ZERO, True, P, DT)
    _, w_ige = rotor_step(FULL, u, ZERO, ZERO, True, P, DT, ground_effect=1.2)
    assert w_ige.thrust_n == pytest.approx(1.2 * w_oge.thrust_n)
    assert w_ige.power_w == pytest.approx(w_oge.power_w)                       # same power


def test_cg_offset_gives_the_thrust_lever_moment():
    """Thrust at the hub: a CG 10 mm forward of the shaft pitches the nose down by T x 0.01."""
    fwd = replace(P, cg_offset_frd_m=(0.01, 0.0, 0.0))
    u = RotorControls(collective=P.hover_collective)
    _, w0 = rotor_step(FULL, u, ZERO, ZERO, True, P, DT)
    _, w = rotor_step(FULL, u, ZERO, ZERO, True, fwd, DT)
    assert w.moment_frd_nm[1] - w0.moment_frd_nm[1] == pytest.approx(-0.01 * w0.thrust_n, rel=1e-6)
    right = replace(P, cg_offset_frd_m=(0.0, 0.01, 0.0))
    _, w = rotor_step(FULL, u, ZERO, ZERO, True, right, DT)
    assert w.moment_frd_nm[0] - w0.moment_frd_nm[0] == pytest.approx(0.01 * w0.thrust_n, rel=1e-6)
    pts, pts0 = fwd.structure_points_frd_m(), P.structure_points_frd_m()
    assert np.allclose(pts["SKID_LF"] - pts0["SKID_LF"], [-0.01, 0.0, 0.0])   # the body points move, not the CG


@pytest.mark.parametrize("axis", [0, 1])
def test_body_rate_is_damped(axis):
    """A positive pitch (roll) rate flaps the disc against it: a negative, damping moment."""
    omega = np.zeros(3)
    omega[axis] = 1.0
    _, w = settle(RotorControls(collective=P.hover_collective), omega=omega)
    assert w.moment_frd_nm[axis] < 0.0
    omega[axis] = -1.0
    _, w = settle(RotorControls(collective=P.hover_collective), omega=omega)
    assert w.moment_frd_nm[axis] > 0.0


def test_tail_gyro_opposes_yaw_rate():
    u = RotorControls(collective=P.hover_collective)
    m = {r: rotor_step(FULL, u, np.array([0.0, 0.0, r]), ZERO, True, P, DT)[1].moment_frd_nm[2]
         for r in (-1.0, 0.0, 1.0)}
    assert m[1.0] < m[0.0] < m[-1.0]
    assert m[1.0] < 0.0 < m[-1.0]


def test_tail_gyro_holds_heading_against_main_rotor_torque():
    """Main-rotor torque yaws the nose left; the heading-hold integrator answers a drift with tail thrust."""
    u = RotorControls(collective=P.hover_collective)
    s0, w0 = rotor_step(FULL, u, ZERO, ZERO, True, P, DT)
    assert w0.moment_frd_nm[2] < 0.0              # main-rotor reaction: nose left
    # a small nose-left drift integrates into a nose-right tail moment
    s, w = settle(u, omega=[0.0, 0.0, -0.05], t_s=2.0)
    assert w.moment_frd_nm[2] > w0.moment_frd_nm[2]
    assert s.gyro_integral_n > 0.0


def test_rudder_demands_a_yaw_rate():
    u = RotorControls(collective=P.hover_collective, rudder=0.5)
    _, w = rotor_step(FULL, u, np.array([0.0, 0.0, 0.5 * P.yaw_rate_max_rad_s]), ZERO, True, P, DT)
    _, w_zero = rotor_step(FULL, RotorControls(collective=P.hover_collective), ZERO, ZERO, True, P, DT)
    # at the demanded rate the gyro adds nothing beyond what it does at zero demand and zero rate
    assert w.moment_frd_nm[2] == pytest.approx(w_zero.moment_frd_nm[2], abs=1e-9)
    _, w_slow = rotor_step(FULL, u, ZERO, ZERO, True, P, DT)
    assert w_slow.moment_frd_nm[2] > w_zero.moment_frd_nm[2]          # below the demand: push nose right


def test_fuselage_drag_opposes_airspeed():
    u = RotorControls(collective=P.hover_collective)
    _, w0 = rotor_step(FULL, u, ZERO, ZERO, True, P, DT)
    _, w = rotor_step(FULL, u, ZERO, np.array([3.0, 0.0, 0.0]), True, P, DT)
    assert w.force_frd_n[0] < w0.force_frd_n[0]
