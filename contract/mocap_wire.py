"""The mocap wire format: one MAVLink 2 ``ATT_POS_MOCAP`` (msg 138) datagram per rigid body and frame.

Sent by mocap system id 250 (``contract.ids.MOCAP_SYSID``), the rigid body in the component
id (1 = helicopter, 2 = pad); ``time_usec`` is the capture time in the mocap's clock,
position NED metres, ``q`` (w, x, y, z) NED-from-body. This is what a
Vicon/OptiTrack-to-MAVLink bridge sends, and what the SITL's mocap emulator sends.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contract.ids import BODY_NAMES, MOCAP_SYSID


@dataclass(frozen=True, slots=True)
class MocapPose:
    body: str              # "heli" or "pad"
    t_capture_s: float     # mocap clock
    pos_ned_m: np.ndarray
    q_wxyz: np.ndarray


def encode(mav, body_id: int, t_capture_s: float, pos_ned_m, q_wxyz):
    """ATT_POS_MOCAP for one rigid body; ``mav`` is the sender's pymavlink encoder (its
    component id is set to the body's)."""
    mav.srcComponent = body_id
    p = pos_ned_m
    return mav.att_pos_mocap_encode(int(round(t_capture_s * 1e6)), [float(v) for v in q_wxyz],
                                    float(p[0]), float(p[1]), float(p[2]))


def decode(msg) -> MocapPose | None:
    """The pose a decoded message carries, or None if it is not a mocap pose of a known body."""
    body = BODY_NAMES.get(msg.get_srcComponent())
    if msg.get_type() != "ATT_POS_MOCAP" or msg.get_srcSystem() != MOCAP_SYSID or body is None:
        return None
    return MocapPose(body, msg.time_usec * 1e-6, np.array([msg.x, msg.y, msg.z], dtype=float),
                     np.array(msg.q, dtype=float))
