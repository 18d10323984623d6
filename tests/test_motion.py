"""gcs/estimation/motion.py and gcs/estimation/bond.py: the windowed fit that the "is it still?"
decisions read, and the thresholds built on its noise (issue 11: bond recognition at lab noise).

The noisy cases draw mocap noise as the SITL's emulator does (sitl/sensors/mocap.py: white
position noise per axis, attitude noise as a random rotation vector applied in NED), seeded.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation
from gcs.estimation.bond import (AWAY_SPEED_M_S, STILL_RATE_RAD_S, STILL_SPEED_M_S, is_still, looks_bonded,
                                 moving_away)
from gcs.estimation.estimator import EstimatorConfig, PoseSample, estimate_step
from gcs.estimation.motion import FIT_MIN_SAMPLES, fit_motion, motion

R0 = Rotation.from_euler("ZYX", [0.4, math.radians(60.0), -0.05])
STRESS = (0.002, math.radians(0.5))       # worlds/stress.yaml: pos_sigma_m, att_sigma_deg
ATT03 = (0.0, math.radians(0.3))          # worlds/row_mocap_att03_ideal.yaml (lab position noise aside)
POS2MM = (0.002, math.radians(0.1))       # worlds/row_mocap_pos2mm.yaml (the lab's attitude noise)


def track(v_ned, omega_frd, pos_sigma=0.0, att_sigma=0.0, n=100, rate_hz=100.0, seed=0, drop=0.0):
    """Estimates along a constant-velocity, constant-body-rate track, one per accepted sample."""
    rng = np.random.default_rng(seed)
    e, out = None, []
    for k in range(n):
        t = k / rate_hz
        if drop and rng.random() < drop:
            continue
        rot = Rotation.from_rotvec(rng.normal(0.0, att_sigma, 3)) * (R0 * Rotation.from_rotvec(np.asarray(omega_frd) * t))
        pos = np.asarray(v_ned) * t + rng.normal(0.0, pos_sigma, 3)
        e = estimate_step(e, PoseSample("heli", t, pos, q_wxyz_from_rotation(rot), t + 0.01))
        out.append(e)
    return out


def test_the_fit_recovers_a_constant_velocity_and_body_rate_exactly():
    v, w = np.array([1.0, -0.5, 0.2]), np.array([0.3, -0.2, 0.5])
    m = fit_motion(track(v, w, n=60)[-1])
    np.testing.assert_allclose(m.vel_ned_m_s, v, atol=1e-9)
    np.testing.assert_allclose(m.omega_frd_rad_s, w, atol=1e-6)
    assert m.n == 31 and m.span_s == pytest.approx(0.3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_compiled_fit_is_numpys_least_squares_slope(seed):
    """The compiled fit against the same least squares written in NumPy (rotation vectors by
    contract.frames.rotvecs_between_q), on noisy, gappy tracks: equal to rounding."""
    from contract.frames import rotvecs_between_q
    rng = np.random.default_rng(seed)
    for e in track(rng.normal(0.0, 1.0, 3), rng.normal(0.0, 1.0, 3), *STRESS, n=80, seed=seed, drop=0.2)[40:]:
        m = fit_motion(e)
        h = [x for x in e.history if e.t_s - x[0] <= 0.3 + 1e-9]
        t = np.array([x[0] for x in h])
        pos, q = np.array([x[1] for x in h]), np.array([x[2] for x in h])
        tc = t - t.mean()
        phi = rotvecs_between_q(q[-1], q)
        np.testing.assert_allclose(m.vel_ned_m_s, tc @ (pos - pos.mean(axis=0)) / (tc @ tc), rtol=0, atol=1e-12)
        np.testing.assert_allclose(m.omega_frd_rad_s, tc @ (phi - phi.mean(axis=0)) / (tc @ tc), rtol=0, atol=1e-12)


def test_the_history_keeps_the_window_and_restarts_after_a_gap():
    e = track(np.zeros(3), np.zeros(3), n=100)[-1]
    assert e.t_s - e.history[0][0] <= EstimatorConfig().history_s + 1e-9 and len(e.history) == 36
    after = estimate_step(e, PoseSample("heli", e.t_s + 1.0, np.zeros(3), np.array([1.0, 0, 0, 0]), e.t_s + 1.0))
    assert len(after.history) == 1 and fit_motion(after) is None
    assert motion(after).span_s == 0.0                    # the estimate's own (zeroed) rates, flagged unfitted


def test_too_few_samples_give_no_fit():
    es = track(np.zeros(3), np.zeros(3), n=FIT_MIN_SAMPLES - 1)
    assert fit_motion(es[-1]) is None
    assert fit_motion(track(np.zeros(3), np.zeros(3), n=FIT_MIN_SAMPLES + 15)[-1]) is not None


@pytest.mark.parametrize("noise", [STRESS, ATT03, POS2MM], ids=["stress", "att03", "pos2mm"])
def test_a_still_vehicle_reads_still_at_lab_and_stress_noise_where_the_raw_estimate_did_not(noise):
    """Issue 11: truly bonded, the raw estimate read 0.02-0.27 m/s and 0.23-1.16 rad/s. Over
    1000 estimates (10 s at 100 Hz, 3 % dropouts as in the stress world) the fit reads still on
    every one."""
    es = track(np.zeros(3), np.zeros(3), *noise, n=1000, seed=11, drop=0.03)[40:]
    ms = [motion(e) for e in es]
    assert all(m.fitted for m in ms)
    assert all(is_still(m) for m in ms)
    assert not all(float(np.linalg.norm(e.omega_frd_rad_s)) < STILL_RATE_RAD_S
                   and float(np.linalg.norm(e.vel_ned_m_s)) < STILL_SPEED_M_S for e in es)   # the raw one fails


@pytest.mark.parametrize("v, w", [([0.08, 0.0, 0.0], [0.0, 0.0, 0.0]), ([0.0, 0.0, 0.0], [0.0, 0.25, 0.0])])
def test_a_slowly_moving_vehicle_is_not_still_at_stress_noise(v, w):
    es = track(v, w, *STRESS, n=400, seed=5)[40:]
    assert not any(is_still(motion(e)) for e in es)


def test_moving_away_along_the_normal():
    n = np.array([-math.sin(math.radians(60.0)), 0.0, -math.cos(math.radians(60.0))])
    away = track(0.5 * n, np.zeros(3), *STRESS, n=60)[-1]
    along = track(0.5 * np.array([math.cos(math.radians(60.0)), 0.0, -math.sin(math.radians(60.0))]), np.zeros(3),
                  *STRESS, n=60)[-1]
    assert moving_away(motion(away), n) and not moving_away(motion(along), n)
    assert not moving_away(motion(track(np.zeros(3), np.zeros(3), *STRESS, n=60)[-1]), n)
    assert AWAY_SPEED_M_S > STILL_SPEED_M_S


def test_looks_bonded_reads_the_fit():
    still = track(np.zeros(3), np.zeros(3), *STRESS, n=80, seed=2)[-1]
    assert np.linalg.norm(still.omega_frd_rad_s) > STILL_RATE_RAD_S or np.linalg.norm(still.vel_ned_m_s) > 0.05
    assert looks_bonded(still, 0.01, math.radians(2.0))
    assert not looks_bonded(still, 0.1, math.radians(2.0))
    assert not looks_bonded(still, 0.01, math.radians(20.0))
