"""gcs/control/cascade.py: the paper's cascade, checked against the paper's own model and desired dynamics.

The oracles here are the paper's equations, not the implementation: plug the law's output into
the simplified model the inversion assumes and the result must be the desired dynamics exactly.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gcs.control.cascade import (ControlState, VehicleModel, first_order, hover_cascade, planar_velocity_law,
                         position_law, sat, vertical_velocity_law)
from contract.frames import GRAVITY_M_S2

from conftest import config_for

_, MODEL, GAINS = config_for("slope60")   # the gains and model the missions fly with
G = GRAVITY_M_S2
DT = 0.01

speed = st.floats(-3.0, 3.0)
small_speed = st.floats(-1.0, 1.0)


def thrust_of(collective: float, m: VehicleModel = MODEL) -> float:
    """The model's T_coll = k_coll (delta - delta_0)."""
    return (collective - m.collective_zero_thrust) * m.thrust_per_collective_n


# ---------------------------------------------------------------- SAT
@given(st.floats(allow_nan=False, allow_infinity=True))
def test_sat_bounds(x):
    y = sat(x)
    assert -1.0 <= y <= 1.0
    if -1.0 <= x <= 1.0:
        assert y == x
    else:
        assert y == math.copysign(1.0, x)


@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6))
def test_sat_is_monotone(a, b):
    if a <= b:
        assert sat(a) <= sat(b)


# ---------------------------------------------------------------- position law
vec3 = st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20)).map(np.array)


@settings(max_examples=200)
@given(vec3, vec3)
def test_position_law_bounded_and_moves_towards_the_command(pos, cmd):
    v = position_law(pos, cmd, GAINS)
    assert np.all(np.abs(v[:2]) <= GAINS.v_max_m_s + 1e-12)
    assert abs(v[2]) <= GAINS.vz_max_m_s + 1e-12
    # each axis commands a speed towards the commanded position (never away)
    assert np.all(v * (cmd - pos) >= 0.0)
    for i in range(3):
        if abs(cmd[i] - pos[i]) > 1e-9:
            assert v[i] != 0.0


def test_position_law_saturates_at_v_max_and_is_linear_inside():
    far = position_law(np.array([0.0, 0.0, 0.0]), np.array([100.0, -100.0, -100.0]), GAINS)
    np.testing.assert_allclose(far, [GAINS.v_max_m_s, -GAINS.v_max_m_s, -GAINS.vz_max_m_s])
    e = np.array([0.01, -0.02, 0.03])
    near = position_law(e, np.zeros(3), GAINS)
    np.testing.assert_allclose(near, [-GAINS.lambda_p * e[0], -GAINS.lambda_p * e[1], -GAINS.lambda_z * e[2]])


# ---------------------------------------------------------------- planar velocity law
@settings(max_examples=300)
@given(speed, speed, small_speed)
def test_planar_law_gives_the_desired_forward_dynamics(u, u_cmd, i_u):
    """m u' = -T theta - k_du |u| u with T = m g must give u' = lambda_u (u_cmd - u + i_u)."""
    st0 = ControlState(i_u=i_u)
    theta, _, _ = planar_velocity_law(np.array([u, 0.0]), np.array([u_cmd, 0.0]), st0, MODEL, GAINS, DT)
    assume(abs(theta) < GAINS.tilt_max_rad - 1e-9)   # the inversion only holds unsaturated
    T = MODEL.mass_kg * G
    u_dot = (-T * theta - MODEL.drag_u * abs(u) * u) / MODEL.mass_kg
    assert u_dot == pytest.approx(GAINS.lambda_u * (u_cmd - u + i_u), abs=1e-9)


