"""Motion-capture emulator: rigid-body poses from the simulation truth, the way a lab system sees them.

Samples carry the capture time in the mocap's clock (here: simulation time); they are sent
in the contract's wire format (contract/mocap_wire.py) by sitl/io/link.py.

Every random effect comes from an injected, seeded ``numpy.random.Generator`` and is drawn only
when it is switched on, so a world without the newer effects (all zero, the defaults) draws
exactly the numbers it drew before they existed and flies the same flight:

* white noise on position (``pos_sigma_m``) and attitude (``att_sigma_rad``), per frame;
* a constant position bias per rigid body (``pos_bias_m``: its magnitude; its direction is
  drawn once, at the body's first frame): a marker model whose origin is not quite the body's;
* latency with jitter (``latency_s`` plus a normal draw of σ ``latency_jitter_s``, never below
  zero), delivered in capture order per body as a real stream is: a frame never overtakes the
  one before it;
* independent dropouts (``dropout_prob`` per body and frame);
* dropout bursts: whole frames lost for ``burst_duration_s`` (uniform in [min, max]), starting
  as a Poisson process of rate ``burst_rate_per_s`` (an occlusion or a network stall), in a
  frame after a delivered one (so two bursts never merge into one of another length);
* frozen frames: a body's tracker repeats its last frame for ``FREEZE_FRAMES`` frames (2 to 5,
  uniform), starting as a Poisson process of rate ``freeze_rate_per_s`` per body, after a fresh
  frame.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from contract.frames import q_mul_wxyz, q_wxyz_from_rotvec

FREEZE_FRAMES = (2, 5)     # a frozen tracker repeats this many frames (inclusive range), drawn uniformly


@dataclass(frozen=True, slots=True)
class MocapNoise:
    rate_hz: float = 100.0
    pos_sigma_m: float = 0.0005        # Vicon dynamic error < 2 mm (Merriaux et al. 2017)
    att_sigma_rad: float = 0.00175     # 0.1 deg, sub-degree attitude (paper); = the mission default
    latency_s: float = 0.008           # Vicon MX chain shutter + readout + fit + network
    dropout_prob: float = 0.0          # per-sample probability of a missed frame
    pos_bias_m: float = 0.0            # magnitude of each body's constant position bias
    latency_jitter_s: float = 0.0      # 1 sigma of the latency's frame-to-frame variation
    burst_rate_per_s: float = 0.0      # dropout bursts started per second (Poisson)
    burst_duration_s: tuple[float, float] = (0.0, 0.0)   # a burst lasts uniform in [min, max]
    freeze_rate_per_s: float = 0.0     # frozen-tracker episodes started per second, per body (Poisson)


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
        self.frozen = 0                                  # frames repeated by a frozen tracker (not the fault)
        self._last: dict[int, PoseSample] = {}
        self._last_delivery_s: dict[int, float] = {}
        self._bias_ned_m: dict[int, np.ndarray] = {}
        self._freeze_left: dict[int, int] = {}
        self._burst_until_s = -math.inf
        self._in_burst = False                           # the previous frame was lost to a burst
        self.bursts: list[tuple[float, float]] = []     # (start, duration) of each dropout burst, s
        self._thawed: set[int] = set()                   # bodies whose previous frame ended a freeze

    @property
    def period_s(self) -> float:
        return 1.0 / self.noise.rate_hz

    def bias_ned_m(self, body: int) -> np.ndarray:
        """The body's constant position bias, m NED (zero until its first frame, or when off)."""
        return self._bias_ned_m.get(body, np.zeros(3))

    def _starts(self, rate_per_s: float) -> bool:
        """Does a Poisson process of this rate start an event in this frame?"""
        return rate_per_s > 0 and self.rng.random() < -math.expm1(-rate_per_s * self.period_s)

    def begin_frame(self, t_s: float) -> bool:
        """Start the frame captured at ``t_s``; True if a dropout burst loses it whole (counted
        in ``dropped`` once, as a ``mocap_dropout`` fault's frame is)."""
        n = self.noise
        if t_s < self._burst_until_s:
            self.dropped += 1
            self._in_burst = True
            return True
        # A burst starts only after a delivered frame, so that each lasts its drawn length.
        if not self._in_burst and self._starts(n.burst_rate_per_s):
            lo, hi = n.burst_duration_s
            duration = self.rng.uniform(lo, hi) if hi > lo else lo
            self._burst_until_s = t_s + duration
            self.bursts.append((t_s, duration))
            if t_s < self._burst_until_s:
                self.dropped += 1
                self._in_burst = True
                return True
        self._in_burst = False
        return False

    def _deliver(self, body: int, t_s: float, sample: PoseSample) -> None:
        n = self.noise
        latency = n.latency_s
        if n.latency_jitter_s > 0:
            latency = max(0.0, latency + self.rng.normal(0.0, n.latency_jitter_s))
        t_deliver = max(t_s + latency, self._last_delivery_s.get(body, -math.inf))   # a stream keeps its order
        self._last_delivery_s[body] = t_deliver
        self._seq += 1
        heapq.heappush(self._queue, (t_deliver, self._seq, sample))

    def capture(self, t_s: float, body: int, pos_ned_m: np.ndarray, q_wxyz: np.ndarray, frozen: bool = False) -> None:
        """Take one frame of ``body`` at ``t_s`` (its true attitude ``q_wxyz``, R_ned_from_frd);
        it is delivered after its latency unless dropped. ``frozen`` re-sends the body's previous frame unchanged (a stuck tracker, the fault)."""
        n = self.noise
        if frozen and body in self._last:
            self._deliver(body, t_s, self._last[body])
            return
        if body in self._last:
            # An episode starts only after a fresh frame, so that each lasts its drawn length.
            left = self._freeze_left.get(body, 0)
            if left == 0 and body not in self._thawed and self._starts(n.freeze_rate_per_s):
                left = int(self.rng.integers(FREEZE_FRAMES[0], FREEZE_FRAMES[1] + 1))
            self._thawed.discard(body)
            if left > 0:
                self._freeze_left[body] = left - 1
                if left == 1:
                    self._thawed.add(body)
                self.frozen += 1
                self._deliver(body, t_s, self._last[body])
                return
        if n.dropout_prob > 0 and self.rng.random() < n.dropout_prob:
            self.dropped += 1
            return
        if n.pos_bias_m > 0 and body not in self._bias_ned_m:
            direction = self.rng.normal(0.0, 1.0, 3)
            self._bias_ned_m[body] = n.pos_bias_m * direction / np.linalg.norm(direction)
        pos = np.asarray(pos_ned_m) + self.bias_ned_m(body) + self.rng.normal(0.0, n.pos_sigma_m, 3)
        q_noisy = q_mul_wxyz(q_wxyz_from_rotvec(self.rng.normal(0.0, n.att_sigma_rad, 3)), q_wxyz)
        sample = PoseSample(body, t_s, pos, q_noisy)
        self._last[body] = sample
        self._deliver(body, t_s, sample)

    def due(self, t_s: float) -> list[PoseSample]:
        """Samples whose delivery time has come, oldest first."""
        out = []
        while self._queue and self._queue[0][0] <= t_s + 1e-9:
            out.append(heapq.heappop(self._queue)[2])
        return out
