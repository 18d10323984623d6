"""Main rotor, stabilizer bar, tail rotor and fuselage drag: a pure model.

``rotor_step(state, controls, omega_frd, vel_air_frd, params, dt)`` returns the new
rotor state and the body-axis wrench at the CG. No I/O, no clock. Derivation and
constants: docs/model.md, section "Rotor".
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from sitl.physics.airframe import AIR_DENSITY_KG_M3, HeliParams


@dataclass(frozen=True, slots=True)
class RotorControls:
    """Servo-level inputs. collective in [0, 1]; cyclic and rudder in [-1, 1].

    Positive pitch cyclic tilts the disc nose-up, positive roll cyclic tilts it right,
    positive rudder demands a positive (nose-right) yaw rate from the gyro. ``throttle`` in
    [0, 1] is the governor's demand (the autopilot's rotor speed controller output): the
    headspeed runs up towards it, never past it.

    ``tail_pitch`` in [-1, 1], when given, is the tail rotor's blade pitch as a fraction of its
    full travel (positive: nose-right thrust), and the onboard heading-hold gyro is bypassed:
    the tail as a real ArduPilot drives it with its own yaw-rate loop (``H_TAIL_TYPE`` 0,
    ``sitl ardupilot-json``). None (the emulated autopilot): ``rudder`` goes to the gyro.
    """
    collective: float = 0.0
    roll_cyclic: float = 0.0
    pitch_cyclic: float = 0.0
    rudder: float = 0.0
    throttle: float = 1.0
    tail_pitch: float | None = None


@dataclass(frozen=True, slots=True)
class RotorState:
    a1_rad: float = 0.0        # longitudinal tip-path-plane tilt, nose-up positive
    b1_rad: float = 0.0        # lateral tip-path-plane tilt, right positive
    spool: float = 0.0         # headspeed / governed headspeed, 0..1
    gyro_integral_n: float = 0.0
    bar_lon_rad: float = 0.0   # Bell-Hillier bar tilt relative to the shaft, longitudinal (nose-up +)
    bar_lat_rad: float = 0.0   # and lateral (right +)


@dataclass(frozen=True, slots=True)
class Wrench:
    """The rotor's force and moment at the CG, FRD: plain float triples (the 1 kHz path builds
    no arrays)."""
    force_frd_n: tuple[float, float, float]
    moment_frd_nm: tuple[float, float, float]
    thrust_n: float
    power_w: float


def spool_step(spool: float, running: bool, p: HeliParams, dt_s: float, throttle: float = 1.0) -> float:
    """Governor run-up/down: linear in headspeed, ArduPilot-style ramp times; running, the
    headspeed runs up to the throttle demand (and down to it, if above)."""
    target = min(1.0, max(0.0, throttle)) if running else 0.0
    if spool < target:
        return min(target, spool + dt_s / p.runup_time_s)
    return max(target, spool - dt_s / p.spooldown_time_s)


def ground_effect_ratio(z_m: float, radius_m: float, gain: float = 1.0) -> float:
    """T_IGE / T_OGE at the same power, Cheeseman and Bennett (ARC R&M 3021, 1955):
    1 / (1 - (R / 4z)^2), ``z`` the hub's distance to the surface along the rotor axis. The
    formula holds for z/R > 0.25 and diverges there; it is clipped at z/R = 0.5 (ratio 4/3),
    closer than the hub ever gets on its skids (z/R = 0.59). ``gain`` 0 switches it off."""
    if gain == 0.0 or not z_m < 8.0 * radius_m:
        return 1.0
    k = radius_m / (4.0 * max(z_m, 0.5 * radius_m))
    return 1.0 + gain * (1.0 / (1.0 - k * k) - 1.0)


def rotor_step(state: RotorState, u: RotorControls, omega_frd_rad_s: Sequence[float],
               vel_air_frd_m_s: Sequence[float], running: bool, p: HeliParams,
               dt_s: float, ground_effect: float = 1.0,
               tail_servo: Callable[[float], float] | None = None) -> tuple[RotorState, Wrench]:
    """Advance the rotor one step and return ``(state, wrench)``.

    Blade flapping (first-order tip-path-plane, Gavrilets/Mettler form) driven by the swash
    cyclic and the Bell-Hillier bar (Mettler, Tischler, Kanade: the bar is a gyroscope that
    lags the shaft; its tilt c, d relative to the shaft adds to the blade cyclic with the
    Hiller share K)::

        tau_s c' = -c - tau_s q + A d_lon            tau_s d' = -d - tau_s p + A d_lat
        tau a1' = -a1 - tau q + (1-K) A d_lon + K c + k_u u
        tau b1' = -b1 - tau p + (1-K) A d_lat + K d - k_u v

    so the steady disc tilt is A d - (tau + K tau_s) q (the same cyclic authority, the bar's
    rate damping added). ``flybar_time_constant_s`` 0 removes the bar.

    Thrust (linear blade-element in collective pitch, heave damping Zw, ground effect)::

        T = g_e (s^2 T_max theta_0 / theta_max + s m |Zw| w)   (w: air-relative body z velocity)

    ``ground_effect`` is g_e (``ground_effect_ratio``); ``tail_servo`` maps the gyro's tail
    thrust demand to the thrust (sitl/physics/servo.py ``TailServo``; None: instantaneous).
    The thrust acts at the hub: a CG offset from the shaft adds (hub - datum hub) x F.
    ``omega_frd_rad_s`` and ``vel_air_frd_m_s`` are any float triples. Plain float arithmetic,
    no arrays: it runs every 1 ms physics step.
    """
    c = min(1.0, max(0.0, u.collective))
    s = spool_step(state.spool, running, p, dt_s, u.throttle)
    s2 = s * s
    pq_p, pq_q, pq_r = omega_frd_rad_s
    vu, vv, vw = vel_air_frd_m_s

    tau = p.flap_time_constant_s
    lon = p.cyclic_max_flap_rad * max(-1.0, min(1.0, u.pitch_cyclic))
    lat = p.cyclic_max_flap_rad * max(-1.0, min(1.0, u.roll_cyclic))
    tau_s = p.flybar_time_constant_s
    if tau_s > 0.0:
        k = p.flybar_mixing
        beta = dt_s / (tau_s + dt_s)
        bar_lon = state.bar_lon_rad + beta * (-tau_s * pq_q + lon - state.bar_lon_rad)
        bar_lat = state.bar_lat_rad + beta * (-tau_s * pq_p + lat - state.bar_lat_rad)
        lon_in, lat_in = (1.0 - k) * lon + k * bar_lon, (1.0 - k) * lat + k * bar_lat
    else:
        bar_lon = bar_lat = 0.0
        lon_in, lat_in = lon, lat
    a1_ss = -tau * pq_q + lon_in + p.speed_flap_rad_per_m_s * vu
    b1_ss = -tau * pq_p + lat_in - p.speed_flap_rad_per_m_s * vv
    alpha = dt_s / (tau + dt_s)  # implicit Euler: stable for any dt
    a1 = state.a1_rad + alpha * (a1_ss - state.a1_rad)
    b1 = state.b1_rad + alpha * (b1_ss - state.b1_rad)

    pitch0 = p.blade_pitch_min_rad + c * (p.blade_pitch_max_rad - p.blade_pitch_min_rad)
    thrust_oge = s2 * p.thrust_max_n * pitch0 / p.blade_pitch_max_rad
    if s2 > 0.0:
        thrust_oge += p.mass_kg * p.heave_damping_per_s * vw * s
    thrust = ground_effect * thrust_oge
    sa, ca, sb, cb = math.sin(a1), math.cos(a1), math.sin(b1), math.cos(b1)
    fx, fy, fz = -thrust * sa, thrust * sb, -thrust * ca * cb

    ixx, iyy, _ = p.inertia_kg_m2
    mx = s2 * p.roll_flap_moment_per_s2 * ixx * b1
    my = s2 * p.pitch_flap_moment_per_s2 * iyy * a1
    mz = 0.0

    cx, cy, cz = p.cg_offset_frd_m
    if cx or cy or cz:   # thrust at the hub: lever (-offset) x F about the CG
        mx += -cy * fz + cz * fy
        my += -cz * fx + cx * fz
        mz += -cx * fy + cy * fx

    # Main-rotor torque from momentum-theory power (rotor turns clockwise seen from above,
    # so the reaction on the fuselage is nose-left, negative about FRD z).
    t_pos = max(thrust_oge, 0.0)   # ground effect: more thrust at the same power
    p_ind = t_pos ** 1.5 / math.sqrt(2.0 * AIR_DENSITY_KG_M3 * p.disk_area_m2) / p.figure_of_merit
    power = p_ind + p.profile_power_w * s2 * s
    omega_rotor = max(s * p.headspeed_rad_s, 1.0)
    torque_mr = power / omega_rotor if s > 0.0 else 0.0

    # Tail rotor driven by a heading-hold (PI rate) gyro: rudder is a yaw-rate demand. Or,
    # with a tail pitch given, straight from the servo: thrust = s^2 T_tail,max x pitch.
    limit = p.tail_thrust_max_n * s2
    if u.tail_pitch is None:
        r_cmd = p.yaw_rate_max_rad_s * max(-1.0, min(1.0, u.rudder))
        err = r_cmd - pq_r
        gi = state.gyro_integral_n + p.gyro_ki_n_per_rad * err * dt_s * (1.0 if s > 0.5 else 0.0)
        gi = max(-limit, min(limit, gi))
        tail_thrust = max(-limit, min(limit, p.gyro_kp_n_per_rad_s * err * s2 + gi))
    else:
        gi = 0.0
        tail_thrust = limit * max(-1.0, min(1.0, u.tail_pitch))
    if tail_servo is not None:
        tail_thrust = tail_servo(tail_thrust)
    mz += p.tail_arm_m * tail_thrust - torque_mr
    fy += -tail_thrust  # tail aft of the CG: nose-right moment needs a leftward push

    # Fuselage drag, flat-plate per axis.
    dx, dy, dz = p.drag_area_frd_m2
    q = -0.5 * AIR_DENSITY_KG_M3
    fx += q * dx * abs(vu) * vu
    fy += q * dy * abs(vv) * vv
    fz += q * dz * abs(vw) * vw

    return RotorState(a1, b1, s, gi, bar_lon, bar_lat), Wrench((fx, fy, fz), (mx, my, mz), thrust, power)
