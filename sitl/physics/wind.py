"""The air in the room: steady wind, turbulence and occasional gusts, NED, m/s.

``Wind.step(dt)`` advances one physics step and returns the air velocity (NED). The world
subtracts it from the vehicle's velocity: fuselage drag, speed flapping and heave damping
see the air-relative velocity (sitl/physics/world.py). Model (docs/model.md, "Wind"):

* turbulence: first-order Gauss-Markov per axis, x_{k+1} = phi x_k + sigma sqrt(1 - phi^2) w_k,
  phi = exp(-dt / T): stationary standard deviation sigma, correlation time T (the
  first-order approximation of a Dryden spectrum, MIL-F-8785C, at one length scale);
* gusts: arrivals Poisson at ``gust_rate_per_s``, each a horizontal "1 - cosine" of peak
  ``gust_m_s`` (the discrete gust shape of MIL-F-8785C) lasting ``gust_duration_s``, in a
  random horizontal direction.

Randomness comes only from the generator passed in (its own stream, so the mocap noise does
not change when the wind does). Normals are drawn in blocks; the step is float arithmetic.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class WindParams:
    mean_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence_sigma_m_s: float = 0.0
    turbulence_time_constant_s: float = 1.0
    gust_m_s: float = 0.0
    gust_rate_per_s: float = 0.0
    gust_duration_s: float = 1.0

    @property
    def still(self) -> bool:
        return (not any(self.mean_ned_m_s) and self.turbulence_sigma_m_s == 0.0
                and (self.gust_m_s == 0.0 or self.gust_rate_per_s == 0.0))


_BLOCK = 1024


class Wind:
    """Stateful wind seeded by ``rng``; ``air_ned_m_s`` is the current air velocity."""

    def __init__(self, p: WindParams, rng: np.random.Generator, dt_s: float = 0.001):
        self.p, self._rng, self._dt = p, rng, dt_s
        self._mean = tuple(float(v) for v in p.mean_ned_m_s)
        tc = max(p.turbulence_time_constant_s, 1e-6)
        self._phi = math.exp(-dt_s / tc)
        self._kick = p.turbulence_sigma_m_s * math.sqrt(1.0 - self._phi ** 2)
        sigma = p.turbulence_sigma_m_s
        self._turb = (rng.standard_normal(3) * sigma).tolist() if sigma > 0.0 else [0.0, 0.0, 0.0]
        self._normals: list = []          # a block of standard normal triples, as floats
        self._k = 0
        self.t_s = 0.0
        gusting = p.gust_m_s > 0.0 and p.gust_rate_per_s > 0.0
        self._next_gust_s = rng.exponential(1.0 / p.gust_rate_per_s) if gusting else math.inf
        self._gust_t0 = -math.inf
        self._gust_dir = (0.0, 0.0, 0.0)
        self.air_ned_m_s = np.array([m + t for m, t in zip(self._mean, self._turb)])

    def step(self) -> np.ndarray:
        """Plain float arithmetic (the same operations, in the same order, as on arrays)."""
        p, dt = self.p, self._dt
        self.t_s += dt
        ax, ay, az = self._mean
        if self._kick > 0.0:
            if self._k >= len(self._normals):
                self._normals = self._rng.standard_normal((_BLOCK, 3)).tolist()
                self._k = 0
            nx, ny, nz = self._normals[self._k]
            self._k += 1
            phi, kick, (tx, ty, tz) = self._phi, self._kick, self._turb
            self._turb = turb = [phi * tx + kick * nx, phi * ty + kick * ny, phi * tz + kick * nz]
            ax, ay, az = ax + turb[0], ay + turb[1], az + turb[2]
        if self.t_s >= self._next_gust_s:
            self._gust_t0 = self.t_s
            psi = self._rng.uniform(0.0, 2.0 * math.pi)
            self._gust_dir = (math.cos(psi), math.sin(psi), 0.0)
            self._next_gust_s = self.t_s + p.gust_duration_s + self._rng.exponential(1.0 / p.gust_rate_per_s)
        age = self.t_s - self._gust_t0
        if 0.0 <= age < p.gust_duration_s:
            gx, gy, gz = self._gust_dir
            g = 0.5 * p.gust_m_s * (1.0 - math.cos(2.0 * math.pi * age / p.gust_duration_s))
            ax, ay, az = ax + gx * g, ay + gy * g, az + gz * g
        self.air_ned_m_s = air = np.array((ax, ay, az))
        return air
