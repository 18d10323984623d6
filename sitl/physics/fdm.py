"""JSBSim, behind one small class. The only module that imports jsbsim or sees imperial units."""
from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("JSBSIM_DEBUG", "0")   # read when jsbsim loads: no banner on stdout
import jsbsim  # noqa: E402
import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import dcm_from_euler
from sitl.physics.airframe import HeliParams

FT_M = 0.3048
LBF_N = 4.4482216152605
LBFFT_NM = LBF_N * FT_M
_WGS84_A_M = 6378137.0
_WGS84_E2 = 6.69437999014e-3
_ROOT = Path(__file__).resolve().parent
_TEMPLATE = _ROOT / "aircraft" / "eolo" / "eolo.xml"
CONTACT_NAMES = ("SKID_LF", "SKID_RF", "SKID_LA", "SKID_RA", "ROTOR_HEAD", "ROTOR_FWD",
                 "ROTOR_AFT", "ROTOR_LEFT", "ROTOR_RIGHT", "TAIL")


@dataclass(frozen=True, slots=True)
class Truth:
    """Simulation truth at time ``t_s``: NED position of the CG, NED velocity, attitude
    (``dcm_ned_from_frd``, 3x3, and ZYX Euler angles), FRD body rates."""
    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    dcm_ned_from_frd: np.ndarray
    euler_rad: tuple[float, float, float]   # roll, pitch, yaw
    omega_frd_rad_s: np.ndarray
    accel_ned_m_s2: np.ndarray
    gravity_m_s2: float

    @property
    def rot_ned_from_frd(self) -> Rotation:
        """SciPy view of the attitude, for the non-hot paths (mocap, telemetry)."""
        return Rotation.from_matrix(self.dcm_ned_from_frd)


def aircraft_xml(p: HeliParams) -> str:
    """The JSBSim aircraft file for airframe ``p``: the shipped eolo.xml with its mass, inertia
    and contact points (positions, stiffness, damping, friction) taken from ``p``. JSBSim's
    structural frame is x aft, y right, z up; FRD is x forward, y right, z down."""
    root = ET.parse(_TEMPLATE).getroot()
    mb = root.find("mass_balance")
    mb.find("emptywt").text = repr(p.mass_kg)
    for axis, value in zip(("ixx", "iyy", "izz"), p.inertia_kg_m2):
        mb.find(axis).text = repr(float(value))
    points = p.structure_points_frd_m()
    for c in root.find("ground_reactions"):
        x, y, z = points[c.get("name")]
        loc = c.find("location")
        for k, v in zip(("x", "y", "z"), (-x, y, -z)):
            loc.find(k).text = repr(float(v))
        c.find("spring_coeff").text = repr(p.contact_spring_n_m)
        c.find("damping_coeff").text = repr(p.contact_damping_n_s_m)
        c.find("static_friction").text = repr(p.static_friction)
        c.find("dynamic_friction").text = repr(p.dynamic_friction)
    return ET.tostring(root, encoding="unicode")