@settings(max_examples=300)
@given(speed, speed, small_speed)
def test_planar_law_gives_the_desired_lateral_dynamics(v, v_cmd, i_v):
    """m v' = T phi - k_dv |v| v must give v' = lambda_v (v_cmd - v + i_v)."""
    st0 = ControlState(i_v=i_v)
    _, phi, _ = planar_velocity_law(np.array([0.0, v]), np.array([0.0, v_cmd]), st0, MODEL, GAINS, DT)
    assume(abs(phi) < GAINS.tilt_max_rad - 1e-9)
    T = MODEL.mass_kg * G
    v_dot = (T * phi - MODEL.drag_v * abs(v) * v) / MODEL.mass_kg
    assert v_dot == pytest.approx(GAINS.lambda_v * (v_cmd - v + i_v), abs=1e-9)


def test_planar_law_signs():
    """Speeding up forward needs nose down (theta < 0); speeding up to the right needs right roll."""
    theta, phi, _ = planar_velocity_law(np.zeros(2), np.array([0.5, 0.5]), ControlState(), MODEL, GAINS, DT)
    assert theta < 0.0 and phi > 0.0


@settings(max_examples=200)
@given(speed, speed, small_speed, small_speed)
def test_planar_integrators_follow_the_paper_when_unsaturated(u, u_cmd, i_u, i_v):
    st0 = ControlState(i_u=i_u, i_v=i_v, i_vz=0.123)
    theta, phi, st1 = planar_velocity_law(np.array([u, -u]), np.array([u_cmd, -u_cmd]), st0, MODEL, GAINS, DT)
    assume(abs(theta) < GAINS.tilt_max_rad and abs(phi) < GAINS.tilt_max_rad)
    lim = GAINS.integrator_max_m_s
    assert st1.i_u == pytest.approx(max(-lim, min(lim, i_u + GAINS.ki_u * (u_cmd - u) * DT)))
    assert st1.i_v == pytest.approx(max(-lim, min(lim, i_v + GAINS.ki_v * (-u_cmd + u) * DT)))
    assert st1.i_vz == 0.123   # the planar law leaves the vertical integrator alone


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_planar_anti_windup_holds_while_saturated(sign):
    st0 = ControlState(i_u=0.2 * sign, i_v=0.2 * sign)
    big = np.array([10.0 * sign, 10.0 * sign])
    theta, phi, st1 = planar_velocity_law(np.zeros(2), big, st0, MODEL, GAINS, DT)
    assert theta == pytest.approx(-sign * GAINS.tilt_max_rad)
    assert phi == pytest.approx(sign * GAINS.tilt_max_rad)
    assert st1.i_u == st0.i_u and st1.i_v == st0.i_v
    # ... but an error that drives the angle back out of saturation still integrates (unwinding):
    # a wound-up integrator alone saturates theta one way while the error asks for the other
    g_tight = replace(GAINS, tilt_max_rad=0.01)
    i0 = -sign * GAINS.integrator_max_m_s
    theta2, _, st2 = planar_velocity_law(np.zeros(2), np.array([0.5 * sign, 0.0]), ControlState(i_u=i0),
                                         MODEL, g_tight, DT)
    assert theta2 == pytest.approx(sign * 0.01)
    assert st2.i_u == pytest.approx(i0 + GAINS.ki_u * 0.5 * sign * DT)


def test_planar_integrator_clamped():
    _, _, st1 = planar_velocity_law(np.zeros(2), np.array([0.1, 0.1]), ControlState(i_u=GAINS.integrator_max_m_s,
                                                                                    i_v=-GAINS.integrator_max_m_s),
                                    MODEL, replace(GAINS, tilt_max_rad=1.5), DT)
    assert st1.i_u == GAINS.integrator_max_m_s
    assert abs(st1.i_v) <= GAINS.integrator_max_m_s


# ---------------------------------------------------------------- vertical velocity law
tilt_angle = st.floats(-math.radians(30), math.radians(30))


