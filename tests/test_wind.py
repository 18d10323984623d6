"""sitl/physics/wind.py: steady wind, Gauss-Markov turbulence, gusts; seeded."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.physics.wind import Wind, WindParams


def run(p: WindParams, seconds: float, seed=0, dt=0.001) -> np.ndarray:
    w = Wind(p, np.random.default_rng([seed, 2]), dt)
    return np.array([w.step().copy() for _ in range(int(round(seconds / dt)))])


def test_still_air_is_zero_and_steady_wind_is_its_mean():
    assert WindParams().still
    assert np.all(run(WindParams(), 0.1) == 0.0)
    v = run(WindParams(mean_ned_m_s=(0.1, -0.05, 0.0)), 0.1)
    assert np.allclose(v, [0.1, -0.05, 0.0])


def test_turbulence_has_its_sigma_and_correlation_time():
    p = WindParams(turbulence_sigma_m_s=0.1, turbulence_time_constant_s=0.5)
    v = run(p, 200.0, dt=0.01)
    assert v.std(axis=0) == pytest.approx([0.1] * 3, rel=0.15)
    x = v[:, 0] - v[:, 0].mean()
    lag = int(0.5 / 0.01)
    rho = float(x[:-lag] @ x[lag:]) / float(x @ x)
    assert rho == pytest.approx(math.exp(-1.0), abs=0.12)     # exp(-tau / T) at tau = T


def test_gusts_arrive_at_their_rate_with_their_peak():
    p = WindParams(gust_m_s=0.5, gust_rate_per_s=0.2, gust_duration_s=1.0)
    v = run(p, 300.0, dt=0.01)
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() == pytest.approx(0.5, abs=0.01)
    assert np.all(v[:, 2] == 0.0)                               # horizontal
    starts = np.sum((speed[1:] > 0) & (speed[:-1] == 0))
    assert 300.0 / (1.0 / 0.2 + 1.0) * 0.6 < starts < 300.0 / (1.0 / 0.2 + 1.0) * 1.4


def test_a_seed_reproduces_the_wind_and_another_changes_it():
    p = WindParams(turbulence_sigma_m_s=0.1, gust_m_s=0.5, gust_rate_per_s=1.0)
    assert np.array_equal(run(p, 2.0, seed=3), run(p, 2.0, seed=3))
    assert not np.array_equal(run(p, 2.0, seed=3), run(p, 2.0, seed=4))
