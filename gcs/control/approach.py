"""The approach path: the glide line down to the pad's touchdown point (NED, SI). Pure.

The approach flies down a straight line through the touchdown point (gcs.estimation.pad_frame),
``glide_angle_rad`` below the horizon; the sequencer's APPROACH phase holds the vehicle on it
with altitude feedback and feeds forward the line's descent rate.
"""
from __future__ import annotations

import math

import numpy as np

MAX_GLIDE_RAD = math.radians(45.0)


def glide_angle_rad(pad_pitch_rad: float, glide_rad: float | None = None) -> float:
    """Approach path angle below the horizon: the mission's ``glide_rad`` if it sets one, else
    along the pad normal (90 deg - pitch), capped at 45 deg."""
    if glide_rad is not None:
        return glide_rad
    return min(math.pi / 2 - pad_pitch_rad, MAX_GLIDE_RAD)


def glide_z(x_m: float, p_td: np.ndarray, glide_rad: float) -> float:
    """Altitude (NED z) of the approach line through the touchdown point at ``x_m``."""
    return float(p_td[2]) - (float(p_td[0]) - x_m) * math.tan(glide_rad)
