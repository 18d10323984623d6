"""Guidance values (what the sequencer asks for this tick) -> attitude target and collective,
through the cascade. Pure."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gcs.control.cascade import (AttitudeTarget, ControlState, Gains, VehicleModel, hover_cascade,
                         planar_velocity_law, position_law, vertical_velocity_law)
from gcs.estimation.estimator import Estimate
from contract.frames import heading_from_ned


@dataclass(frozen=True, slots=True)
class Idle:
    collective: float


@dataclass(frozen=True, slots=True)
class Hover:
    pos_ned_m: np.ndarray
    yaw_rad: float
    tilt_rad: float | None = None      # None: the mission's tilt limit


@dataclass(frozen=True, slots=True)
class Approach:
    """Paper's approach: y, z, forward speed and yaw; z follows the glide line to the pad."""
    y_m: float
    z_m: float
    vx_m_s: float
    vz_ff_m_s: float
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class Flare:
    pitch_cmd_rad: float
    yaw_rad: float
    y_m: float
    z_m: float
    thrust_n: float | None     # None: the vertical loop holds z (open loop, as the paper)


@dataclass(frozen=True, slots=True)
class Land:
    pos_ned_m: np.ndarray
    yaw_rad: float
    descent_m_s: float


@dataclass(frozen=True, slots=True)
class Brake:
    """Abort first step: kill the horizontal velocity at up to ``tilt_rad``, hold altitude ``z_m``."""
    z_m: float
    yaw_rad: float
    tilt_rad: float


@dataclass(frozen=True, slots=True)
class Silent:
    """Send nothing (the vehicle flies its own failsafe)."""


@dataclass(frozen=True, slots=True)
class OpenLoopAttitude:
    """A fixed attitude and collective, flown without any position feedback."""
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    collective: float


@dataclass(frozen=True, slots=True)
class Excite:
    """Identification (gcs/control/excitation.py): the hover cascade about ``pos_ned_m``, a
    velocity command on the axes ``vel_ned_m_s`` gives (NaN: the position law's), and offsets
    added to what the cascade sends (collective, roll and pitch), so that the logged commands
    are the excitation plus the loop's answer to it."""
    pos_ned_m: np.ndarray
    yaw_rad: float
    vel_ned_m_s: tuple[float, float, float] = (np.nan, np.nan, np.nan)
    collective_offset: float = 0.0
    roll_offset_rad: float = 0.0
    pitch_offset_rad: float = 0.0


Guidance = Idle | Hover | Approach | Flare | Land | Brake | Silent | OpenLoopAttitude | Excite


@dataclass(frozen=True, slots=True)
class Reference:
    """What the cascade was asked to track this tick, for the log and its figures: the
    position command and the velocity command the position law (plus feed-forward and
    overrides) produced, NED, m and m/s, shape (3,). NaN on an axis no loop closes on (the
    approach's along-track position, the landing's height, everything in open loop), so a
    plot draws no reference there rather than a made-up one. In the flare the lateral loop
    runs in the heading frame with the measured forward speed as its command: ``vel`` holds
    the position law's NED y (and, open loop, z) output, x is NaN."""
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray


_NAN3 = (np.nan, np.nan, np.nan)
NO_REFERENCE = Reference(np.array(_NAN3), np.array(_NAN3))