class Fdm:
    """A JSBSim instance of airframe ``params`` at a local NED origin, stepping at ``dt_s``."""

    def __init__(self, params: HeliParams = HeliParams(), dt_s: float = 0.001, origin_lat_deg: float = 33.7756,
                 origin_lon_deg: float = -84.3963, start_ned_m=(0.0, 0.0, -0.17),
                 yaw_rad: float = 0.0):
        self.dt_s = dt_s
        jsbsim.FGJSBBase().debug_lvl = 0   # no start-up banner on stdout
        with tempfile.TemporaryDirectory(prefix="sitl-jsbsim-") as root:
            (Path(root) / "aircraft" / "eolo").mkdir(parents=True)
            (Path(root) / "aircraft" / "eolo" / "eolo.xml").write_text(aircraft_xml(params))
            self._f = jsbsim.FGFDMExec(root, None)
            self._f.set_debug_level(0)
            self._f.set_aircraft_path("aircraft")
            if not self._f.load_model("eolo"):
                raise RuntimeError("JSBSim could not load the aircraft file written from the airframe")
        self._f.set_dt(dt_s)
        lat0 = math.radians(origin_lat_deg)
        self._lat0, self._lon0 = lat0, math.radians(origin_lon_deg)
        s2 = math.sin(lat0) ** 2
        self._r_north = _WGS84_A_M * (1 - _WGS84_E2) / (1 - _WGS84_E2 * s2) ** 1.5
        self._r_east = _WGS84_A_M / math.sqrt(1 - _WGS84_E2 * s2) * math.cos(lat0)
        n, e, d = (float(v) for v in start_ned_m)
        f = self._f
        f["ic/terrain-elevation-ft"] = 0.0
        f["ic/lat-geod-rad"] = lat0 + n / self._r_north
        f["ic/long-gc-rad"] = self._lon0 + e / self._r_east
        f["ic/h-agl-ft"] = -d / FT_M
        f["ic/psi-true-rad"] = yaw_rad
        f["ic/u-fps"] = 0.0
        f["ic/v-fps"] = 0.0
        f["ic/w-fps"] = 0.0
        f.run_ic()
        self.n_contacts = len(CONTACT_NAMES)
        # Property nodes, looked up once: the 1 kHz path reads and writes through them.
        node = f.get_property_manager().get_node
        self._wrench_in = tuple(node(k).set_double_value for k in (
            "external_reactions/fx/magnitude", "external_reactions/fy/magnitude", "external_reactions/fz/magnitude",
            "external_reactions/mx/magnitude-lbsft", "external_reactions/my/magnitude-lbsft",
            "external_reactions/mz/magnitude-lbsft"))
        self._state_out = tuple(node(k).get_double_value for k in (
            "simulation/sim-time-sec", "position/lat-geod-rad", "position/long-gc-rad", "position/h-agl-ft",
            "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
            "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
            "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec", "accelerations/gravity-ft_sec2"))
        self._wow = tuple(node(f"contact/unit[{i}]/WOW").get_double_value for i in range(self.n_contacts))
        self._truth = self._read(np.zeros(3))

    def set_wrench(self, force_frd_n, moment_frd_nm) -> None:
        """The external force (N) and moment (N m) at the CG, FRD: any float triples."""
        sx, sy, sz, smx, smy, smz = self._wrench_in
        fx, fy, fz = force_frd_n
        mx, my, mz = moment_frd_nm
        sx(float(fx) / LBF_N)
        sy(float(fy) / LBF_N)
        sz(float(fz) / LBF_N)
        smx(float(mx) / LBFFT_NM)
        smy(float(my) / LBFFT_NM)
        smz(float(mz) / LBFFT_NM)

    def set_hold_down(self, held: bool) -> None:
        """``forces/hold-down``: JSBSim freezes the vehicle (the Velcro bond)."""
        self._f["forces/hold-down"] = 1.0 if held else 0.0

    def step(self) -> None:
        """One JSBSim step; the new state is read once (``truth``), the acceleration from the
        velocity change over the step."""
        self._f.run()
        prev = self._truth.vel_ned_m_s
        self._truth = self._read(prev)

    def _read(self, prev_vel_ned_m_s: np.ndarray) -> Truth:
        t, lat, lon, h_ft, vn, ve, vd, phi, theta, psi, p, q, r, g = [get() for get in self._state_out]
        vel = np.array((vn * FT_M, ve * FT_M, vd * FT_M))
        return Truth(t_s=t, pos_ned_m=np.array(((lat - self._lat0) * self._r_north, (lon - self._lon0) * self._r_east,
                                                -h_ft * FT_M)),
                     vel_ned_m_s=vel, dcm_ned_from_frd=dcm_from_euler(phi, theta, psi), euler_rad=(phi, theta, psi),
                     omega_frd_rad_s=np.array((p, q, r)), accel_ned_m_s2=(vel - prev_vel_ned_m_s) / self.dt_s,
                     gravity_m_s2=g * FT_M)

    def truth(self) -> Truth:
        """The state after the last step (the initial state before the first)."""
        return self._truth

    def specific_force_frd_m_s2(self, truth: Truth) -> np.ndarray:
        """What an accelerometer reads: R^T (a - g). While held down a = 0, so it reads -g (1 g up)."""
        g = np.array([0.0, 0.0, truth.gravity_m_s2])
        return truth.dcm_ned_from_frd.T @ (truth.accel_ned_m_s2 - g)

    def contacts_on_ground(self) -> list[str]:
        """Names of the JSBSim contact points touching the ground, in eolo.xml order."""
        return [name for name, wow in zip(CONTACT_NAMES, self._wow) if wow() > 0.5]


