"""Main rotor, stabilizer bar, tail rotor and fuselage drag: a pure model.

``rotor_step(state, controls, omega_frd, vel_air_frd, params, dt)`` returns the new
rotor state and the body-axis wrench at the CG. No I/O, no clock. Derivation and
constants: docs/model.md, section "Rotor".
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.physics.airframe import AIR_DENSITY_KG_M3, HeliParams


@dataclass(frozen=True, slots=True)
class RotorControls:
    """Servo-level inputs. collective in [0, 1]; cyclic and rudder in [-1, 1].

    Positive pitch cyclic tilts the disc nose-up, positive roll cyclic tilts it right,
    positive rudder demands a positive (nose-right) yaw rate from the gyro. ``throttle`` in
    [0, 1] is the governor's demand (the autopilot's rotor speed controller output): the
    headspeed runs up towards it, never past it.
    """
    collective: float = 0.0
    roll_cyclic: float = 0.0
    pitch_cyclic: float = 0.0
    rudder: float = 0.0
    throttle: float = 1.0


@dataclass(frozen=True, slots=True)
class RotorState:
    a1_rad: float = 0.0        # longitudinal tip-path-plane tilt, nose-up positive
    b1_rad: float = 0.0        # lateral tip-path-plane tilt, right positive
    spool: float = 0.0         # headspeed / governed headspeed, 0..1
    gyro_integral_n: float = 0.0


@dataclass(frozen=True, slots=True)
class Wrench:
    force_frd_n: np.ndarray
    moment_frd_nm: np.ndarray
    thrust_n: float
    power_w: float


def spool_step(spool: float, running: bool, p: HeliParams, dt_s: float, throttle: float = 1.0) -> float:
    """Governor run-up/down: linear in headspeed, ArduPilot-style ramp times; running, the
    headspeed runs up to the throttle demand (and down to it, if above)."""
    target = min(1.0, max(0.0, throttle)) if running else 0.0
    if spool < target:
        return min(target, spool + dt_s / p.runup_time_s)
    return max(target, spool - dt_s / p.spooldown_time_s)


def rotor_step(state: RotorState, u: RotorControls, omega_frd_rad_s: np.ndarray,
               vel_air_frd_m_s: np.ndarray, running: bool, p: HeliParams,
               dt_s: float) -> tuple[RotorState, Wrench]:
    """Advance the rotor one step and return ``(state, wrench)``.

    Flapping (first-order tip-path-plane, Gavrilets/Mettler form, the rate term
    being the Bell-Hillier bar's damping)::

        tau a1' = -a1 - tau q + A_lon d_lon + k_u u
        tau b1' = -b1 - tau p + B_lat d_lat - k_u v

    Thrust (linear blade-element in collective pitch, heave damping Zw)::

        T = s^2 T_max theta_0 / theta_max + s m |Zw| w      (w: body z velocity, down positive)
    """
    c = min(1.0, max(0.0, u.collective))
    s = spool_step(state.spool, running, p, dt_s, u.throttle)
    s2 = s * s
    pq_p, pq_q, pq_r = (float(x) for x in omega_frd_rad_s)
    vu, vv, vw = (float(x) for x in vel_air_frd_m_s)

    tau = p.flap_time_constant_s
    a1_ss = -tau * pq_q + p.cyclic_max_flap_rad * max(-1.0, min(1.0, u.pitch_cyclic)) \
        + p.speed_flap_rad_per_m_s * vu
    b1_ss = -tau * pq_p + p.cyclic_max_flap_rad * max(-1.0, min(1.0, u.roll_cyclic)) \
        - p.speed_flap_rad_per_m_s * vv
    alpha = dt_s / (tau + dt_s)  # implicit Euler: stable for any dt
    a1 = state.a1_rad + alpha * (a1_ss - state.a1_rad)
    b1 = state.b1_rad + alpha * (b1_ss - state.b1_rad)

    pitch0 = p.blade_pitch_min_rad + c * (p.blade_pitch_max_rad - p.blade_pitch_min_rad)
    thrust = s2 * p.thrust_max_n * pitch0 / p.blade_pitch_max_rad
    if s2 > 0.0:
        thrust += p.mass_kg * p.heave_damping_per_s * vw * s
    sa, ca, sb, cb = math.sin(a1), math.cos(a1), math.sin(b1), math.cos(b1)
    force = np.array([-thrust * sa, thrust * sb, -thrust * ca * cb])

    ixx, iyy, _ = p.inertia_kg_m2
    moment = np.array([
        s2 * p.roll_flap_moment_per_s2 * ixx * b1,
        s2 * p.pitch_flap_moment_per_s2 * iyy * a1,
        0.0,
    ])

    # Main-rotor torque from momentum-theory power (rotor turns clockwise seen from above,
    # so the reaction on the fuselage is nose-left, negative about FRD z).
    t_pos = max(thrust, 0.0)
    p_ind = t_pos ** 1.5 / math.sqrt(2.0 * AIR_DENSITY_KG_M3 * p.disk_area_m2) / p.figure_of_merit
    power = p_ind + p.profile_power_w * s2 * s
    omega_rotor = max(s * p.headspeed_rad_s, 1.0)
    torque_mr = power / omega_rotor if s > 0.0 else 0.0

    # Tail rotor driven by a heading-hold (PI rate) gyro: rudder is a yaw-rate demand.
    r_cmd = p.yaw_rate_max_rad_s * max(-1.0, min(1.0, u.rudder))
    err = r_cmd - pq_r
    gi = state.gyro_integral_n + p.gyro_ki_n_per_rad * err * dt_s * (1.0 if s > 0.5 else 0.0)
    limit = p.tail_thrust_max_n * s2
    gi = max(-limit, min(limit, gi))
    tail_thrust = max(-limit, min(limit, p.gyro_kp_n_per_rad_s * err * s2 + gi))
    moment[2] = p.tail_arm_m * tail_thrust - torque_mr
    force[1] += -tail_thrust  # tail aft of the CG: nose-right moment needs a leftward push

    # Fuselage drag, flat-plate per axis.
    drag = -0.5 * AIR_DENSITY_KG_M3 * np.asarray(p.drag_area_frd_m2) * np.abs(vel_air_frd_m_s) \
        * np.asarray(vel_air_frd_m_s)
    force = force + drag

    return RotorState(a1, b1, s, gi), Wrench(force, moment, thrust, power)
