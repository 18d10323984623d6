"""Mission files: YAML in, a validated, immutable ``Mission`` out.

A mission is what an operator knows: the hover point, the surveyed pad pose, the corridor,
the approach, flare and abort, the gains and limits, and the vehicle file of the helicopter
flown (gcs/mission/vehiclefile.py). What is *true* of the world (where the pad really is, the
real airframe, mocap noise, faults) is the SITL's world file, which the ground station never
reads; a world key in a mission is refused.

Every key, its unit and its default are listed in ``SCHEMA`` below and documented in
docs/missions.md. A bad file raises :class:`MissionError` naming the file, the key and the
reason; nothing downstream (no process, no arming) starts before a mission has loaded.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from contract.schema import WORLD_KEYS, F, FileError, check_section, freeze, load_yaml
from gcs.control.corridor import Corridor
from gcs.estimation.approach_frame import ApproachFrame
from gcs.estimation.extnav import DEFAULT_ORIGIN
from gcs.control.excitation import ExciteParams, reach_ned_m
from gcs.mission.checks import SURVEY_TOL_DEG, SURVEY_TOL_M, approach_problem, outside_reason, start_problem
from gcs.mission.vehiclefile import Vehicle, load_vehicle


class MissionError(FileError):
    """A mission (or the vehicle file it names) that cannot be flown: ``file: key: reason``."""


SCHEMA: dict[str, Any] = {
    "name": F("str", doc="mission name, used in logs and the summary"),
    "start_ned_m": F("vec3", [0.0, 0.0, 0.0], unit="m", doc="take-off point, on the floor (z = 0, within 5 cm) inside the corridor"),
    "vehicle": F("str", doc="path of the vehicle file (vehicles/*.yaml), relative to the mission file"),
    "hover": {
        "position_ned_m": F("vec3", unit="m", doc="hover point, NED; z negative is up"),
        "yaw_deg": F("float", None, -180.0, 180.0, "deg",
                     "heading while hovering; with a pad, its heading (the approach faces the pad), else 0"),
        "hold_s": F("float", 5.0, 0.0, 600.0, "s", "time to hold the hover point before the next phase"),
        "tolerance_m": F("float", 0.15, 0.01, 2.0, "m", "distance that counts as arrived"),
    },
    "pad": {
        "center_ned_m": F("vec3", unit="m", doc="nominal pad centre, NED (mocap measures the real one)"),
        "pitch_deg": F("float", lo=0.0, hi=90.0, unit="deg", doc="pad pitch, facing the approach"),
        "yaw_deg": F("float", 0.0, -180.0, 180.0, "deg",
                     "pad heading: the approach's, the way a vehicle sitting on the pad faces (0: the approach flies north)"),
        "size_m": F("float", 1.2, 0.3, 5.0, "m", "side of the square plate"),
        "survey_tolerance_m": F("float", SURVEY_TOL_M, 0.01, 10.0, "m",
                                "before the approach: a measured pad centre farther than this from the survey is refused"),
        "survey_tolerance_deg": F("float", SURVEY_TOL_DEG, 0.1, 90.0, "deg",
                                  "before the approach: a measured pad pitch or heading farther than this from the survey is refused"),
    },
    "corridor": {
        "x_min_m": F("float", -1.0, -100.0, 100.0, "m",
                     "corridor start: along the pad heading from the origin (north for heading 0)"),
        "x_max_m": F("float", 5.0, -100.0, 100.0, "m", "corridor end, along the pad heading"),
        "half_width_start_m": F("float", 0.5, 0.05, 50.0, "m", "half width at x_min (paper: 1 m wide)"),
        "half_width_end_m": F("float", 1.5, 0.05, 50.0, "m", "half width at x_max (paper: > 3 m wide)"),
        "ceiling_m": F("float", 3.0, 0.5, 100.0, "m", "maximum altitude above the ground"),
    },
    "approach": {
        "speed_m_s": F("float", 1.5, 0.1, 5.0, "m/s", "forward speed during the approach"),
        "x_switch_m": F("float", None, -100.0, 100.0, "m", "fixed flare switch (open loop); omit for the online switch"),
        "glide_deg": F("float", None, 0.0, 80.0, "deg", "approach path angle below the horizon; default min(90 - pad pitch, 45)"),
    },
    "flare": {
        "mode": F(("closed_loop", "open_loop"), "closed_loop", doc="closed_loop uses the measured pad pose online"),
        "pitch_time_constant_s": F("float", 0.12, 0.02, 2.0, "s", "first-order low-pass on the pitch step"),
        "max_duration_s": F("float", 1.5, 0.2, 10.0, "s", "flare time after which the abort runs anyway"),
        "probe_step_deg": F("float", 0.0, 0.0, 25.0, "deg", "the response probe's pitch doublet before the approach, "
                            "about the hover pitch (0: no probe; closed loop only)"),
        "probe_step_s": F("float", 0.3, 0.1, 1.0, "s", "each half of the probe's doublet"),
    },
    "abort": {
        "recover_position_ned_m": F("vec3", None, unit="m", doc="recovery hover point (default: the hover point)"),
    },
    "excite": {   # optional: an identification mission for gcs identify (its keys: docs/missions.md)
        "collective_step": F("float", 0.06, 0.0, 0.3, doc="collective doublets: the offset added to the vertical loop's collective"),
        "collective_step_s": F("float", 0.5, 0.05, 5.0, "s", "each half of a collective doublet"),
        "climb_m_s": F("float", 0.5, 0.0, 2.0, "m/s", "climb and descent steps: the vertical speed command"),
        "climb_s": F("float", 1.0, 0.1, 10.0, "s", "each vertical speed step"),
        "speed_m_s": F("float", 2.0, 0.1, 5.0, "m/s", "speed legs: the velocity command, forward and back, right and left"),
        "leg_m": F("float", 2.0, 0.1, 20.0, "m", "the legs run between the hover point -leg_m and +leg_m along the axis"),
        "attitude_step_deg": F("float", 12.0, 0.0, 30.0, "deg", "pitch and roll doublets: the offset added to the cascade's attitude"),
        "attitude_step_s": F("float", 0.3, 0.05, 2.0, "s", "each half of an attitude doublet"),
        "settle_s": F("float", 2.0, 0.5, 20.0, "s", "the hover held after each step"),
    },
    "gains": {
        "lambda_p": F("float", 1.2, 0.01, 20.0, "1/s", "position loop bandwidth (x, y)"),
        "lambda_z": F("float", 1.5, 0.01, 20.0, "1/s", "position loop bandwidth (z)"),
        "v_max_m_s": F("float", 1.0, 0.05, 10.0, "m/s", "horizontal speed saturation"),
        "vz_max_m_s": F("float", 0.8, 0.05, 10.0, "m/s", "vertical speed saturation"),
        "lambda_u": F("float", 2.5, 0.01, 50.0, "1/s", "forward velocity loop"),
        "lambda_v": F("float", 2.5, 0.01, 50.0, "1/s", "lateral velocity loop"),
        "ki_u": F("float", 0.6, 0.0, 50.0, "1/s", "forward velocity integrator"),
        "ki_v": F("float", 0.6, 0.0, 50.0, "1/s", "lateral velocity integrator"),
        "lambda_vz": F("float", 3.0, 0.01, 50.0, "1/s", "vertical velocity loop"),
        "ki_vz": F("float", 1.0, 0.0, 50.0, "1/s", "vertical velocity integrator"),
    },
    "limits": {
        "tilt_max_deg": F("float", 30.0, 1.0, 60.0, "deg", "roll/pitch command limit outside the flare"),
        "integrator_max_m_s": F("float", 1.0, 0.0, 10.0, "m/s", "velocity integrator clamp"),
        "takeoff_timeout_s": F("float", 20.0, 1.0, 600.0, "s", "time allowed to reach the hover point"),
        "preflight_timeout_s": F("float", 30.0, 1.0, 600.0, "s", "time allowed for the preflight checks to pass"),
        "mocap_timeout_s": F("float", 0.25, 0.01, 5.0, "s",
                             "age after which the vehicle pose is stale (mocap lost); younger, a late pose is dead-reckoned"),
        "mocap_min_rate_hz": F("float", 50.0, 1.0, 1000.0, "Hz", "preflight: the vehicle pose must arrive at least this often"),
        "battery_reserve_v": F("float", 10.8, 0.0, 100.0, "V", "no landing attempt, and abort, below this battery voltage"),
    },
    "extnav": {
        "enabled": F("bool", True, doc="forward the helicopter's pose to the autopilot's estimator (VISION_POSITION_ESTIMATE)"),
        "rate_hz": F("float", 30.0, 1.0, 50.0, "Hz",
                     "forwarding rate, decimated from the mocap's; ArduPilot's EKF3 fuses at most 50 Hz"),
        "position_sigma_m": F("float", 0.01, 0.0001, 10.0, "m", "position standard deviation sent in the covariance"),
        "attitude_sigma_deg": F("float", 1.0, 0.01, 90.0, "deg", "attitude standard deviation sent in the covariance"),
        "origin_lat_deg": F("float", DEFAULT_ORIGIN[0], -90.0, 90.0, "deg", "EKF origin latitude (SET_GPS_GLOBAL_ORIGIN)"),
        "origin_lon_deg": F("float", DEFAULT_ORIGIN[1], -180.0, 180.0, "deg", "EKF origin longitude"),
        "origin_alt_m": F("float", DEFAULT_ORIGIN[2], -1000.0, 10000.0, "m", "EKF origin altitude above mean sea level"),
    },
    "mocap_lab": {
        "heli_body": F("str", "heli", doc="the helicopter's rigid-body name in the lab's mocap system"),
        "pad_body": F("str", "pad", doc="the pad's rigid-body name in the lab's mocap system"),
        "axes": F(("auto", "z_up", "y_up", "enu", "ned"), "auto",
                  doc="the axes the system streams in (contract/mocap_axes.py); auto: the system's default "
                      "(vicon, qualisys, vrpn: z_up; optitrack: y_up)"),
        "origin_ned_m": F("vec3", [0.0, 0.0, 0.0], unit="m", doc="the lab origin, in the mission's NED"),
        "heading_offset_deg": F("float", 0.0, -180.0, 180.0, "deg",
                                "the lab's axes turned clockwise (seen from above) from their nominal alignment "
                                "(z_up, y_up: x north; enu: x east)"),
        "latency_s": F("float", 0.0, 0.0, 0.5, "s",
                       "the system's capture-to-arrival latency: a pose's capture time is its arrival less this "
                       "(the motioncapture client reports no capture time)"),
    },
}

OPTIONAL_SECTIONS = ("pad", "excite")


_WORLD_ONLY = sorted(WORLD_KEYS - set(SCHEMA))
ELSEWHERE = MappingProxyType({k: "is a world key: the truth of a simulated world goes in a world file for the SITL "
                                 "(worlds/*.yaml, `gcs run --world`); the ground station never reads it" for k in _WORLD_ONLY} |
                             {"sim": "is a world key (the old `sim` section): put it in a world file for the SITL "
                                     "(worlds/*.yaml, `gcs run --world`); the ground station never reads it"})


@dataclass(frozen=True, slots=True)
class Mission:
    file: str
    raw_text: str
    data: MappingProxyType
    vehicle: Vehicle

    @property
    def name(self) -> str:
        return self.data["name"]

    def get(self, section: str, key: str):
        return self.data[section][key]

    def section(self, name: str):
        return self.data[name]

    @property
    def has_pad(self) -> bool:
        return self.data["pad"] is not None

    @property
    def has_excite(self) -> bool:
        return self.data["excite"] is not None

    @property
    def frame(self) -> ApproachFrame:
        """The approach frame the ground station flies this mission in (``approach_frame_of``)."""
        return approach_frame_of(self.data)

    @property
    def hover_yaw_rad(self) -> float:
        """The hover heading, lab NED (``hover_yaw_rad``)."""
        return hover_yaw_rad(self.data)


def approach_frame_of(d) -> ApproachFrame:
    """The frame the mission's corridor is given in and the ground station flies in
    (gcs.estimation.approach_frame): turned by the pad's surveyed heading; the lab's NED
    without a pad."""
    return ApproachFrame(0.0 if d["pad"] is None else math.radians(d["pad"]["yaw_deg"]))


def hover_yaw_rad(d) -> float:
    """The hover heading, lab NED: the mission's, else the pad's, else 0."""
    y = d["hover"]["yaw_deg"]
    return math.radians(y if y is not None else 0.0 if d["pad"] is None else d["pad"]["yaw_deg"])


def corridor_of(d: dict) -> Corridor:
    c = d["corridor"]
    return Corridor(c["x_min_m"], c["x_max_m"], c["half_width_start_m"], c["half_width_end_m"], c["ceiling_m"])


def excite_params(e) -> ExciteParams:
    """The ``excite`` section in SI units."""
    return ExciteParams(e["collective_step"], e["collective_step_s"], e["climb_m_s"], e["climb_s"], e["speed_m_s"],
                        e["leg_m"], math.radians(e["attitude_step_deg"]), e["attitude_step_s"], e["settle_s"])


def _physics(file: str, d: dict) -> None:
    """Cross-field checks: things that are each in range but impossible together."""
    c = d["corridor"]
    if c["x_max_m"] <= c["x_min_m"]:
        raise MissionError(file, "corridor.x_max_m", "must be greater than corridor.x_min_m")
    corridor, frame = corridor_of(d), approach_frame_of(d)

    def inside(p, key):
        why = outside_reason(corridor, frame.vec_in(p))
        if why is not None:
            raise MissionError(file, key, why)

    p = start_problem(corridor, frame.vec_in(d["start_ned_m"]))
    if p is not None:
        raise MissionError(file, p.key, p.reason)
    if d["pad"] is not None and d["hover"]["yaw_deg"] is not None:
        off = math.degrees(frame.yaw_in(math.radians(d["hover"]["yaw_deg"])))
        if abs(off) > 5.0:
            raise MissionError(file, "hover.yaw_deg", f"is {off:+.1f} deg from pad.yaw_deg: the approach flies facing "
                                                      "the pad (omit hover.yaw_deg to use the pad's heading)")
    inside(d["hover"]["position_ned_m"], "hover.position_ned_m")
    if d["abort"]["recover_position_ned_m"] is not None:
        inside(d["abort"]["recover_position_ned_m"], "abort.recover_position_ned_m")
    if d["hover"]["position_ned_m"][2] > -0.3:
        raise MissionError(file, "hover.position_ned_m", "hover altitude must be at least 0.3 m")
    if d["excite"] is not None:
        if d["pad"] is not None:
            raise MissionError(file, "excite", "an identification mission has no pad: fly the excitation, then land")
        hv = d["hover"]
        for point in reach_ned_m(np.array(hv["position_ned_m"]), hover_yaw_rad(d), excite_params(d["excite"])):
            why = outside_reason(corridor, point)
            if why is not None:
                raise MissionError(file, "excite.leg_m", f"the excitation flies to {np.round(point, 2).tolist()}: {why}")
    if d["flare"]["probe_step_deg"] > 0.0 and (d["pad"] is None or d["flare"]["mode"] != "closed_loop"):
        raise MissionError(file, "flare.probe_step_deg", "the response probe serves the closed-loop flare: "
                                                         "a landing mission with flare.mode closed_loop")
    if d["pad"] is not None:
        p = d["pad"]
        inside(p["center_ned_m"], "pad.center_ned_m")
        a = math.radians(p["pitch_deg"])
        low_edge_alt = -p["center_ned_m"][2] - 0.5 * p["size_m"] * math.sin(a)
        if low_edge_alt < 0.0:
            raise MissionError(file, "pad.center_ned_m",
                               f"the pad's lower edge would be {-low_edge_alt:.2f} m below the ground")
        if frame.vec_in(p["center_ned_m"])[0] <= frame.vec_in(d["hover"]["position_ned_m"])[0]:
            raise MissionError(file, "pad.center_ned_m", "the pad must be ahead of the hover point along the approach "
                                                         "(pad.yaw_deg: its heading)")
    x = d["extnav"]
    if x["origin_lat_deg"] == 0.0 and x["origin_lon_deg"] == 0.0:
        # 0, 0 is what an unset origin reads (ArduPilot refuses an all-zero location, Location::is_zero)
        raise MissionError(file, "extnav.origin_lat_deg", "an EKF origin at 0, 0 is the unset value: give the lab's position")


def _reach(file: str, d: dict, vehicle: Vehicle) -> None:
    """Cross-field checks that need the vehicle file (the skid depth puts the touchdown point):
    the approach from the hover point reaches the surveyed pad inside the corridor
    (``gcs.mission.checks.approach_problem``)."""
    if d["pad"] is None:
        return
    glide = d["approach"]["glide_deg"]
    frame = approach_frame_of(d)
    p = approach_problem(corridor_of(d), frame.vec_in(d["hover"]["position_ned_m"]), frame.vec_in(d["pad"]["center_ned_m"]),
                         math.radians(d["pad"]["pitch_deg"]), vehicle.skid_depth_m,
                         None if glide is None else math.radians(glide))
    if p is not None:
        raise MissionError(file, p.key, p.reason)


def load_mission(path: str | Path) -> Mission:
    file = str(path)
    try:
        text, raw = load_yaml(path, "mission")
        if isinstance(raw.get("vehicle"), dict):
            raise MissionError(file, "vehicle", "must be the path of a vehicle file (e.g. ../vehicles/eolo-pro.yaml); "
                                                "the vehicle's constants live in that file")
        d = check_section(file, "", SCHEMA, raw, OPTIONAL_SECTIONS, ELSEWHERE)
    except FileError as e:
        raise MissionError(e.file, e.key, e.reason) from None
    _physics(file, d)
    vpath = Path(d["vehicle"])
    if not vpath.is_absolute():
        vpath = Path(path).parent / vpath
    try:
        vehicle = load_vehicle(vpath)
    except FileError as e:
        if e.key == "<file>":
            raise MissionError(file, "vehicle", f"vehicle file {vpath}: {e.reason}") from None
        raise MissionError(e.file, e.key, f"{e.reason} (the vehicle file of {file})") from None
    _reach(file, d, vehicle)
    return Mission(file=file, raw_text=text, data=freeze(d), vehicle=vehicle)


def vec(v) -> np.ndarray:
    return np.array(v, dtype=float)
