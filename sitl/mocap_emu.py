"""Motion-capture emulator: rigid-body poses from the simulation truth, the way a lab bridge sends them.

Wire format (docs/architecture.md, "Mocap"): MAVLink 2 ``ATT_POS_MOCAP`` (msg 138) datagrams
from the mocap system (system id 250), one component id per rigid body (1 = helicopter,
2 = landing pad). ``time_usec`` is the capture time in the mocap's clock (here: simulation
time), position is NED metres, ``q`` is (w, x, y, z) NED-from-body. This is the message a
Vicon/OptiTrack-to-MAVLink bridge (e.g. mavros' mocap plugin) produces.

Noise, latency and dropouts come from an injected, seeded ``numpy.random.Generator``.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from gcs.frames import q_wxyz_from_rotation

MOCAP_SYSID = 250
BODY_HELI = 1
BODY_PAD = 2


@dataclass(frozen=True, slots=True)
class MocapNoise:
    rate_hz: float = 100.0
    pos_sigma_m: float = 0.0005        # Vicon dynamic error < 2 mm (Merriaux et al. 2017)
    att_sigma_rad: float = 0.00175     # 0.1 deg, sub-degree attitude (paper); = the mission default
    latency_s: float = 0.008           # Vicon MX chain shutter + readout + fit + network
    dropout_prob: float = 0.0          # per-sample probability of a missed frame


@dataclass(frozen=True, slots=True)
class PoseSample:
    body: int
    t_capture_s: float
    pos_ned_m: np.ndarray
    q_wxyz: np.ndarray


class MocapEmulator:
    def __init__(self, noise: MocapNoise, rng: np.random.Generator):
        self.noise = noise
        self.rng = rng
        self._queue: list[tuple[float, int, PoseSample]] = []
        self._seq = 0
        self.dropped = 0
        self._last: dict[int, PoseSample] = {}

    @property
    def period_s(self) -> float:
        return 1.0 / self.noise.rate_hz

    def capture(self, t_s: float, body: int, pos_ned_m: np.ndarray, rot: Rotation, frozen: bool = False) -> None:
        """Take one frame of ``body`` at ``t_s``; it is delivered ``latency_s`` later unless dropped.
        ``frozen`` re-sends the body's previous frame unchanged (a stuck tracker)."""
        n = self.noise
        if frozen and body in self._last:
            self._seq += 1
            heapq.heappush(self._queue, (t_s + n.latency_s, self._seq, self._last[body]))
            return
        if n.dropout_prob > 0 and self.rng.random() < n.dropout_prob:
            self.dropped += 1
            return
        pos = np.asarray(pos_ned_m) + self.rng.normal(0.0, n.pos_sigma_m, 3)
        rot_noisy = Rotation.from_rotvec(self.rng.normal(0.0, n.att_sigma_rad, 3)) * rot
        sample = PoseSample(body, t_s, pos, q_wxyz_from_rotation(rot_noisy))
        self._last[body] = sample
        self._seq += 1
        heapq.heappush(self._queue, (t_s + n.latency_s, self._seq, sample))

    def due(self, t_s: float) -> list[PoseSample]:
        """Samples whose delivery time has come, oldest first."""
        out = []
        while self._queue and self._queue[0][0] <= t_s + 1e-9:
            out.append(heapq.heappop(self._queue)[2])
        return out


def encode(mav, sample: PoseSample):
    """ATT_POS_MOCAP for one sample; ``mav`` is a pymavlink MAVLink encoder whose srcComponent is set per body."""
    mav.srcComponent = sample.body
    p = sample.pos_ned_m
    return mav.att_pos_mocap_encode(int(round(sample.t_capture_s * 1e6)), [float(v) for v in sample.q_wxyz],
                                    float(p[0]), float(p[1]), float(p[2]))
