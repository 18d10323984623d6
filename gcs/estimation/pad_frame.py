"""The pad's frame (NED, SI): its outward normal, the touchdown plane, and where the vehicle
is relative to them. Pure geometry, no state.

The *touchdown plane* is the pad surface lifted by the skid depth along the pad normal: the
plane the CG lies in when the skids rest on the pad. The sequencer (the bond test, contact,
missed landings), the flare planner and the runner's touchdown record all measure against it,
so it lives here, in the lowest ground-station layer, where estimation and control can both
use it. The pad is pitched about its y axis only: its outward normal is ``(-sin a, 0, -cos a)``
for pitch ``a``, as the SITL's pad and the mocap pad estimate have it (tests/test_flare.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class HasSkidDepth(Protocol):
    """Anything that knows the vehicle's skid depth (the sequencer's configuration does)."""
    @property
    def skid_depth_m(self) -> float: ...


@dataclass(frozen=True, slots=True)
class PadFrame:
    """One pad pose, resolved once: centre and pitch as given, plus what follows from them."""
    center_ned_m: np.ndarray        # (3,) pad centre
    pitch_rad: float                # pad pitch about its y axis (0: flat)
    normal_ned: np.ndarray          # (3,) outward unit normal
    touchdown_ned_m: np.ndarray     # (3,) the touchdown plane's point on the normal through the centre


def pad_normal(pitch_rad: float) -> np.ndarray:
    """Outward unit normal of a pad pitched by ``pitch_rad`` about its y axis, NED."""
    return np.array([-math.sin(pitch_rad), 0.0, -math.cos(pitch_rad)])


def touchdown_plane(pad_center_ned_m: np.ndarray, pad_normal_ned: np.ndarray, skid_depth_m: float) -> np.ndarray:
    """Point on the plane the CG lies in when the skids rest on the pad."""
    return np.asarray(pad_center_ned_m) + skid_depth_m * np.asarray(pad_normal_ned)


def touchdown_point(center: np.ndarray, pitch: float, vehicle: HasSkidDepth) -> tuple[np.ndarray, np.ndarray]:
    """(touchdown point, outward normal) for a pad at ``center`` pitched by ``pitch``, NED."""
    n = pad_normal(pitch)
    return touchdown_plane(center, n, vehicle.skid_depth_m), n


def pad_frame(center_ned_m: np.ndarray, pitch_rad: float, skid_depth_m: float) -> PadFrame:
    n = pad_normal(pitch_rad)
    return PadFrame(center_ned_m, pitch_rad, n, touchdown_plane(center_ned_m, n, skid_depth_m))


def height_above_plane_m(pos_ned_m: np.ndarray, frame: PadFrame) -> float:
    """Signed distance of ``pos_ned_m`` (the CG) from the touchdown plane, positive outside."""
    return float((pos_ned_m - frame.touchdown_ned_m) @ frame.normal_ned)


def along_plane(v_ned: np.ndarray, normal_ned: np.ndarray) -> float:
    """The magnitude of ``v_ned``'s part in the plane of unit normal ``normal_ned`` (a velocity
    along the plate, an offset across it). Float arithmetic: a tick asks it for 3-vectors."""
    v0, v1, v2 = (float(c) for c in v_ned)
    n0, n1, n2 = (float(c) for c in normal_ned)
    d = v0 * n0 + v1 * n1 + v2 * n2
    w0, w1, w2 = v0 - d * n0, v1 - d * n1, v2 - d * n2
    return math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)


def alignment_rad(dcm_ned_from_frd: np.ndarray, normal_ned: np.ndarray) -> float:
    """Angle between the body -z axis (the rotor's thrust axis) and the pad's outward normal,
    from the attitude's matrix (R_ned_from_frd; its third column is the body z axis): 0 when
    the vehicle sits square on the pad."""
    r = dcm_ned_from_frd
    c = -(float(normal_ned[0]) * float(r[0, 2]) + float(normal_ned[1]) * float(r[1, 2])
          + float(normal_ned[2]) * float(r[2, 2]))
    return math.acos(max(-1.0, min(1.0, c)))
