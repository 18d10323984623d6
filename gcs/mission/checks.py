"""Can this mission be flown from where it starts, to the pad where it is? Pure geometry (SI, in
the approach frame: gcs.estimation.approach_frame; x along the approach).

The same rules judge the mission's survey when the mission file is loaded
(``gcs.mission.missionfile``: a refused file, exit 2, nothing armed) and the pad that mocap
measures before the approach (``measured_pad_problem``: the sequencer refuses the approach).
Each check returns None when the rule holds, else a ``Problem`` naming the mission key a
change of which would fix it and the reason, in the words of an error message.

The geometry is the approach as the sequencer flies it (``gcs.mission.sequencer._approach``):
from the hover point the vehicle moves onto the pad's approach line, at the pad's y and at the
glide line's altitude (``gcs.control.approach.glide_z``, through the touchdown point
``gcs.estimation.pad_frame.touchdown_point``), and follows it along x to the touchdown point.
The corridor is convex (x between its ends, \\|y\\| under a half width linear in x, altitude
between the floor and the ceiling), so a straight segment whose two ends are inside it is
inside it all the way: the glide line is checked at its two ends, the point where the approach
joins it above the hover point's x and the touchdown point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.control.approach import glide_angle_rad, glide_z
from gcs.control.corridor import Corridor
from gcs.estimation.pad_frame import pad_normal, touchdown_plane

START_FLOOR_TOL_M = 0.05      # |start z| up to this is "on the floor" (z = 0 is the floor in NED)
SURVEY_TOL_M = 0.3            # default: the measured pad centre this far from its survey is refused
SURVEY_TOL_DEG = 5.0          # default: the measured pad pitch this far from its survey is refused


@dataclass(frozen=True, slots=True)
class Problem:
    key: str        # the mission key the problem is about, e.g. "pad.center_ned_m"
    reason: str     # why, e.g. "x = 7 m is outside the corridor [-0.5, 5.5] m"


def outside_reason(corridor: Corridor, p_ned_m, what: str = "") -> str | None:
    """Why ``p_ned_m`` lies outside the corridor (x range, then side walls, then floor and
    ceiling), or None if it is inside or on a wall. ``what`` prefixes the reason ("the touchdown
    point: ")."""
    c = corridor
    x, y, z = (float(v) for v in p_ned_m)
    if not (c.x_min_m <= x <= c.x_max_m):
        return f"{what}x = {x:g} m is outside the corridor [{c.x_min_m:g}, {c.x_max_m:g}] m"
    half = c.half_width_m(x)
    if abs(y) > half:
        return f"{what}y = {y:g} m is outside the corridor half width {half:g} m at x = {x:g} m"
    if not (-c.ceiling_m <= z <= 0.0):
        return f"{what}altitude {-z:g} m is outside the corridor [0, {c.ceiling_m:g}] m"
    return None


def start_problem(corridor: Corridor, start_ned_m, floor_tol_m: float = START_FLOOR_TOL_M) -> Problem | None:
    """The take-off point: on the floor (the ground station arms the vehicle on the ground and
    TAKEOFF lifts it off the floor), and inside the corridor."""
    z = float(start_ned_m[2])
    if z < -floor_tol_m:
        return Problem("start_ned_m", f"z = {z:g} m starts the vehicle {-z:g} m above the floor: the ground station "
                                      f"arms on the ground (|z| <= {floor_tol_m:g} m; z = 0 is the floor)")
    if z > floor_tol_m:
        return Problem("start_ned_m", f"z = {z:g} m starts the vehicle {z:g} m below the floor (|z| <= "
                                      f"{floor_tol_m:g} m; z = 0 is the floor)")
    why = outside_reason(corridor, (start_ned_m[0], start_ned_m[1], 0.0))
    return None if why is None else Problem("start_ned_m", why)


def approach_problem(corridor: Corridor, hover_ned_m, pad_center_ned_m, pad_pitch_rad: float, skid_depth_m: float,
                     glide_rad: float | None = None, glide_key: str = "approach.glide_deg") -> Problem | None:
    """Can the approach fly from the hover point to this pad inside the corridor? The pad centre
    inside the corridor; its touchdown point inside it and ahead of the hover point; the
    approach line, at the pad's y and the glide line's altitude above the hover point, inside
    it (hence the whole glide line down to the touchdown point). ``glide_rad``: the mission's
    glide angle, None for the default (``gcs.control.approach.glide_angle_rad``)."""
    hover = np.asarray(hover_ned_m, dtype=float)
    center = np.asarray(pad_center_ned_m, dtype=float)
    why = outside_reason(corridor, center)
    if why is not None:
        return Problem("pad.center_ned_m", why)
    p_td = touchdown_plane(center, pad_normal(pad_pitch_rad), skid_depth_m)
    why = outside_reason(corridor, p_td, "the touchdown point (the CG on the pad): ")
    if why is not None:
        return Problem("pad.center_ned_m", why)
    if p_td[0] <= hover[0]:
        return Problem("pad.center_ned_m", f"the touchdown point x = {p_td[0]:.3g} m must be ahead of the hover point "
                                           f"x = {hover[0]:g} m along the approach (x: along pad.yaw_deg)")
    gamma = glide_angle_rad(pad_pitch_rad, glide_rad)
    join = np.array([hover[0], center[1], glide_z(float(hover[0]), p_td, gamma)])
    why = outside_reason(corridor, join)
    if why is not None:
        return Problem(glide_key if glide_rad is not None else "pad.center_ned_m",
                       f"the approach line ({math.degrees(gamma):.3g} deg glide at y = {center[1]:g} m through the "
                       f"touchdown point) leaves the corridor above the hover point: {why}")
    return None


def measured_pad_problem(measured_center_ned_m, measured_pitch_rad: float, *, survey_center_ned_m,
                         survey_pitch_rad: float, tolerance_m: float, tolerance_rad: float, corridor: Corridor,
                         hover_ned_m, skid_depth_m: float, glide_rad: float | None = None,
                         measured_heading_rad: float = 0.0, survey_heading_rad: float = 0.0) -> str | None:
    """Before the approach: the pad mocap measures against its survey and the corridor. None if
    the approach may fly to it; else why not (the sequencer refuses the approach with this
    reason). Refused: a centre farther than ``tolerance_m`` from the survey, a pitch or a heading
    farther than ``tolerance_rad``, or a measured pad the approach cannot reach inside the
    corridor (``approach_problem`` on the measured pose). The ground station asks in its
    approach frame (gcs.estimation.approach_frame), where the surveyed heading is 0."""
    measured = np.asarray(measured_center_ned_m, dtype=float)
    off = measured - np.asarray(survey_center_ned_m, dtype=float)
    dist = float(np.linalg.norm(off))
    if dist > tolerance_m:
        return (f"the measured pad is {dist:.2f} m from its survey (ahead {off[0]:+.2f}, right {off[1]:+.2f}, "
                f"down {off[2]:+.2f} m along the approach; tolerance {tolerance_m:g} m)")
    dpitch = measured_pitch_rad - survey_pitch_rad
    if abs(dpitch) > tolerance_rad:
        return (f"the measured pad pitch {math.degrees(measured_pitch_rad):.1f} deg is {math.degrees(dpitch):+.1f} deg "
                f"from its survey (tolerance {math.degrees(tolerance_rad):g} deg)")
    dyaw = math.remainder(measured_heading_rad - survey_heading_rad, 2.0 * math.pi)
    if abs(dyaw) > tolerance_rad and math.cos(measured_pitch_rad) < 0.999:    # a flat pad has no heading to miss
        return (f"the measured pad heading is {math.degrees(dyaw):+.1f} deg from its survey "
                f"(tolerance {math.degrees(tolerance_rad):g} deg)")
    p = approach_problem(corridor, hover_ned_m, measured, measured_pitch_rad, skid_depth_m, glide_rad)
    return None if p is None else f"the measured pad: {p.reason}"
