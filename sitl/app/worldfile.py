"""The world the SITL simulates, from its world file."""
from __future__ import annotations

import math

import numpy as np

from gcs.mission.missionfile import vec
from sitl.physics.airframe import HeliParams
from sitl.physics.pad import PadGeometry
from sitl.physics.world import World
from sitl.sensors.mocap import MocapNoise


def build_world(mission, p: HeliParams) -> World:
    pad = None
    if mission is not None and mission.has_pad:
        pd = mission.section("pad")
        center = vec(pd["center_ned_m"]) + vec(mission.get("sim", "pad_offset_m"))
        pad = PadGeometry(center, math.radians(pd["pitch_deg"]), pd["size_m"])
    start = vec(mission.data["start_ned_m"]) if mission is not None else np.zeros(3)
    yaw = math.radians(mission.get("hover", "yaw_deg")) if mission is not None else 0.0
    return World(p, pad, start_ned_m=start, yaw_rad=yaw)


def mocap_noise(mission) -> MocapNoise:
    if mission is None:
        return MocapNoise()
    s = mission.section("sim")
    return MocapNoise(rate_hz=s["mocap_rate_hz"], pos_sigma_m=s["mocap_pos_sigma_m"],
                      att_sigma_rad=math.radians(s["mocap_att_sigma_deg"]), latency_s=s["mocap_latency_s"],
                      dropout_prob=s["mocap_dropout_prob"])
