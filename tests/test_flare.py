"""gcs/control/flare.py: the closed-loop flare planner, on the slope60 mission's own geometry.

States are derived from the sequencer's approach geometry (touchdown_point, glide_angle_rad,
glide_z): for the 60 deg pad the glide line is 30 deg below the horizon, i.e. exactly along
the pad's inward normal, so "h metres from the touchdown plane" is ``p_td + h n``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation

from gcs.estimation.estimator import PadEstimate
from gcs.control.approach import glide_angle_rad, glide_z
from gcs.control.flare import FlarePlan, plan_flare
from gcs.estimation.pad_frame import touchdown_plane, touchdown_point
from sitl.physics.pad import PadGeometry

from conftest import config_for

CFG, _, _ = config_for("slope60")
CENTER = np.asarray(CFG.pad_nominal_center_ned_m)
PITCH = float(CFG.pad_nominal_pitch_rad)
P_TD, N = touchdown_point(CENTER, PITCH, CFG)
GAMMA = glide_angle_rad(PITCH, CFG.glide_rad)
SPEED = CFG.approach_speed_m_s          # 3 m/s in slope60.yaml


def on_glide_line(h_m: float):
    """Position h_m from the touchdown plane on the glide line, flying down it at approach speed."""
    pos = P_TD + h_m * N
    vel = SPEED * np.array([math.cos(GAMMA), 0.0, math.sin(GAMMA)])
    return pos, vel


def plan(pos, vel, pitch=0.0, center=CENTER, pad_pitch=PITCH):
    return plan_flare(pos, vel, pitch, pitch, center, pad_pitch, CFG.skid_depth_m, CFG.flare_model)


def test_slope60_geometry_is_what_the_tests_assume():
    assert math.degrees(PITCH) == pytest.approx(60.0)
    assert math.degrees(GAMMA) == pytest.approx(30.0)
    pos, vel = on_glide_line(0.6)
    # the helper's point is on the sequencer's glide line, and the velocity follows it
    assert pos[2] == pytest.approx(glide_z(pos[0], P_TD, GAMMA), abs=1e-12)
    assert float((pos - P_TD) @ N) == pytest.approx(0.6)
    np.testing.assert_allclose(vel / np.linalg.norm(vel), -N, atol=1e-12)
    assert np.linalg.norm(vel) == pytest.approx(3.0)


# ---------------------------------------------------------------- touchdown plane
@pytest.mark.parametrize("pitch_deg", [0.0, 10.0, 45.0, 60.0, 75.0, 90.0])
def test_touchdown_plane_is_the_pad_surface_lifted_by_the_skid_depth(pitch_deg):
    a = math.radians(pitch_deg)
    pad = PadGeometry(CENTER, a)
    p_td, n = touchdown_point(CENTER, a, CFG)
    np.testing.assert_allclose(n, pad.normal_ned, atol=1e-12)
    np.testing.assert_allclose(p_td, touchdown_plane(CENTER, pad.normal_ned, CFG.skid_depth_m))
    np.testing.assert_allclose(pad.to_pad(p_td), [0.0, 0.0, CFG.skid_depth_m], atol=1e-12)
    # the mocap pad estimate (a rigid body pitched like the pad) agrees on the normal and pitch
    pe = PadEstimate(CENTER, q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, a, 0.0])), 1, 0.0)
    np.testing.assert_allclose(pe.normal_ned, n, atol=1e-12)
    if pitch_deg < 90.0:
        assert pe.pitch_rad == pytest.approx(a)


def test_touchdown_plane_flat_pad_is_straight_above():
    np.testing.assert_allclose(touchdown_plane(np.array([1.0, 2.0, -0.5]), [0.0, 0.0, -1.0], 0.16),
                               [1.0, 2.0, -0.66])


# ---------------------------------------------------------------- plans
def test_far_from_the_pad_there_is_no_feasible_flare():
    hover = np.asarray(CFG.hover_pos_ned_m)
    p = plan(hover, np.zeros(3))
    assert not p.feasible
    assert p.offset_m < -0.35          # falls far short of the plate
    # flying down the line at 3 m/s, 1.5 m out: reaches the plane, but far too fast and short
    pos, vel = on_glide_line(1.5)
    p = plan(pos, vel)
    assert not p.feasible
    assert p.normal_speed_m_s > CFG.flare_model.max_normal_speed_m_s
    assert p.offset_m < 0.0


def test_receding_fast_never_reaches_the_plane_within_the_horizon():
    pos, vel = on_glide_line(0.6)
    p = plan(pos, -2.0 * vel)          # 6 m/s away from the pad: even gravity cannot bring it back in 1.6 s
    assert not p.feasible
    assert p.t_contact_s == math.inf


def check_feasible_plan(p: FlarePlan):
    m = CFG.flare_model
    assert p.feasible
    assert 0.0 < p.t_contact_s <= m.horizon_s
    assert abs(p.offset_m) <= 0.35
    assert m.min_normal_speed_m_s <= p.normal_speed_m_s <= m.max_normal_speed_m_s
    assert p.tangential_speed_m_s <= m.max_tangential_speed_m_s
    assert p.pitch_error_rad <= m.align_tol_rad
    assert 0.0 <= p.thrust_n <= m.thrust_max_n


# A point of the feasible band, found by a scan (see the test below): 1.1 m from the touchdown
# plane, at 3 m/s down the 30 deg line, level. The band lies further out (about 1.0..1.1 m)
# than with the first round's pitch model (0.7..0.93 m): the identified response is slower
# and later (docs/control.md, "The vehicle's response, identified").
H_FEASIBLE_M = 1.1


def test_a_feasible_flare_from_the_glide_line_near_the_pad():
    """From H_FEASIBLE_M the flare reaches the 60 deg plate aligned, near its centre, softly."""
    pos, vel = on_glide_line(H_FEASIBLE_M)
    p = plan(pos, vel)
    check_feasible_plan(p)
    assert abs(p.offset_m) <= CFG.switch_offset_tol_m   # the sequencer would switch to FLARE here


def test_feasible_band_exists_about_half_a_metre_out():
    hs = np.round(np.arange(0.45, 1.5, 0.01), 3)
    plans = {h: plan(*on_glide_line(h)) for h in hs}
    feasible = [h for h, p in plans.items() if p.feasible]
    assert feasible, "no feasible flare anywhere 0.45..1.5 m from the touchdown plane"
    assert H_FEASIBLE_M in feasible
    for h in feasible:
        check_feasible_plan(plans[h])
    assert not plan(*on_glide_line(1.5)).feasible
    assert not plan(*on_glide_line(0.5)).feasible    # too close: no time to pitch up


def test_plan_is_deterministic():
    pos, vel = on_glide_line(0.65)
    first = plan(pos, vel)
    plan(*on_glide_line(1.0))            # no hidden state carried between calls
    again = plan(pos.copy(), vel.copy())
    assert first == again


def test_plan_depends_only_on_the_vehicle_relative_to_the_pad():
    pos, vel = on_glide_line(0.65)
    base = plan(pos, vel)
    for d in (np.array([-1.25, 0.0, 0.5]), np.array([0.5, 3.0, -0.25])):
        moved = plan(pos + d, vel, center=CENTER + d)
        assert moved.feasible == base.feasible
        assert moved.offset_m == pytest.approx(base.offset_m, abs=1e-6)
        assert moved.t_contact_s == pytest.approx(base.t_contact_s)
        assert moved.thrust_n == pytest.approx(base.thrust_n)


def test_predicted_contact_time_shrinks_as_the_vehicle_comes_down_the_line():
    """Tick by tick along the line the predicted contact comes sooner: the planner's grid of
    laws and final pitches changes its choice, not the approach's closing on the pad."""
    hs = np.round(np.arange(1.5, 0.59, -0.05), 3)
    t = np.array([plan(*on_glide_line(h)).t_contact_s for h in hs])
    assert np.all(np.isfinite(t))
    assert t[0] > 0.6 > 0.3 > t[-1]
    assert np.mean(np.diff(t) < 0.0) >= 0.7       # 13 of 18 steps with the shipped vehicle file


