"""The paper's control cascade as pure functions (docs/control.md derives every sign).

    position P-law with saturation -> inertial-to-heading rotation -> planar velocity loop
    with integrators and dynamic inversion -> (theta_cmd, phi_cmd); vertical velocity loop
    with dynamic inversion -> collective.

Each law is ``(measurement, command, state, gains, dt) -> (output, state)``; integrator
state is passed in and out, never hidden. SI units and radians throughout; NED world,
heading frame (forward u, right v), FRD body.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import GRAVITY_M_S2, heading_from_ned, q_wxyz_from_euler, rotation_from_euler


def sat(x: float) -> float:
    """The paper's SAT: clip to [-1, 1]."""
    return max(-1.0, min(1.0, x))


@dataclass(frozen=True, slots=True)
class VehicleModel:
    """The simplified dynamics the inversion assumes (paper eqs. for u', v', v_z')."""
    mass_kg: float
    collective_zero_thrust: float    # collective at which thrust is zero
    thrust_per_collective_n: float   # k_coll
    drag_u: float                    # k_du >= 0: forward drag force = -k_du |u| u
    drag_v: float                    # k_dv >= 0
    heave_damping: float             # k_zdot >= 0: vertical damping force = -k_zdot v_z

    def collective_from_thrust(self, thrust_n: float) -> float:
        """Paper's T_coll = k_coll delta_coll, with the zero-thrust offset of a real collective."""
        return self.collective_zero_thrust + thrust_n / self.thrust_per_collective_n


@dataclass(frozen=True, slots=True)
class Gains:
    lambda_p: float
    lambda_z: float
    v_max_m_s: float
    vz_max_m_s: float
    lambda_u: float
    lambda_v: float
    ki_u: float
    ki_v: float
    lambda_vz: float
    ki_vz: float
    tilt_max_rad: float
    integrator_max_m_s: float


@dataclass(frozen=True, slots=True)
class ControlState:
    """Integrator states of the velocity loops (m/s), heading frame u/v and NED z."""
    i_u: float = 0.0
    i_v: float = 0.0
    i_vz: float = 0.0


def position_law(pos_ned_m: np.ndarray, pos_cmd_ned_m: np.ndarray, g: Gains) -> np.ndarray:
    """Paper: ``v_cmd = -V_max SAT(lambda (x - x_cmd) / V_max)`` per axis (correct as printed)."""
    e = np.asarray(pos_ned_m, dtype=float) - np.asarray(pos_cmd_ned_m, dtype=float)
    return np.array([
        -g.v_max_m_s * sat(g.lambda_p * e[0] / g.v_max_m_s),
        -g.v_max_m_s * sat(g.lambda_p * e[1] / g.v_max_m_s),
        -g.vz_max_m_s * sat(g.lambda_z * e[2] / g.vz_max_m_s),
    ])


def _integrate(i: float, err: float, ki: float, dt: float, limit: float, freeze: bool) -> float:
    if freeze:
        return i
    return max(-limit, min(limit, i + ki * err * dt))


def planar_velocity_law(uv_m_s: np.ndarray, uv_cmd_m_s: np.ndarray, st: ControlState, m: VehicleModel,
                        g: Gains, dt_s: float) -> tuple[float, float, ControlState]:
    """Planar velocity loop by dynamic inversion; returns ``(theta_cmd, phi_cmd, state)``.

    Desired dynamics (paper eq. des_dyn): ``u' = lambda_u (u_cmd - u + i_u)``,
    ``i_u' = k_iu (u_cmd - u)``, and the same for v.
    Model (paper eq. dynamics, drag written with a positive coefficient):
    ``m u' = -T theta - k_du |u| u`` and ``m v' = T phi - k_dv |v| v`` with ``T = m g``.
    Inverting: ``theta = -(m lambda_u (i_u + u_cmd - u) + k_du |u| u) / T`` and
    ``phi = (m lambda_v (i_v + v_cmd - v) + k_dv |v| v) / T``.
    Anti-windup: an integrator holds while its angle is saturated in the same direction.
    """
    u, v = float(uv_m_s[0]), float(uv_m_s[1])
    uc, vc = float(uv_cmd_m_s[0]), float(uv_cmd_m_s[1])
    thrust = m.mass_kg * GRAVITY_M_S2
    theta = -(m.mass_kg * g.lambda_u * (st.i_u + uc - u) + m.drag_u * abs(u) * u) / thrust
    phi = (m.mass_kg * g.lambda_v * (st.i_v + vc - v) + m.drag_v * abs(v) * v) / thrust
    lim = g.tilt_max_rad
    theta_sat, phi_sat = max(-lim, min(lim, theta)), max(-lim, min(lim, phi))
    i_u = _integrate(st.i_u, uc - u, g.ki_u, dt_s, g.integrator_max_m_s,
                     theta != theta_sat and (uc - u) * -theta > 0)
    i_v = _integrate(st.i_v, vc - v, g.ki_v, dt_s, g.integrator_max_m_s,
                     phi != phi_sat and (vc - v) * phi > 0)
    return theta_sat, phi_sat, ControlState(i_u, i_v, st.i_vz)


