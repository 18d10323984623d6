"""The inclined Velcro landing pad: geometry, penalty contact and the bond rule. Pure functions.

Pad frame: the plate is square (``size_m``), centred at ``center_ned_m``, pitched by
``pitch_rad`` and turned to heading ``yaw_rad`` so that its surface faces an aircraft
approaching along that heading: a vehicle sitting on it has attitude (roll 0, pitch ``a``,
yaw ``psi``), its body z axis along ``-n``. Its outward normal is
``n = (-sin a cos psi, -sin a sin psi, -cos a)`` (NED): straight up for a flat pad; for
``psi = 0`` (the paper's pad) a wall faces south and the approach flies north (+x).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import dcm_from_euler, q_wxyz_from_euler, rotation_from_euler


PAD_DEPTH_M = 0.1     # a body point this far behind the plate's surface still touches it (its thickness budget)


@dataclass(frozen=True, slots=True)
class PadGeometry:
    center_ned_m: np.ndarray
    pitch_rad: float
    size_m: float = 1.2
    yaw_rad: float = 0.0     # the approach's heading: a vehicle sitting on the pad faces this way

    @property
    def dcm(self) -> np.ndarray:
        """R_ned_from_frd of a vehicle sitting on the pad, facing along it: its columns are the
        pad's axes (upslope, lateral, -normal)."""
        return dcm_from_euler(0.0, self.pitch_rad, self.yaw_rad)

    @property
    def normal_ned(self) -> np.ndarray:
        return -self.dcm[:, 2]

    @property
    def upslope_ned(self) -> np.ndarray:
        """Unit vector in the plate, pointing up the slope (away from the approach for a wall)."""
        return self.dcm[:, 0]

    @property
    def lateral_ned(self) -> np.ndarray:
        """Unit vector in the plate, level, to the right of a vehicle sitting on it."""
        return self.dcm[:, 1]

    @property
    def rotation(self) -> Rotation:
        """Attitude of a vehicle sitting on the pad, facing along it: R_ned_from_frd."""
        return rotation_from_euler(0.0, self.pitch_rad, self.yaw_rad)

    @property
    def q_wxyz(self) -> np.ndarray:
        """The same attitude as a (w, x, y, z) quaternion, in float arithmetic (the mocap's pad pose)."""
        return q_wxyz_from_euler(0.0, self.pitch_rad, self.yaw_rad)

    def to_pad(self, p_ned: np.ndarray) -> np.ndarray:
        """(upslope, lateral, height above surface) of a point, metres."""
        d = np.asarray(p_ned) - self.center_ned_m
        return np.array([d @ self.upslope_ned, d @ self.lateral_ned, d @ self.normal_ned])


@dataclass(frozen=True, slots=True)
class BondLimits:
    """The Velcro rule, judged once per touch (docs/model.md, "Bond rule"): the first
    contact's normal and tangential speed, body rate and misalignment inside these limits,
    and the skids seated on the plate (``skids_in_contact`` skid ends touching at once)
    within ``engagement_window_s`` of the first contact, without losing contact."""
    normal_speed_m_s: float = 1.5
    tangential_speed_m_s: float = 1.0
    body_rate_rad_s: float = 2.5
    alignment_rad: float = math.radians(30.0)
    skids_in_contact: int = 4
    engagement_window_s: float = 0.21      # seating_time_s(HeliParams(), alignment_rad), rounded


@dataclass(frozen=True, slots=True)
class ContactParams:
    """The skid contact, the same constants as the floor's JSBSim contacts (``from_airframe``)."""
    stiffness_n_m: float = 1500.0
    damping_n_s_m: float = 40.0
    static_friction: float = 0.8
    dynamic_friction: float = 0.5
    crash_normal_speed_m_s: float = 3.0

    @classmethod
    def from_airframe(cls, p) -> "ContactParams":
        return cls(p.contact_spring_n_m, p.contact_damping_n_s_m, p.static_friction, p.dynamic_friction)


def seating_time_s(p, misalignment_rad: float) -> float:
    """Time for a vehicle touching with one pair of skid ends to pivot onto the plate under its
    weight alone (rotor thrust off, from rest): theta = (1/2) alpha t^2 with
    alpha = m g l / (I_yy + m r^2), l the CG's lever (half the skid length), r the CG's distance
    from the pivot line. ``p``: HeliParams."""
    lx, lz = p.skid_half_length_m, p.skid_depth_m
    i_pivot = p.inertia_kg_m2[1] + p.mass_kg * (lx * lx + lz * lz)
    alpha = p.mass_kg * 9.80665 * lx / i_pivot
    return math.sqrt(2.0 * misalignment_rad / alpha)


@dataclass(frozen=True, slots=True)
class PointContact:
    name: str
    depth_m: float           # penetration, positive inside the plate
    normal_speed_m_s: float  # towards the plate, positive closing
    tangential_speed_m_s: float