def test_plan_uses_the_measured_pad_pitch():
    """The same state against a wall (90 deg) or a flat pad (0 deg) is not feasible: the
    planner filters the pitch towards the pad it is given, not a fixed one."""
    pos, vel = on_glide_line(H_FEASIBLE_M)
    assert plan(pos, vel).feasible
    for other in (0.0, 90.0):
        assert not plan(pos, vel, pad_pitch=math.radians(other)).feasible


# ---------------------------------------------------------------- the switch search's early drop
def _states(seed: int, n: int):
    """Approach-like states around the glide line: 0.3 to 6 m out, speeds and pitches drawn
    wide (climbing away, diving, nose up and down), pads of 30 to 80 deg."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        pad_pitch = math.radians(rng.uniform(30.0, 80.0))
        pos, vel = on_glide_line(rng.uniform(0.3, 6.0))
        pos = pos + rng.normal(0.0, 0.3, 3) * np.array([1.0, 0.0, 1.0])
        vel = vel * rng.uniform(0.3, 1.6) + rng.normal(0.0, 0.8, 3) * np.array([1.0, 0.0, 1.0])
        yield pos, vel, math.radians(rng.uniform(-30.0, 20.0)), rng.uniform(-2.0, 2.0), pad_pitch


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_switch_searchs_early_drop_changes_no_plan_that_reaches_the_plane(seed):
    """``reach_only`` drops the candidates that provably cannot reach the plane within the
    horizon. Every plan that reaches the plane is the one the full search finds, to the bit; one
    that reaches nothing is still a plan without contact, not feasible."""
    reached = 0
    for pos, vel, pitch, rate, pad_pitch in _states(seed, 60):
        args = (pos, vel, pitch, pitch, CENTER, pad_pitch, CFG.skid_depth_m, CFG.flare_model, rate)
        sent = (float(np.clip(12.0 + 4.0 * rate, 0.0, CFG.flare_model.thrust_max_n)),) * 20   # as the approach sends
        full, dropped = plan_flare(*args, thrust_history_n=sent), plan_flare(*args, thrust_history_n=sent,
                                                                              reach_only=True)
        if math.isfinite(full.t_contact_s):
            reached += 1
            assert dropped == full
        else:
            assert not math.isfinite(dropped.t_contact_s) and not dropped.feasible and not full.feasible
    assert 10 <= reached < 60        # both kinds were drawn


def test_the_early_drop_keeps_every_candidate_that_reaches_the_plane():
    """Below the plan, every candidate's contact (time, place, speeds, pitch) is the same with
    the early drop: the drop never takes a candidate that would have touched."""
    from gcs.control.flare import _fly, _pitch_paths, laws_of
    m = CFG.flare_model
    n = np.array([-math.sin(PITCH), -math.cos(PITCH)])
    p0 = touchdown_plane(CENTER, [n[0], 0.0, n[1]], CFG.skid_depth_m)
    for pos, vel, pitch, rate, _ in _states(3, 20):
        targets = [PITCH - d for d in m.pitch_shortfalls_rad]
        steps = int(m.horizon_s / m.dt_s)
        th, qs = _pitch_paths(pitch, rate, pitch, targets, m, steps)
        n_laws = len(laws_of(m)[0])
        path_of, law_of = np.repeat(np.arange(len(targets)), n_laws), np.tile(np.arange(n_laws), len(targets))
        rel = np.array([pos[0] - p0[0], pos[2] - p0[2]])
        # as the switch search flies it: the approach's thrusts already sent (the bound's least
        # thrust includes them), and without a history
        for sent in (None, (float(np.clip(9.0 + 3.0 * rate, 0.0, m.thrust_max_n)),) * 20):
            full = _fly(rel, vel, th, qs, path_of, law_of, n, PITCH, CFG.skid_depth_m, m, sent)
            drop = _fly(rel, vel, th, qs, path_of, law_of, n, PITCH, CFG.skid_depth_m, m, sent, True)
            hit = np.isfinite(full[2])
            assert np.array_equal(hit, np.isfinite(drop[2]))
            for a, b in zip(full, drop):
                assert np.array_equal(a[hit], b[hit])


def _plan_from_parts(pos, vel, pitch, cmd, pad_pitch, rate, m, cmds=None, sent=None, target=None):
    """plan_flare composed in Python from its parts: the pitch paths, the integrator and the
    judgement written out in NumPy (element-wise, as the compiled plan computes it)."""
    from gcs.control.flare import _fly, _pitch_paths, laws_of
    a = pad_pitch
    n, t_up = np.array([-math.sin(a), -math.cos(a)]), np.array([math.cos(a), -math.sin(a)])
    p0 = touchdown_plane(CENTER, [n[0], 0.0, n[1]], CFG.skid_depth_m)
    targets = [a - d for d in m.pitch_shortfalls_rad] if target is None else [target]
    th, qs = _pitch_paths(pitch, rate, cmd, targets, m, int(m.horizon_s / m.dt_s), cmds)
    n_laws = len(laws_of(m)[0])
    path_of, law_of = np.repeat(np.arange(len(targets)), n_laws), np.tile(np.arange(n_laws), len(targets))
    rel = np.array([pos[0] - p0[0], pos[2] - p0[2]])
    x, v, t_c, th_c, q_c, first = _fly(rel, vel, th, qs, path_of, law_of, n, a, CFG.skid_depth_m, m, sent)
    s = x[:, 0] * t_up[0] + x[:, 1] * t_up[1]
    vn = -(v[:, 0] * n[0] + v[:, 1] * n[1])
    vt = np.abs(v[:, 0] * t_up[0] + v[:, 1] * t_up[1])
    err, h = np.abs(th_c - a), x[:, 0] * n[0] + x[:, 1] * n[1]
    done = np.isfinite(t_c)
    cost = np.where(done, (s / 0.1) ** 2 + (vt / 0.3) ** 2 + ((vn - m.target_normal_speed_m_s) / 0.25) ** 2
                    + (err / m.align_tol_rad) ** 2 + (q_c / m.max_contact_rate_rad_s) ** 2, 1e6 + h)
    ok = (done & (err <= m.align_tol_rad) & (q_c <= m.max_contact_rate_rad_s) & (np.abs(s) <= 0.35)
          & (vt <= m.max_tangential_speed_m_s) & (vn >= m.min_normal_speed_m_s) & (vn <= m.max_normal_speed_m_s))
    j = int(np.argmin(cost))
    return FlarePlan(bool(ok[j]), float(first[j]), float(t_c[j]), float(s[j]), float(vn[j]), float(vt[j]),
                     float(err[j]), float(targets[j // n_laws]), float(q_c[j]))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_compiled_plan_is_its_parts(seed):
    """plan_flare is one compiled call (_plan_kernel). Over drawn approach and flare states, with
    and without the commands and thrusts already sent and a final pitch already chosen, it
    returns the plan its parts compose, to the bit."""
    m = CFG.flare_model
    rng = np.random.default_rng(100 + seed)
    feasible = 0
    near_band = [(*on_glide_line(H_FEASIBLE_M + rng.uniform(-0.05, 0.05)), 0.0, 0.0, PITCH) for _ in range(10)]
    for pos, vel, pitch, rate, pad_pitch in [*_states(seed, 40), *near_band]:
        wide = pad_pitch != PITCH
        cmd = pitch + rng.uniform(0.0, 0.5) if wide else pitch
        cmds = tuple(pitch + rng.uniform(0.0, 0.5, 20)) if wide and rng.random() < 0.5 else None
        sent = tuple(rng.uniform(5.0, 20.0, 20)) if rng.random() < 0.5 else None
        target = pad_pitch - rng.uniform(0.0, 0.2) if wide and rng.random() < 0.5 else None
        got = plan_flare(pos, vel, pitch, cmd, CENTER, pad_pitch, CFG.skid_depth_m, m, rate, cmds, sent,
                         pitch_target_rad=target)
        assert got == _plan_from_parts(pos, vel, pitch, cmd, pad_pitch, rate, m, cmds, sent, target)
        feasible += got.feasible
    assert feasible >= 3                # the sample covers feasible plans, not only misses


def test_the_law_table_leaves_out_only_laws_flown_already():
    """law_table drops a law only where an earlier kept one commands the same thrust at every
    step of the horizon (its contact would be the same, and the earlier one wins the tie); the
    kept ones are all different."""
    from gcs.control.flare import law_table
    m = CFG.flare_model
    steps = int(m.horizon_s / m.dt_s)
    lv, const = np.linspace(0.0, m.thrust_max_n, m.n_step_levels), np.linspace(0.0, m.thrust_max_n, m.n_thrust)
    grid = ([("c", v) for v in const] + [("n", k) for k in np.linspace(0.6, 1.6, m.n_thrust)]
            + [("2", a, b, t) for a in lv for b in lv for t in m.step_times_s])

    def commands(law):
        if law[0] == "c":
            return tuple([float(law[1])] * steps)
        _, a, b, t = law
        return tuple(float(a if (c + 1) * m.dt_s < t else b) for c in range(steps))

    kind, v1, v2, t_s, keep = law_table(m.n_thrust, float(m.thrust_max_n), m.n_step_levels,
                                        tuple(float(t) for t in m.step_times_s))
    assert keep.size == len(grid) and int(keep.sum()) == kind.size
    kept = {}
    for i, law in enumerate(grid):
        if law[0] == "n":
            assert keep[i]                       # a null law depends on the path: always flown
            continue
        seq = commands(law)
        if keep[i]:
            assert seq not in kept
            kept[seq] = i
        else:
            assert seq in kept and kept[seq] < i
    assert kind.size < len(grid)                 # the shipped vehicle's grid has repeats
