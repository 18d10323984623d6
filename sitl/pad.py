"""The inclined Velcro landing pad: geometry, penalty contact and the bond rule. Pure functions.

Pad frame: the plate is square (``size_m``), centred at ``center_ned_m``, pitched by
``pitch_rad`` about the east axis so that its surface faces an aircraft approaching
from the south (flying north, +x). Its outward normal is
``n = (-sin a, 0, -cos a)`` (NED): straight up for a flat pad, facing south for a wall.
A vehicle sits on it with body pitch ``+a`` (nose up) and its body z axis along ``-n``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from gcs.frames import rotation_from_euler


@dataclass(frozen=True, slots=True)
class PadGeometry:
    center_ned_m: np.ndarray
    pitch_rad: float
    size_m: float = 1.2

    @property
    def normal_ned(self) -> np.ndarray:
        a = self.pitch_rad
        return np.array([-math.sin(a), 0.0, -math.cos(a)])

    @property
    def upslope_ned(self) -> np.ndarray:
        """Unit vector in the plate, pointing up the slope (away from the approach for a wall)."""
        a = self.pitch_rad
        return np.array([math.cos(a), 0.0, -math.sin(a)])

    @property
    def lateral_ned(self) -> np.ndarray:
        return np.array([0.0, 1.0, 0.0])

    @property
    def rotation(self) -> Rotation:
        """Attitude of a vehicle sitting on the pad with heading north: R_ned_from_frd."""
        return rotation_from_euler(0.0, self.pitch_rad, 0.0)

    def to_pad(self, p_ned: np.ndarray) -> np.ndarray:
        """(upslope, lateral, height above surface) of a point, metres."""
        d = np.asarray(p_ned) - self.center_ned_m
        return np.array([d @ self.upslope_ned, d @ self.lateral_ned, d @ self.normal_ned])


@dataclass(frozen=True, slots=True)
class BondLimits:
    """The Velcro rule: a touchdown inside all of these bonds (docs/model.md, "Pad contact")."""
    normal_speed_m_s: float = 1.5
    tangential_speed_m_s: float = 1.0
    body_rate_rad_s: float = 2.5
    alignment_rad: float = math.radians(12.0)
    skids_in_contact: int = 3


@dataclass(frozen=True, slots=True)
class ContactParams:
    stiffness_n_m: float = 3000.0
    damping_n_s_m: float = 40.0
    friction: float = 0.6
    crash_normal_speed_m_s: float = 3.0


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


def alignment_rad(pad: PadGeometry, rot_ned_from_frd: Rotation) -> float:
    """Angle between the body z axis and the pad's inward normal -n."""
    z_body = rot_ned_from_frd.apply([0.0, 0.0, 1.0])
    return float(math.acos(max(-1.0, min(1.0, float(-pad.normal_ned @ z_body)))))


def pad_contacts(pad: PadGeometry, pos_ned_m, vel_ned_m_s, rot: Rotation, omega_frd_rad_s,
                 points_frd_m: dict[str, np.ndarray], p: ContactParams
                 ) -> tuple[np.ndarray, np.ndarray, list[PointContact]]:
    """Penalty contact of the named body points against the plate.

    Returns ``(force_frd_n, moment_frd_nm, contacts)`` about the CG. A point touches when it
    is behind the surface by less than 0.1 m (the plate's thickness budget) and inside the
    plate's square.
    """
    n = pad.normal_ned
    half = 0.5 * pad.size_m
    rinv = rot.inv()
    omega_ned = rot.apply(omega_frd_rad_s)
    force_ned_total = np.zeros(3)
    moment_frd = np.zeros(3)
    contacts: list[PointContact] = []
    for name, r_frd in points_frd_m.items():
        r_ned = rot.apply(r_frd)
        pt = np.asarray(pos_ned_m) + r_ned
        s_up, s_lat, h = pad.to_pad(pt)
        if h >= 0.0 or h < -0.1 or abs(s_up) > half or abs(s_lat) > half:
            continue
        v_pt = np.asarray(vel_ned_m_s) + np.cross(omega_ned, r_ned)
        v_n = float(v_pt @ n)
        v_t = v_pt - v_n * n
        fn = max(0.0, p.stiffness_n_m * (-h) - p.damping_n_s_m * v_n)
        vt_mag = float(np.linalg.norm(v_t))
        f_ned = fn * n
        if vt_mag > 1e-6:
            f_ned = f_ned - min(p.friction * fn, 50.0 * vt_mag) * v_t / vt_mag
        force_ned_total += f_ned
        moment_frd += np.cross(r_frd, rinv.apply(f_ned))
        contacts.append(PointContact(name, -h, -v_n, vt_mag))
    return rinv.apply(force_ned_total), moment_frd, contacts


def touchdown_state(pad: PadGeometry, pos_ned_m, vel_ned_m_s, rot: Rotation, omega_frd_rad_s,
                    contacts: list[PointContact], skid_names) -> TouchdownState:
    n = pad.normal_ned
    v = np.asarray(vel_ned_m_s)
    v_n = float(-(v @ n))
    v_t = float(np.linalg.norm(v + v_n * n))
    return TouchdownState(
        normal_speed_m_s=v_n,
        tangential_speed_m_s=v_t,
        body_rate_rad_s=float(np.linalg.norm(omega_frd_rad_s)),
        alignment_rad=alignment_rad(pad, rot),
        skids_in_contact=sum(1 for c in contacts if c.name in skid_names),
        pos_pad_m=pad.to_pad(pos_ned_m),
    )


def bond_verdict(td: TouchdownState, lim: BondLimits) -> list[str]:
    """Reasons the Velcro does *not* bond; an empty list means it bonds."""
    why = []
    if td.skids_in_contact < lim.skids_in_contact:
        why.append(f"skids {td.skids_in_contact}/{lim.skids_in_contact}")
    if td.normal_speed_m_s > lim.normal_speed_m_s:
        why.append(f"normal speed {td.normal_speed_m_s:.2f} m/s")
    if td.tangential_speed_m_s > lim.tangential_speed_m_s:
        why.append(f"tangential speed {td.tangential_speed_m_s:.2f} m/s")
    if td.body_rate_rad_s > lim.body_rate_rad_s:
        why.append(f"body rate {td.body_rate_rad_s:.2f} rad/s")
    if td.alignment_rad > lim.alignment_rad:
        why.append(f"alignment {math.degrees(td.alignment_rad):.1f} deg")
    return why