@dataclass(frozen=True, slots=True)
class TouchdownState:
    normal_speed_m_s: float
    tangential_speed_m_s: float
    body_rate_rad_s: float
    alignment_rad: float
    skids_in_contact: int
    pos_pad_m: np.ndarray = field(default_factory=lambda: np.zeros(3))


def alignment_rad(pad: PadGeometry, dcm_ned_from_frd: np.ndarray) -> float:
    """Angle between the body z axis and the pad's inward normal -n."""
    z_body = dcm_ned_from_frd[:, 2]
    return float(math.acos(max(-1.0, min(1.0, float(-pad.normal_ned @ z_body)))))


def pad_contacts(pad: PadGeometry, pos_ned_m, vel_ned_m_s, dcm: np.ndarray, omega_frd_rad_s,
                 points_frd_m: dict[str, np.ndarray], p: ContactParams
                 ) -> tuple[np.ndarray, np.ndarray, list[PointContact]]:
    """Penalty contact of the named body points against the plate (vectorised over points).

    Returns ``(force_frd_n, moment_frd_nm, contacts)`` about the CG. A point touches when it
    is behind the surface by less than ``PAD_DEPTH_M`` and inside the
    plate's square. Normal force: spring-damper, pushing only; friction: Coulomb, smoothed
    near zero slip (a 50 N s/m viscous stick up to the static limit, the dynamic one beyond).
    """
    names = list(points_frd_m)
    r_frd = np.array([points_frd_m[k] for k in names])            # (N, 3)
    r_ned = r_frd @ dcm.T
    d = np.asarray(pos_ned_m) + r_ned - pad.center_ned_m
    n, up, lat = pad.normal_ned, pad.upslope_ned, pad.lateral_ned
    h, s_up, s_lat = d @ n, d @ up, d @ lat
    half = 0.5 * pad.size_m
    touching = (h < 0.0) & (h > -PAD_DEPTH_M) & (np.abs(s_up) <= half) & (np.abs(s_lat) <= half)
    if not touching.any():
        return np.zeros(3), np.zeros(3), []
    idx = np.nonzero(touching)[0]
    omega_ned = dcm @ np.asarray(omega_frd_rad_s)
    v_pt = np.asarray(vel_ned_m_s) + np.cross(omega_ned, r_ned[idx])
    v_n = v_pt @ n
    v_t = v_pt - v_n[:, None] * n
    fn = np.maximum(0.0, p.stiffness_n_m * (-h[idx]) - p.damping_n_s_m * v_n)
    vt_mag = np.linalg.norm(v_t, axis=1)
    stick = 50.0 * vt_mag
    f_t = np.where(stick <= p.static_friction * fn, stick, p.dynamic_friction * fn)
    f_fric = f_t / np.maximum(vt_mag, 1e-9)
    f_ned = fn[:, None] * n - f_fric[:, None] * v_t
    f_frd = f_ned @ dcm
    moment = np.cross(r_frd[idx], f_frd).sum(axis=0)
    contacts = [PointContact(names[i], float(-h[i]), float(-v_n[j]), float(vt_mag[j])) for j, i in enumerate(idx)]
    return f_frd.sum(axis=0), moment, contacts


def touchdown_state(pad: PadGeometry, pos_ned_m, vel_ned_m_s, dcm: np.ndarray, omega_frd_rad_s,
                    contacts: list[PointContact], skid_names) -> TouchdownState:
    n = pad.normal_ned
    v = np.asarray(vel_ned_m_s)
    v_n = float(-(v @ n))
    v_t = float(np.linalg.norm(v + v_n * n))
    return TouchdownState(
        normal_speed_m_s=v_n,
        tangential_speed_m_s=v_t,
        body_rate_rad_s=float(np.linalg.norm(omega_frd_rad_s)),
        alignment_rad=alignment_rad(pad, dcm),
        skids_in_contact=sum(1 for c in contacts if c.name in skid_names),
        pos_pad_m=pad.to_pad(pos_ned_m),
    )


def bond_verdict(td: TouchdownState, lim: BondLimits, seated: bool = True) -> list[str]:
    """Reasons the Velcro does *not* bond a touch whose first contact was ``td``; ``seated``:
    the skids seated within the engagement window. An empty list means it bonds."""
    why = []
    if not seated:
        why.append(f"skids not seated ({lim.skids_in_contact} ends) within {lim.engagement_window_s:.2f} s")
    if td.normal_speed_m_s > lim.normal_speed_m_s:
        why.append(f"normal speed {td.normal_speed_m_s:.2f} m/s")
    if td.tangential_speed_m_s > lim.tangential_speed_m_s:
        why.append(f"tangential speed {td.tangential_speed_m_s:.2f} m/s")
    if td.body_rate_rad_s > lim.body_rate_rad_s:
        why.append(f"body rate {td.body_rate_rad_s:.2f} rad/s")
    if td.alignment_rad > lim.alignment_rad:
        why.append(f"alignment {math.degrees(td.alignment_rad):.1f} deg")
    return why
