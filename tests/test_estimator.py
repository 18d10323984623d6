"""gcs/estimation/estimator.py: mocap poses -> velocity and body rates; rejection of bad samples."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gcs.estimation.estimator import EstimatorConfig, PoseSample, estimate_step, pad_step
from contract.frames import q_wxyz_from_rotation

CFG = EstimatorConfig()


def sample(t, pos, rot=Rotation.identity(), body="heli"):
    return PoseSample(body, t, np.asarray(pos, float), q_wxyz_from_rotation(rot), t_rx_s=t + 0.002)


def run(samples):
    est = None
    for s in samples:
        est = estimate_step(est, s, CFG)
    return est


def test_first_sample_has_zero_rates():
    e = estimate_step(None, sample(1.0, [1, 2, -3]))
    np.testing.assert_array_equal(e.vel_ned_m_s, np.zeros(3))
    np.testing.assert_array_equal(e.omega_frd_rad_s, np.zeros(3))
    assert e.t_s == 1.0 and e.t_rx_s == pytest.approx(1.002) and e.n_samples == 1


def test_constant_velocity_and_body_rate_are_recovered():
    v = np.array([1.0, -0.5, 0.2])
    omega = np.array([0.3, -0.2, 0.5])      # body rates, FRD
    r0 = Rotation.from_euler("ZYX", [0.4, 0.1, -0.2])
    samples = [sample(0.01 * k, v * 0.01 * k, r0 * Rotation.from_rotvec(omega * 0.01 * k)) for k in range(60)]
    e = run(samples)
    np.testing.assert_allclose(e.vel_ned_m_s, v, atol=1e-6)
    np.testing.assert_allclose(e.omega_frd_rad_s, omega, atol=1e-6)
    assert e.n_samples == 60 and e.rejected == 0


def test_velocity_filter_time_constant():
    """A velocity step reaches 63 % after tau_s (the filter is exact first order per sample)."""
    dt = 0.001
    n = int(round(CFG.tau_s / dt))
    samples = [sample(0.0, [0, 0, 0])] + [sample(dt * k, [dt * k, 0, 0]) for k in range(1, n + 1)]
    e = run(samples)
    assert e.vel_ned_m_s[0] == pytest.approx(1.0 - math.exp(-1.0), abs=1e-6)


@pytest.mark.parametrize("t_next", [1.0, 0.99, 1.0 + 1e-7])
def test_repeated_or_out_of_order_samples_are_rejected(t_next):
    e = run([sample(0.99, [0, 0, 0]), sample(1.0, [0.01, 0, 0])])
    e2 = estimate_step(e, sample(t_next, [5.0, 0, 0]), CFG)
    assert e2.rejected == e.rejected + 1
    np.testing.assert_array_equal(e2.pos_ned_m, e.pos_ned_m)
    assert e2.n_samples == e.n_samples


def test_impossible_jump_is_rejected():
    e = run([sample(0.0, [0, 0, 0]), sample(0.01, [0.01, 0, 0])])
    jump = estimate_step(e, sample(0.02, [0.01 + 0.2, 0, 0]), CFG)        # 20 m/s
    assert jump.rejected == 1 and jump.pos_ned_m[0] == pytest.approx(0.01)
    spin = estimate_step(e, sample(0.02, [0.02, 0, 0], Rotation.from_rotvec([0.0, 0.0, 0.5])), CFG)   # 50 rad/s
    assert spin.rejected == 1


@pytest.mark.parametrize("q", [[0.9, 0.0, 0.0, 0.0], [math.nan, 0, 0, 1], [0.0, 0.0, 0.0, 0.0]])
def test_bad_quaternion_is_rejected(q):
    assert estimate_step(None, PoseSample("heli", 0.0, np.zeros(3), np.array(q, float))) is None
    e = run([sample(0.0, [0, 0, 0])])
    e2 = estimate_step(e, PoseSample("heli", 0.01, np.zeros(3), np.array(q, float)), CFG)
    assert e2.rejected == 1 and e2.n_samples == 1


def test_non_finite_position_is_rejected():
    e = run([sample(0.0, [0, 0, 0])])
    e2 = estimate_step(e, sample(0.01, [math.inf, 0, 0]), CFG)
    assert e2.rejected == 1


def test_long_gap_resets_rates_instead_of_rejecting():
    e = run([sample(0.01 * k, [0.01 * k, 0, 0]) for k in range(30)])
    assert e.vel_ned_m_s[0] > 0.9
    e2 = estimate_step(e, sample(e.t_s + 1.0, [5.0, 0, 0]), CFG)        # far, but after a 1 s gap
    assert e2.rejected == 0 and e2.pos_ned_m[0] == 5.0
    np.testing.assert_array_equal(e2.vel_ned_m_s, np.zeros(3))


def test_pad_estimate_averages_noisy_poses():
    rng = np.random.default_rng(20240601)
    center = np.array([4.5, 0.0, -1.2])
    a = math.radians(60)
    pad = None
    for k in range(400):
        noise_r = Rotation.from_rotvec(rng.normal(0.0, math.radians(0.5), 3))
        s = sample(0.01 * k, center + rng.normal(0.0, 0.002, 3), Rotation.from_euler("ZYX", [0, a, 0]) * noise_r,
                   body="pad")
        pad = pad_step(pad, s)
    assert pad.n == 200                      # window capped
    np.testing.assert_allclose(pad.center_ned_m, center, atol=1e-3)
    assert pad.pitch_rad == pytest.approx(a, abs=math.radians(0.2))
    np.testing.assert_allclose(pad.normal_ned, [-math.sin(a), 0.0, -math.cos(a)], atol=5e-3)


# ---------------------------------------------------------------- pad poses: validated like the helicopter's
PAD_CENTER = np.array([4.5, 0.0, -1.2])
PAD_ROT = Rotation.from_euler("ZYX", [0, math.radians(60), 0])


def settled_pad(n: int = 50):
    pad = None
    for k in range(n):
        pad = pad_step(pad, sample(0.01 * k, PAD_CENTER, PAD_ROT, body="pad"))
    return pad


@pytest.mark.parametrize("pos, q", [
    ([math.nan, 0.0, -1.2], None), ([4.5, math.inf, -1.2], None),
    (None, [0.0, 0.0, 0.0, 0.0]), (None, [math.nan, 0.0, 0.0, 1.0]), (None, [1.0, 1.0, 0.0, 0.0]),
    (None, [1.0, 0.0, 0.0]),
])
def test_bad_pad_poses_are_refused_and_counted_never_raised(pos, q):
    pad = settled_pad()
    bad = PoseSample("pad", 1.0, np.array(PAD_CENTER if pos is None else pos, dtype=float),
                     np.array(q_wxyz_from_rotation(PAD_ROT) if q is None else q, dtype=float), 1.0)
    out = pad_step(pad, bad)
    assert out.rejected == pad.rejected + 1 and out.n == pad.n
    np.testing.assert_array_equal(out.center_ned_m, pad.center_ned_m)
    assert pad_step(None, bad) is None            # nothing to average yet: still nothing


def test_a_pad_glitch_is_refused_but_a_pad_that_moved_is_followed():
    pad = settled_pad()
    glitch = pad_step(pad, sample(1.0, PAD_CENTER + [0.0, 1.5, 0.0], PAD_ROT, body="pad"))
    assert glitch.rejected == 1 and glitch.moves == 0
    np.testing.assert_allclose(glitch.center_ned_m, PAD_CENTER)
    back = pad_step(glitch, sample(1.01, PAD_CENTER, PAD_ROT, body="pad"))
    assert back.outliers_in_a_row == 0 and back.rejected == 1
    moved = back
    for k in range(20):                              # someone moved the pad 0.3 m north
        moved = pad_step(moved, sample(1.02 + 0.01 * k, PAD_CENTER + [0.3, 0.0, 0.0], PAD_ROT, body="pad"))
    assert moved.moves == 1
    np.testing.assert_allclose(moved.center_ned_m, PAD_CENTER + [0.3, 0.0, 0.0])


def _flying(pitch_rad: float, roll_rad: float = 0.0, v=(2.0, 0.0, 0.5)):
    """An estimate of a vehicle moving at ``v`` (NED) with that attitude, last pose at t = 1 s."""
    from contract.frames import q_wxyz_from_euler
    est = None
    for k in range(30):
        t = 0.71 + 0.01 * k
        est = estimate_step(est, PoseSample("heli", t, np.array(v) * t, q_wxyz_from_euler(roll_rad, pitch_rad, 0.0), t))
    return est


def test_a_late_pose_is_dead_reckoned_with_the_attitudes_acceleration():
    """Issue 11: mocap silent 0.2 s in the approach, the vehicle pitched 20 deg nose down keeps
    accelerating (g tan 20 deg = 3.57 m/s^2 forward); the coasted estimate says so, in speed
    and in position, and holds its altitude rate; a level vehicle coasts at constant velocity."""
    from gcs.estimation.estimator import coasted
    est = _flying(math.radians(-20.0))
    assert coasted(est, est.t_rx_s + 0.01, 0.015, level_flight=True) is est      # not late: the estimate itself
    c = coasted(est, est.t_rx_s + 0.2, 0.015, level_flight=True)
    a = 9.80665 * math.tan(math.radians(20.0))
    np.testing.assert_allclose(c.vel_ned_m_s - est.vel_ned_m_s, [0.2 * a, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(c.pos_ned_m - est.pos_ned_m, est.vel_ned_m_s * 0.2 + [0.5 * a * 0.04, 0.0, 0.0],
                               atol=1e-9)
    assert c.t_s == est.t_s and c.age_s(est.t_rx_s + 0.2) == pytest.approx(0.2)   # its age still says how late
    level = _flying(0.0)
    np.testing.assert_allclose(coasted(level, level.t_rx_s + 0.2, 0.015, level_flight=True).vel_ned_m_s,
                               level.vel_ned_m_s, atol=1e-9)
    rolled = coasted(_flying(0.0, math.radians(10.0)), 1.2, 0.015, level_flight=True)   # rolled right: accelerates east
    assert rolled.vel_ned_m_s[1] == pytest.approx(0.2 * 9.80665 * math.tan(math.radians(10.0)), abs=1e-6)


def test_a_vehicle_on_the_pad_coasts_in_place():
    """Out of level flight (on the 60 deg pad, in the pull-off) no acceleration is assumed: a
    still vehicle pitched 60 deg stays where it was through a 0.25 s dropout (the level-flight
    rule would have sent it 0.53 m off at 4.25 m/s, and the pull-off would read it as loose)."""
    from gcs.estimation.estimator import coasted
    still = _flying(math.radians(60.0), v=(0.0, 0.0, 0.0))
    c = coasted(still, still.t_rx_s + 0.25, 0.015)
    np.testing.assert_allclose(c.pos_ned_m, still.pos_ned_m, atol=1e-12)
    np.testing.assert_allclose(c.vel_ned_m_s, still.vel_ned_m_s, atol=1e-12)


def test_the_attitude_views_agree_and_the_rotation_is_made_when_asked():
    """The estimate keeps the pose's quaternion; its matrix, Euler angles and (made on the
    first ask) SciPy rotation are the same attitude; a dead-reckoned estimate resets them."""
    from contract.frames import euler_from_rotation
    from gcs.estimation.estimator import coasted
    r0 = Rotation.from_euler("ZYX", [0.4, 0.1, -0.2])
    e = run([sample(0.01 * k, [0.01 * k, 0.0, -1.0], r0 * Rotation.from_rotvec([0.0, 0.3 * 0.01 * k, 0.0]))
             for k in range(10)])
    assert e.rotation is None                   # not built for the pose
    rot = e.rot
    assert e.rot is rot                         # built once
    np.testing.assert_allclose(rot.as_matrix(), e.dcm, atol=1e-15)
    np.testing.assert_allclose(euler_from_rotation(rot), e.euler, atol=1e-12)
    late = coasted(e, e.t_rx_s + 0.2, 0.015)
    assert late.dcm_ned_from_frd is None and late.euler_rad is None and late.q_wxyz is None
    np.testing.assert_allclose(late.dcm, (rot * Rotation.from_rotvec(e.omega_frd_rad_s * (late.age_s(e.t_rx_s + 0.2)))).as_matrix(),
                               atol=1e-12)


def test_the_pad_estimate_keeps_its_views_of_the_mean():
    from contract.frames import dcm_from_q_wxyz, euler_from_q_wxyz
    rot = Rotation.from_euler("ZYX", [0.3, 1.0, 0.0])
    pad = None
    for k in range(5):
        pad = pad_step(pad, sample(0.01 * k, [5.0, 0.0, -1.0], rot, body="pad"))
    np.testing.assert_array_equal(pad.dcm, dcm_from_q_wxyz(pad.q_wxyz))
    assert pad.pitch_rad == euler_from_q_wxyz(pad.q_wxyz)[1]
    np.testing.assert_allclose(pad.dcm, rot.as_matrix(), atol=1e-12)