@settings(max_examples=300)
@given(speed, st.floats(-0.8, 0.8), small_speed, tilt_angle, tilt_angle)
def test_vertical_law_gives_the_desired_dynamics(vz, vz_cmd, i_vz, roll, pitch):
    """m v_z' = -T cos(theta) cos(phi) + m g - k v_z must give v_z' = lambda (v_z,cmd - v_z + i)
    (the paper's desired dynamics, with its printed sign typo corrected)."""
    coll, _ = vertical_velocity_law(vz, vz_cmd, roll, pitch, ControlState(i_vz=i_vz), MODEL, GAINS, DT)
    assume(MODEL.collective_zero_thrust + 1e-6 < coll < 1.0 - 1e-9)   # unsaturated, positive thrust
    T = thrust_of(coll)
    vz_dot = (-T * math.cos(pitch) * math.cos(roll) + MODEL.mass_kg * G - MODEL.heave_damping * vz) / MODEL.mass_kg
    assert vz_dot == pytest.approx(GAINS.lambda_vz * (vz_cmd - vz + i_vz), abs=1e-9)


def test_vertical_law_hovers_at_the_trim_collective():
    coll, _ = vertical_velocity_law(0.0, 0.0, 0.0, 0.0, ControlState(), MODEL, GAINS, DT)
    assert thrust_of(coll) == pytest.approx(MODEL.mass_kg * G, rel=1e-12)


def test_vertical_law_is_not_the_papers_printed_sign():
    """Commanding a climb (v_z,cmd < 0 in NED) must raise the collective above trim; the paper's
    printed ``(i + v_z - v_z,cmd)`` would lower it (positive feedback on vertical speed)."""
    m, g = MODEL, GAINS
    hover, _ = vertical_velocity_law(0.0, 0.0, 0.0, 0.0, ControlState(), m, g, DT)
    climb, _ = vertical_velocity_law(0.0, -0.5, 0.0, 0.0, ControlState(), m, g, DT)
    sink, _ = vertical_velocity_law(0.0, +0.5, 0.0, 0.0, ControlState(), m, g, DT)
    assert climb > hover > sink
    printed = m.collective_from_thrust(m.mass_kg * G - g.lambda_vz * m.mass_kg * (0.0 + 0.0 - (-0.5)) - 0.0)
    assert printed < hover
    assert climb != pytest.approx(printed, abs=1e-3)


def test_vertical_law_compensates_tilt_and_stays_finite_at_flare_pitch():
    level, _ = vertical_velocity_law(0.0, 0.0, 0.0, 0.0, ControlState(), MODEL, GAINS, DT)
    tilted, _ = vertical_velocity_law(0.0, 0.0, 0.0, math.radians(25), ControlState(), MODEL, GAINS, DT)
    assert thrust_of(tilted) == pytest.approx(thrust_of(level) / math.cos(math.radians(25)))
    steep, _ = vertical_velocity_law(0.0, 0.0, 0.0, math.radians(89.9), ControlState(), MODEL, GAINS, DT)
    assert math.isfinite(steep) and 0.0 <= steep <= 1.0


def test_vertical_anti_windup_holds_when_collective_saturates_high():
    st0 = ControlState(i_u=0.1, i_v=-0.1, i_vz=-0.3)
    coll, st1 = vertical_velocity_law(0.0, -10.0, 0.0, 0.0, st0, MODEL, GAINS, DT)
    assert coll == 1.0
    assert st1.i_vz == st0.i_vz
    assert (st1.i_u, st1.i_v) == (st0.i_u, st0.i_v)
    # with a lower collective ceiling the same holds at the ceiling
    coll, st1 = vertical_velocity_law(0.0, -0.8, 0.0, 0.0, st0, MODEL, GAINS, DT, collective_max=0.5)
    assert coll == 0.5 and st1.i_vz == st0.i_vz
    # saturated high, but the error asks for less thrust: it integrates (unwinds)
    coll, st2 = vertical_velocity_law(0.0, 0.5, 0.0, 0.0, ControlState(i_vz=0.0), MODEL, GAINS, DT,
                                      collective_max=0.3)
    assert coll == 0.3
    assert st2.i_vz == pytest.approx(GAINS.ki_vz * 0.5 * DT)


def test_vertical_anti_windup_holds_at_the_zero_thrust_floor():
    # climbing at 5 m/s while 0.8 m/s descent is commanded: the inversion asks for negative thrust
    st0 = ControlState(i_vz=0.0)
    coll, st1 = vertical_velocity_law(-5.0, 0.8, 0.0, 0.0, st0, MODEL, GAINS, DT)
    assert coll == pytest.approx(MODEL.collective_zero_thrust)    # thrust floored at zero
    assert st1.i_vz == st0.i_vz


