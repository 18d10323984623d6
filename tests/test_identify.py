"""Identification of the inversion's constants (gcs/estimation/identify.py), on synthetic flights
of the paper's own model with known constants, mocap-sized noise and a command delay: the fit
gets each constant back within its stated error."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.estimation.identify import Record, fit_drag, fit_heave, resample, rotation_matrices, smooth

G = 9.80665
DT = 0.01


def _record(pos, euler, coll, rng, pos_sigma=0.0005, att_sigma=math.radians(0.1)):
    n = len(coll)
    return Record(DT, pos + rng.normal(0, pos_sigma, (n, 3)), euler + rng.normal(0, att_sigma, (n, 3)),
                  np.asarray(coll, dtype=float), np.zeros(n, dtype=int))


def heave_flight(m=1.3, k=35.06, d0=0.2, kz=0.78, delay=0.06, seed=0, duration=30.0):
    """Vertical flight of m v_z' = -k (delta(t - delay) - d0) + m g - kz v_z at 1 ms, a hover
    loop closed on the sampled height plus doublets and random steps in the collective."""
    rng = np.random.default_rng(seed)
    h = 0.001
    n = int(duration / h)
    z, vz, integ = -1.5, 0.0, 0.0
    hover = d0 + m * G / k
    cmd_hist = []
    zs, cs = [], []
    coll = hover
    steps = rng.choice([-0.06, 0.0, 0.06], size=int(duration / 0.4) + 2)
    for i in range(n):
        t = i * h
        if i % 10 == 0:          # a 100 Hz ground station: loop on z plus an excitation
            e = z + 1.5                  # below the target: more collective
            integ += e * 0.01
            coll = hover + 0.08 * e + 0.05 * vz + 0.02 * integ + steps[int(t / 0.4)]
            coll = float(np.clip(coll, 0.0, 1.0))
            zs.append(z)
            cs.append(coll)
        cmd_hist.append(coll)
        j = i - int(round(delay / h))
        dl = cmd_hist[j] if j >= 0 else hover
        acc = (-k * (dl - d0) + m * G - kz * vz) / m
        vz += acc * h
        z += vz * h
    zs = np.array(zs)
    pos = np.column_stack([np.zeros_like(zs), np.zeros_like(zs), zs])
    return _record(pos, np.zeros((len(zs), 3)), cs, rng)


def test_heave_fit_recovers_the_collective_map_damping_and_delay():
    rec = heave_flight()
    f = fit_heave(rec, 1.3)
    assert f.k_coll_n.value == pytest.approx(35.06, rel=0.02)
    assert f.zero_thrust.value == pytest.approx(0.2, abs=0.005)
    assert f.k_zdot_n_s_m.value == pytest.approx(0.78, rel=0.10)
    assert f.delay_s == pytest.approx(0.06, abs=0.011)
    for fit, true in ((f.k_coll_n, 35.06), (f.zero_thrust, 0.2), (f.k_zdot_n_s_m, 0.78)):
        assert 0 < fit.se < 0.1 * abs(true)
        assert abs(fit.value - true) < 5 * fit.se + 0.01 * abs(true)


def test_heave_fit_scales_with_the_weighed_mass_only():
    """Identifiability: the data fix k/m and delta_0; a 10 % heavier weighed mass gives a 10 %
    larger k_coll and k_zdot and the same delta_0."""
    rec = heave_flight()
    a, b = fit_heave(rec, 1.3), fit_heave(rec, 1.43)
    assert b.k_coll_n.value / a.k_coll_n.value == pytest.approx(1.1, rel=1e-6)
    assert b.k_zdot_n_s_m.value / a.k_zdot_n_s_m.value == pytest.approx(1.1, rel=1e-6)
    assert b.zero_thrust.value == pytest.approx(a.zero_thrust.value, abs=1e-9)


def drag_flight(axis=0, m=1.3, k=0.03, bias=0.05, c_tilt=-0.02, seed=1, duration=40.0):
    """Level flight along body ``axis`` at 0 deg heading: speed legs of +-2.5 m/s by a P loop
    on the tilt, a first-order attitude response, thrust holding the height; the body force is
    -k |u| u + bias + c_tilt * (angular acceleration)."""
    rng = np.random.default_rng(seed)
    h = 0.001
    n = int(duration / h)
    p = np.array([0.0, 0.0, -1.5])
    v = np.zeros(3)
    ang, ang_rate, ang_cmd = 0.0, 0.0, 0.0
    out_p, out_e, out_c = [], [], []
    for i in range(n):
        t = i * h
        u_target = 2.5 * math.copysign(1.0, math.sin(2 * math.pi * t / 8.0)) if 2.0 < t < duration - 4 else 0.0
        if i % 10 == 0:
            ub = v[axis]
            ang_cmd = float(np.clip(0.15 * (u_target - ub), -0.4, 0.4)) * (-1.0 if axis == 0 else 1.0)
        ang_acc = 60.0 * (ang_cmd - ang) - 12.0 * ang_rate
        ang_rate += ang_acc * h
        ang += ang_rate * h
        euler = np.array([ang if axis == 1 else 0.0, ang if axis == 0 else 0.0, 0.0])
        R = rotation_matrices(euler[None, :])[0]
        vb = R.T @ v
        d_b = np.zeros(3)
        d_b[axis] = -k * abs(vb[axis]) * vb[axis] + bias + c_tilt * ang_acc
        # thrust along -z_b holding the height: vertical NED force balance
        e3b = R @ np.array([0.0, 0.0, 1.0])
        f_other = R @ d_b
        thrust = (m * G + f_other[2] + 2.0 * v[2] + 1.0 * (p[2] + 1.5)) / e3b[2]
        f = -thrust * e3b + f_other + np.array([0.0, 0.0, m * G])
        v = v + f / m * h
        p = p + v * h
        if i % 10 == 0:
            out_p.append(p.copy())
            out_e.append(euler)
            out_c.append(0.56)
    return _record(np.array(out_p), np.array(out_e), out_c, rng)


@pytest.mark.parametrize("axis,k", [(0, 0.012), (0, 0.03), (1, 0.036)])
def test_drag_fit_recovers_the_quadratic_coefficient(axis, k):
    rec = drag_flight(axis=axis, k=k)
    f = fit_drag(rec, 1.3, axis)
    assert f.speed_max_m_s > 2.0
    assert f.k.value == pytest.approx(k, rel=0.10)
    assert abs(f.k.value - k) < 4 * f.k.se + 0.02 * k
    assert f.bias_n == pytest.approx(0.05, abs=0.01)


def test_resample_splits_at_gaps_and_keeps_the_values():
    t = np.array([0.0, 0.01, 0.02, 0.03, 0.2, 0.21, 0.22])
    cols, seg = resample(t, {"x": t * 2.0, "p": np.column_stack([t, -t, t])})
    assert list(np.unique(seg)) == [0, 1]
    assert np.allclose(cols["x"], cols["p"][:, 0] * 2.0)
    assert len(seg) == 7


def test_smooth_differentiates_a_parabola_exactly():
    n = 200
    t = np.arange(n) * DT
    pos = np.column_stack([0.5 * 3.0 * t ** 2, t, np.zeros(n)])
    sm = smooth(Record(DT, pos, np.zeros((n, 3)), np.zeros(n), np.zeros(n, dtype=int)))
    assert np.allclose(sm.acc[sm.valid, 0], 3.0)
    assert np.allclose(sm.vel[sm.valid, 1], 1.0)


def test_poses_are_placed_on_their_capture_times_not_the_ticks():
    """Regression (k_du 12 to 40 % low): a pose is logged on the tick after it arrives, so a
    100 Hz mocap on 100 Hz ticks repeats some poses and skips others; differentiated on the
    ticks' times that jitter is 0.1 m/s^2 at 2 m/s. gcs identify keeps each pose once, at its
    capture time moved onto the ground station's clock by the median (tick - capture)."""
    from gcs.app.identify import pose_times
    cap = np.arange(0.0, 1.0, 0.01) + 100.0           # the source's clock
    ticks = np.arange(0.0, 1.0, 0.01) + 0.013
    shown = np.searchsorted(cap - 100.0 + 0.012, ticks, side="right") - 1   # the latest arrived
    rows = [{"t_s": f"{t:.6f}", "mocap_t_s": f"{cap[i]:.6f}"} for t, i in zip(ticks, shown) if i >= 0]
    t, idx = pose_times(rows)
    assert np.all(np.diff(t) > 0) and len(set(t)) == len(t)
    assert np.allclose(np.diff(t), 0.01)
    lag = t - (cap[shown[idx]] - 100.0)                 # on the ticks' clock: capture + a latency
    assert np.allclose(lag, lag[0]) and 0.012 <= lag[0] <= 0.023
    old = [{"t_s": r["t_s"]} for r in rows]             # a log from before the column: the ticks
    assert len(pose_times(old)[0]) == len(rows)