def vertical_velocity_law(vz_m_s: float, vz_cmd_m_s: float, roll_rad: float, pitch_rad: float,
                          st: ControlState, m: VehicleModel, g: Gains, dt_s: float,
                          collective_max: float = 1.0) -> tuple[float, ControlState]:
    """Vertical loop; returns ``(collective, state)``. NED: v_z positive down.

    Desired: ``v_z' = lambda_vz (v_z,cmd - v_z + i_vz)``, ``i_vz' = k_ivz (v_z,cmd - v_z)``.
    Model: ``m v_z' = -T cos(theta) cos(phi) + m g - k_zdot v_z``.
    Inverting: ``T = (m g - m lambda_vz (i_vz + v_z,cmd - v_z) - k_zdot v_z) / (cos theta cos phi)``.
    The paper prints ``(i + v_z - v_z,cmd)``: that sign is a typo (it would be positive
    feedback on vertical speed). The tilt factor is floored at cos(75 deg) so the law stays
    finite at the flare's high pitch angles; the collective saturates there instead.
    """
    tilt = max(math.cos(pitch_rad) * math.cos(roll_rad), math.cos(math.radians(75.0)))
    err = vz_cmd_m_s - vz_m_s
    thrust = (m.mass_kg * GRAVITY_M_S2 - m.mass_kg * g.lambda_vz * (st.i_vz + err)
              - m.heave_damping * vz_m_s) / tilt
    unclipped = m.collective_from_thrust(thrust)
    sat_c = max(m.collective_from_thrust(0.0) if thrust < 0.0 else 0.0, min(collective_max, unclipped))
    sat_c = max(0.0, sat_c)
    # more thrust (up) is wanted when err < 0; freeze when saturated in the direction the error pushes
    # (the zero-thrust floor counts as a saturation too)
    freeze = (sat_c != unclipped) and ((err < 0) == (unclipped > sat_c))
    i_vz = _integrate(st.i_vz, err, g.ki_vz, dt_s, g.integrator_max_m_s, freeze)
    return sat_c, ControlState(st.i_u, st.i_v, i_vz)


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """What goes into SET_ATTITUDE_TARGET: attitude (NED from FRD, ZYX Euler angles) and
    collective in [0, 1]."""
    collective: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float

    @property
    def rot_cmd(self) -> Rotation:
        return rotation_from_euler(self.roll_rad, self.pitch_rad, self.yaw_rad)

    @property
    def q_wxyz(self) -> np.ndarray:
        """The attitude as the message carries it (float arithmetic, no SciPy: once a tick)."""
        return q_wxyz_from_euler(self.roll_rad, self.pitch_rad, self.yaw_rad)


def hover_cascade(pos_ned_m, vel_ned_m_s, roll_rad, pitch_rad, yaw_rad, pos_cmd_ned_m, yaw_cmd_rad,
                  st: ControlState, m: VehicleModel, g: Gains, dt_s: float,
                  vel_ff_ned_m_s=None, vel_cmd_override: dict | None = None
                  ) -> tuple[AttitudeTarget, ControlState, np.ndarray]:
    """The whole cascade for hover/approach. ``vel_cmd_override`` replaces commanded velocity
    components by name ('x' for v_x: the paper's direct forward-speed input)."""
    v_cmd = position_law(pos_ned_m, pos_cmd_ned_m, g)
    if vel_ff_ned_m_s is not None:
        v_cmd = v_cmd + np.asarray(vel_ff_ned_m_s)
    if vel_cmd_override:
        for axis, value in vel_cmd_override.items():
            v_cmd["xyz".index(axis)] = value
    uv_cmd = heading_from_ned(v_cmd[:2], yaw_rad)
    uv = heading_from_ned(vel_ned_m_s[:2], yaw_rad)
    theta, phi, st = planar_velocity_law(uv, uv_cmd, st, m, g, dt_s)
    coll, st = vertical_velocity_law(float(vel_ned_m_s[2]), float(v_cmd[2]), roll_rad, pitch_rad, st, m, g, dt_s)
    return AttitudeTarget(coll, phi, theta, yaw_cmd_rad), st, v_cmd


def first_order(y: float, target: float, tau_s: float, dt_s: float) -> float:
    """Discrete first-order low-pass (exact for a constant input over dt): the flare pitch filter."""
    return target + (y - target) * math.exp(-dt_s / tau_s)