def guide(g: Guidance, est: Estimate | None, cs: ControlState, m: VehicleModel, gains: Gains,
          dt_s: float) -> tuple[AttitudeTarget | None, ControlState, Reference]:
    """One control tick: ``(target, state, reference)``. ``target`` is None for Silent guidance
    (send nothing); ``reference`` is what the loops tracked (``Reference``), logged, not flown."""
    if isinstance(g, OpenLoopAttitude):
        return AttitudeTarget(g.collective, g.roll_rad, g.pitch_rad, g.yaw_rad), ControlState(), NO_REFERENCE
    if isinstance(g, Idle) or est is None:
        yaw = est.euler[2] if est is not None else 0.0
        coll = g.collective if isinstance(g, Idle) else m.collective_zero_thrust
        return AttitudeTarget(coll, 0.0, 0.0, yaw), ControlState(), NO_REFERENCE
    roll, pitch, yaw = est.euler
    pos, vel = est.pos_ned_m, est.vel_ned_m_s
    nan = np.nan
    if isinstance(g, Hover):
        gh = gains if g.tilt_rad is None else replace(gains, tilt_max_rad=g.tilt_rad)
        tgt, cs, v_cmd = hover_cascade(pos, vel, roll, pitch, yaw, g.pos_ned_m, g.yaw_rad, cs, m, gh, dt_s)
        return tgt, cs, Reference(np.array(g.pos_ned_m, dtype=float), v_cmd)
    if isinstance(g, Excite):
        over = {a: float(v) for a, v in zip("xyz", g.vel_ned_m_s) if np.isfinite(v)}
        tgt, cs, v_cmd = hover_cascade(pos, vel, roll, pitch, yaw, g.pos_ned_m, g.yaw_rad, cs, m, gains, dt_s,
                                       vel_cmd_override=over or None)
        tgt = replace(tgt, collective=min(1.0, max(0.0, tgt.collective + g.collective_offset)),
                      roll_rad=tgt.roll_rad + g.roll_offset_rad, pitch_rad=tgt.pitch_rad + g.pitch_offset_rad)
        ref_pos = np.array([nan if a in over else float(g.pos_ned_m[i]) for i, a in enumerate("xyz")])
        return tgt, cs, Reference(ref_pos, v_cmd)
    if isinstance(g, Brake):
        target = np.array([pos[0], pos[1], g.z_m])
        tgt, cs, v_cmd = hover_cascade(pos, vel, roll, pitch, yaw, target, g.yaw_rad, cs, m,
                                       replace(gains, tilt_max_rad=g.tilt_rad), dt_s,
                                       vel_cmd_override={"x": 0.0, "y": 0.0})
        return tgt, cs, Reference(np.array([nan, nan, g.z_m]), v_cmd)
    if isinstance(g, Land):
        target = np.array([g.pos_ned_m[0], g.pos_ned_m[1], pos[2]])
        tgt, cs, v_cmd = hover_cascade(pos, vel, roll, pitch, yaw, target, g.yaw_rad, cs, m, gains, dt_s,
                                       vel_cmd_override={"z": g.descent_m_s})
        return tgt, cs, Reference(np.array([g.pos_ned_m[0], g.pos_ned_m[1], nan]), v_cmd)
    if isinstance(g, Approach):
        target = np.array([pos[0], g.y_m, g.z_m])
        tgt, cs, v_cmd = hover_cascade(pos, vel, roll, pitch, yaw, target, g.yaw_rad, cs, m, gains, dt_s,
                                       vel_ff_ned_m_s=np.array([0.0, 0.0, g.vz_ff_m_s]),
                                       vel_cmd_override={"x": g.vx_m_s})
        return tgt, cs, Reference(np.array([nan, g.y_m, g.z_m]), v_cmd)
    if isinstance(g, Flare):
        # Lateral: the usual y loop gives phi. Pitch: the flare's filtered command, directly.
        v_cmd = position_law(pos, np.array([pos[0], g.y_m, g.z_m]), gains)
        uv = heading_from_ned(vel[:2], yaw)
        uv_cmd = np.array([uv[0], heading_from_ned(v_cmd[:2], yaw)[1]])
        _, phi, cs = planar_velocity_law(uv, uv_cmd, cs, m, gains, dt_s)
        if g.thrust_n is not None:   # closed loop: the planner's thrust
            coll = min(1.0, max(0.0, m.collective_from_thrust(g.thrust_n)))
            ref = Reference(np.array([nan, g.y_m, nan]), np.array([nan, v_cmd[1], nan]))
        else:                        # open loop (paper): the vertical loop holds z
            coll, cs = vertical_velocity_law(float(vel[2]), float(v_cmd[2]), phi, g.pitch_cmd_rad, cs, m, gains, dt_s)
            ref = Reference(np.array([nan, g.y_m, g.z_m]), np.array([nan, v_cmd[1], v_cmd[2]]))
        return AttitudeTarget(coll, phi, g.pitch_cmd_rad, g.yaw_rad), cs, ref
    return None, cs, NO_REFERENCE
