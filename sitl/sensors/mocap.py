"""Motion-capture emulator: rigid-body poses from the simulation truth, the way a lab system sees them.

Samples carry the capture time in the mocap's clock (here: simulation time); they are sent
in the contract's wire format (contract/mocap_wire.py) by sitl/io/link.py.

Noise, latency and dropouts come from an injected, seeded ``numpy.random.Generator``.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation


@dataclass(frozen=True, slots=True)
class MocapNoise:
    rate_hz: float = 100.0
    pos_sigma_m: float = 0.0005        # Vicon dynamic error < 2 mm (Merriaux et al. 2017)
    att_sigma_rad: float = 0.00175     # 0.1 deg, sub-degree attitude (paper); = the mission default
    latency_s: float = 0.008           # Vicon MX chain shutter + readout + fit + network
    dropout_prob: float = 0.0          # per-sample probability of a missed frame


@dataclass(frozen=True, slots=True)
class PoseSample:
    body: int              # contract.ids.BODY_HELI / BODY_PAD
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
