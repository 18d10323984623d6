"""Stopping: the closed-loop brake after an abort, and the open-loop brake planned when mocap
is lost (NED/FRD, SI). Pure.

``brake_here`` is guidance for the cascade (level, stop, hold a safe altitude); ``brake_plan``
is a fixed attitude and collective held for a computed time with no feedback at all, from the
last estimate before mocap went away. The hold time comes from the flare model's pitch
response (gcs.control.flare.brake_time_s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from contract.frames import GRAVITY_M_S2
from gcs.control.flare import FlareModel, brake_time_s
from gcs.control.guidance import Brake, OpenLoopAttitude
from gcs.estimation.estimator import Estimate


@dataclass(frozen=True, slots=True)
class BrakePlan:
    guidance: OpenLoopAttitude
    duration_s: float


def brake_plan(est: Estimate, decel_m_s2: float, hover_collective: float, zero_thrust_collective: float,
               model: FlareModel, stale_s: float = 0.1) -> BrakePlan:
    """Mocap is gone: stop by dead reckoning from the last estimate. Extrapolate the velocity
    over the detection delay with the acceleration the attitude implies (g tan(tilt)), tilt
    against it at atan(decel / g) for as long as the flare model's pitch response says
    it takes to end slightly backwards (-0.3 m/s, gcs.control.flare.brake_time_s), add collective for 1/cos(tilt)
    and to arrest a descent, then level (the vehicle's own LAND mode takes over). Uses only the
    last estimate and the vehicle's own attitude loop."""
    roll, pitch, yaw = est.euler
    g = GRAVITY_M_S2
    c, s_ = math.cos(yaw), math.sin(yaw)
    u0 = c * est.vel_ned_m_s[0] + s_ * est.vel_ned_m_s[1]
    v0 = -s_ * est.vel_ned_m_s[0] + c * est.vel_ned_m_s[1]
    u = u0 - g * math.tan(max(-0.8, min(0.8, pitch))) * stale_s    # nose down accelerates forward
    v = v0 + g * math.tan(max(-0.8, min(0.8, roll))) * stale_s
    speed = math.hypot(u, v)
    tilt = math.atan(decel_m_s2 / g)
    hover = hover_collective - zero_thrust_collective
    if speed < 0.2:
        return BrakePlan(OpenLoopAttitude(max(-0.1, min(0.1, roll)), 0.0, yaw, hover_collective), 0.0)
    # today's tilt seen along the direction of travel (positive: decelerating), the brake's start
    beta0 = (pitch * u - (roll - max(-0.1, min(0.1, roll))) * v) / speed
    duration = brake_time_s(speed, beta0, 0.0, tilt, model)
    climb_accel = min(3.0, max(0.0, float(est.vel_ned_m_s[2])) / duration)
    coll = zero_thrust_collective + hover * (1.0 + climb_accel / g) / math.cos(tilt)
    # the roll at loss carries the hover roll trim (tail-rotor side force): keep it as the baseline
    trim = max(-0.1, min(0.1, roll))
    return BrakePlan(OpenLoopAttitude(trim - tilt * v / speed, tilt * u / speed, yaw, min(1.0, coll)), duration)


def brake_here(est: Estimate, ceiling_m: float, yaw_rad: float, tilt_rad: float) -> Brake:
    """Level and stop where we are, tilting at most ``tilt_rad``, at an altitude kept inside the
    corridor: at least 1 m up and 0.3 m under its ceiling (``ceiling_m`` above the ground)."""
    z = min(max(float(est.pos_ned_m[2]), -(ceiling_m - 0.3)), -1.0)
    return Brake(z, yaw_rad, tilt_rad)