# ---------------------------------------------------------------- closed loop, point-mass model
def simulate_hover(pos0, cmd, yaw, t_end_s=10.0, mass_scale=1.0, wind_force_n=(0.0, 0.0, 0.0)):
    """The simplified point mass the inversion is built on, but with the full thrust vector
    (-T R e3), the attitude following the command instantly, |u|u drag in the heading frame and
    heave damping. ``mass_scale`` and ``wind_force_n`` are model errors the integrators must
    remove. Returns the final position."""
    m = MODEL
    mass = m.mass_kg * mass_scale
    pos, vel = np.array(pos0, float), np.zeros(3)
    roll = pitch = 0.0
    cs = ControlState()
    c, s = math.cos(yaw), math.sin(yaw)
    for _ in range(int(round(t_end_s / DT))):
        tgt, cs, _ = hover_cascade(pos, vel, roll, pitch, yaw, np.asarray(cmd, float), yaw, cs, m, GAINS, DT)
        roll, pitch = tgt.roll_rad, tgt.pitch_rad
        r3 = tgt.rot_cmd.as_matrix()[:, 2]
        acc = -thrust_of(tgt.collective) / mass * r3 + np.array([0.0, 0.0, G])
        u, v = c * vel[0] + s * vel[1], -s * vel[0] + c * vel[1]
        fu, fv = -m.drag_u * abs(u) * u, -m.drag_v * abs(v) * v
        acc += np.array([c * fu - s * fv, s * fu + c * fv, -m.heave_damping * vel[2]]) / mass
        acc += np.asarray(wind_force_n) / mass
        vel = vel + acc * DT
        pos = pos + vel * DT
    return pos


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -120.0])
def test_hover_cascade_converges_to_the_hover_point(yaw_deg):
    cmd = np.array([2.0, 0.3, -2.0])
    pos = simulate_hover([1.0, -0.5, -1.0], cmd, math.radians(yaw_deg))
    assert np.linalg.norm(pos - cmd) < 0.02


def test_hover_cascade_integrators_remove_model_error():
    """5 % heavier than the model and a steady 0.3 N push: only the integrators can null this."""
    cmd = np.array([0.0, 0.0, -1.5])
    pos = simulate_hover([0.3, 0.2, -1.2], cmd, 0.0, mass_scale=1.05, wind_force_n=(0.3, -0.2, 0.0))
    assert np.linalg.norm(pos - cmd) < 0.02


def test_hover_cascade_output_shape_and_override():
    tgt, cs, v_cmd = hover_cascade(np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, np.array([5.0, 0.0, 0.0]), 0.0,
                                   ControlState(), MODEL, GAINS, DT, vel_cmd_override={"x": 0.25, "z": 0.1})
    assert v_cmd[0] == 0.25 and v_cmd[2] == 0.1
    assert tgt.pitch_rad < 0.0      # accelerate forward: nose down
    np.testing.assert_allclose(tgt.rot_cmd.as_euler("ZYX"), [tgt.yaw_rad, tgt.pitch_rad, tgt.roll_rad], atol=1e-12)


# ---------------------------------------------------------------- first-order filter
@pytest.mark.parametrize("tau_s, dt_s", [(0.12, 0.01), (0.05, 0.001), (1.0, 0.1)])
def test_first_order_step_reaches_63_percent_after_tau(tau_s, dt_s):
    y = 0.0
    for _ in range(int(round(tau_s / dt_s))):
        y = first_order(y, 1.0, tau_s, dt_s)
    assert y == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(0.01, 2.0), st.floats(1e-4, 0.5))
def test_first_order_moves_towards_target_without_overshoot(y, target, tau, dt):
    y1 = first_order(y, target, tau, dt)
    assert abs(y1 - target) <= abs(y - target) + 1e-12
    assert (y1 - target) * (y - target) >= 0.0
