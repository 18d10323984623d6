"""gcs/estimation/impact.py: crash and impact detection from mocap alone.

Synthetic flights: a kinematic trajectory is turned into mocap poses (with the worst noise a
world may set: 2 mm, 0.3 deg), fed through the real estimator (gcs/estimation/estimator.py)
and then through the detector, tick by tick, as the runner would. Where a rule must fire, the
moment of the real contact is found by a slow, obvious oracle (the rotor rim sampled every
degree) and the detection is required after it and within the stated delay."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation, rotation_from_euler
from gcs.estimation.estimator import PadEstimate, PoseSample, estimate_step
from gcs.estimation.impact import ImpactConfig, ImpactFlags, ImpactState, impact_step
from gcs.estimation.pad_frame import pad_normal

SKID_M = 0.16
# the Eolo Pro's geometry (vehicles/eolo-pro.yaml) and the shipped 1.2 m pad
CFG = ImpactConfig(skid_depth_m=SKID_M, rotor_radius_m=0.435, hub_height_m=0.096, tail_length_m=0.55, pad_size_m=1.2)
DT = 0.01                                   # 100 Hz mocap
WATCH = ImpactFlags(watching=True)
PAD_C = np.array([4.5, 0.0, -1.2])
LEVEL = Rotation.identity()
REST_Z = -SKID_M                            # CG height when the skids are on the floor


def pad_est(pitch_rad: float, center=PAD_C) -> PadEstimate:
    return PadEstimate(np.asarray(center, float), q_wxyz_from_rotation(rotation_from_euler(0.0, pitch_rad, 0.0)), 200, 0.0)


def fly(traj, t_end, *, pad=None, flags=WATCH, noisy=True, seed=0, gaps=(), cfg=CFG):
    """traj(t) -> (pos_ned_m, Rotation). Returns [(t, verdict)] for every tick, and the last state."""
    rng = np.random.default_rng(seed)
    est, st, out = None, ImpactState(), []
    for k in range(1, int(round(t_end / DT)) + 1):
        t = k * DT
        if not any(a <= t < b for a, b in gaps):
            pos, rot = traj(t)
            if noisy:
                pos = pos + rng.normal(0.0, 0.002, 3)
                rot = rot * Rotation.from_rotvec(rng.normal(0.0, math.radians(0.3), 3))
            est = estimate_step(est, PoseSample("heli", t, np.asarray(pos, float), q_wxyz_from_rotation(rot), t))
        st, v = impact_step(st, est, pad, flags, cfg)
        out.append((t, v))
    return out, st


def first_crash(out):
    return next(((t, v) for t, v in out if v.crash), None)


def assert_no_crash(out):
    hit = first_crash(out)
    assert hit is None, f"false crash at {hit[0]:.2f} s: {hit[1].reason}"


# ---------------------------------------------------------------- must not fire

def test_hover_with_the_noisiest_mocap_is_not_a_crash():
    out, _ = fly(lambda t: (np.array([2.0, 0.0, -2.64]), LEVEL), 30.0, pad=pad_est(math.radians(60)))
    assert_no_crash(out)


def test_takeoff_hover_and_a_normal_landing_on_the_floor_are_not_a_crash():
    def traj(t):     # 2 s on the floor, climb at 0.5 m/s to 1.5 m, hover, descend at 0.5 m/s, sit
        z = REST_Z - 0.5 * min(max(t - 2.0, 0.0), 2.68) + 0.5 * min(max(t - 8.0, 0.0), 2.68)
        return np.array([0.0, 0.0, z]), LEVEL
    out, st = fly(traj, 16.0)
    assert_no_crash(out)
    assert st.on_floor


@pytest.mark.parametrize("pitch_deg", [10, 45, 60, 75])
def test_a_velcro_bond_is_not_a_crash(pitch_deg):
    """The vehicle arrives pitched like the pad at 1.4 m/s along the normal (the SITL bonds up
    to 1.5 m/s) and 0.5 m/s down the slope, and stops within one mocap frame: a jolt of many g
    at the plate, which the detector must take for the Velcro it is. The sequencer recognises
    the bond later, so the detector still watches throughout."""
    a = math.radians(pitch_deg)
    n, rot = pad_normal(a), rotation_from_euler(0.0, a, 0.0)
    down_slope = np.array([-math.cos(a), 0.0, math.sin(a)])
    touch = PAD_C + SKID_M * n

    def traj(t):
        dt = min(t - 3.0, 0.0)          # contact at 3 s, then still
        return touch - n * 1.4 * dt + down_slope * 0.5 * dt, rot
    out, _ = fly(traj, 6.0, pad=pad_est(a))
    assert_no_crash(out)


def test_a_bounce_off_the_pad_that_the_abort_recovers_is_not_a_crash():
    """abort_demo's picture: the pad is missed or bounced off and the vehicle flies back."""
    a = math.radians(60)
    n, rot = pad_normal(a), rotation_from_euler(0.0, a, 0.0)
    touch = PAD_C + SKID_M * n

    def traj(t):
        if t < 3.0:
            return touch + n * 1.4 * (3.0 - t), rot
        s = t - 3.0                           # back off along the normal at 0.8 m/s, pitching down at 2 rad/s
        return touch + n * 0.8 * s, rotation_from_euler(0.0, max(a - 2.0 * s, 0.0), 0.0)
    out, _ = fly(traj, 5.0, pad=pad_est(a))
    assert_no_crash(out)


@pytest.mark.parametrize("gap_s", [0.2, 1.0])
def test_a_mocap_gap_in_the_approach_is_not_a_jolt(gap_s):
    """After a gap of 0.5 s or more the estimator restarts its velocity from zero."""
    def traj(t):
        return np.array([3.0 * (t - 1.0), 0.0, -2.0]), rotation_from_euler(0.0, -0.2, 0.0)
    out, _ = fly(traj, 3.0, gaps=[(1.5, 1.5 + gap_s)])
    assert_no_crash(out)


# ---------------------------------------------------------------- must fire

def rim_depth_oracle(pos, rot, surface_point, normal, half=None, upslope=None):
    """Deepest point of the rotor rim (sampled every degree) behind a plane, metres (> 0: in it).
    With ``half``, only points inside the pad's square count."""
    a = np.radians(np.arange(360))
    r, h = CFG.rotor_radius_m, CFG.hub_height_m
    pts = pos[:, None] + rot.as_matrix() @ np.stack([r * np.cos(a), r * np.sin(a), np.full(360, -h)])
    d = pts - np.asarray(surface_point)[:, None]
    depth = -(normal @ d)
    if half is not None:
        lateral = np.array([0.0, 1.0, 0.0])
        ok = (np.abs(upslope @ d) <= half) & (np.abs(lateral @ d) <= half) & (depth < CFG.pad_thickness_m)
        depth = np.where(ok, depth, -np.inf)
    return float(depth.max())


def contact_time(traj, depth_of, t_end):
    return next(t for t in np.arange(0.0, t_end, 0.001) if depth_of(*traj(t)) > 0.0)


def test_tipping_over_on_the_floor_puts_the_rotor_disc_into_the_floor():
    def traj(t):       # on its skids, rolling over about the CG from 1 s at 2 rad/s
        return np.array([0.0, 0.0, REST_Z]), rotation_from_euler(2.0 * max(t - 1.0, 0.0), 0.0, 0.0)
    up = np.array([0.0, 0.0, -1.0])
    t_true = contact_time(traj, lambda p, r: rim_depth_oracle(p, r, np.zeros(3), up), 3.0)
    out, _ = fly(traj, 3.0)
    t, v = first_crash(out)
    assert v.reason == "rotor disc into the floor"
    assert t_true < t <= t_true + 0.05


def test_flying_level_into_a_60_deg_pad_is_a_rotor_strike_on_the_pad():
    """The link loss in the last second of the approach: the vehicle levels and meets the pad."""
    a = math.radians(60)
    n = pad_normal(a)
    upslope = np.array([math.cos(a), 0.0, -math.sin(a)])

    def traj(t):
        return np.array([2.5 + 2.0 * t, 0.0, -1.5]), LEVEL
    t_true = contact_time(traj, lambda p, r: rim_depth_oracle(p, r, PAD_C, n, 0.6, upslope), 2.0)
    out, _ = fly(traj, 2.0, pad=pad_est(a))
    t, v = first_crash(out)
    assert v.reason == "rotor disc into the pad"
    assert t_true < t <= t_true + 0.05


def test_climbing_into_the_pad_from_below_is_a_strike():
    """A start under the pad: the rotor meets the plate from behind."""
    a = math.radians(60)

    def traj(t):
        return np.array([4.5, 0.0, REST_Z - 0.8 * t]), LEVEL
    out, _ = fly(traj, 3.0, pad=pad_est(a))
    t, v = first_crash(out)
    assert v.reason.endswith("into the pad")


@pytest.mark.parametrize("surface", ["floor", "pad"])
def test_a_contact_faster_than_3_m_s_is_an_impact(surface):
    if surface == "floor":
        n, rot, touch, pad = np.array([0.0, 0.0, -1.0]), LEVEL, np.array([1.0, 0.0, REST_Z]), None
    else:
        a = math.radians(75)
        n, rot = pad_normal(a), rotation_from_euler(0.0, a, 0.0)
        touch, pad = PAD_C + SKID_M * n, pad_est(a)

    def traj(t):
        return touch - n * 3.6 * min(t - 1.0, 0.0), rot
    out, _ = fly(traj, 2.0, pad=pad)
    t, v = first_crash(out)
    assert v.reason.startswith("impact ") and v.reason.endswith(f"m/s into the {surface}")
    assert 3.0 < float(v.reason.split()[1]) < 4.2
    assert 1.0 <= t <= 1.03


def test_a_2_9_m_s_floor_contact_is_not_a_crash():
    """The SITL's airframe survives up to 3 m/s; the estimate reads 6.6 g at 2.9 m/s,
    so the deceleration rule must leave the floor to the contact rule."""
    out, _ = fly(lambda t: (np.array([1.0, 0.0, REST_Z + 2.9 * min(t - 1.0, 0.0)]), LEVEL), 2.0)
    assert_no_crash(out)


def test_a_bond_just_under_the_crash_speed_is_not_an_impact():
    a = math.radians(75)
    n, rot = pad_normal(a), rotation_from_euler(0.0, a, 0.0)
    touch = PAD_C + SKID_M * n
    out, _ = fly(lambda t: (touch - n * 2.4 * min(t - 1.0, 0.0), rot), 2.0, pad=pad_est(a))
    assert_no_crash(out)


def test_a_dead_stop_in_mid_air_away_from_the_pad_is_an_impact():
    def traj(t):       # 4 m/s north at 1.5 m, stopped within 10 ms at 2 s (an obstacle)
        return np.array([4.0 * min(t, 2.0), 0.0, -1.5]), LEVEL
    out, _ = fly(traj, 3.0, pad=pad_est(math.radians(60), center=[12.0, 0.0, -1.2]))
    t, v = first_crash(out)
    assert "g deceleration away from the pad" in v.reason
    assert 2.0 < t <= 2.05


def test_the_same_dead_stop_at_the_pad_is_left_to_the_pad_rules():
    a = math.radians(60)
    n, rot = pad_normal(a), rotation_from_euler(0.0, a, 0.0)
    touch = PAD_C + SKID_M * n
    out, _ = fly(lambda t: (touch - n * 2.0 * min(t - 2.0, 0.0), rot), 3.0, pad=pad_est(a))
    assert_no_crash(out)


def test_spinning_at_14_rad_s_is_tumbling_and_at_10_rad_s_for_a_moment_is_not():
    def traj(t):
        return np.array([1.0, 0.0, -2.0]), Rotation.from_rotvec([14.0 * max(t - 1.0, 0.0), 0.0, 0.0])
    out, _ = fly(traj, 2.0)
    t, v = first_crash(out)
    assert v.reason.startswith("tumbling")
    assert 1.0 + CFG.tumble_hold_s < t <= 1.0 + CFG.tumble_hold_s + 0.08

    def flick(t):      # a 10 rad/s pitch flick of 0.2 s at 2 m (20 deg and back, a hard flare)
        s = min(max(t - 1.0, 0.0), 0.1) - min(max(t - 1.1, 0.0), 0.1)
        return np.array([1.0, 0.0, -2.0]), rotation_from_euler(0.0, 10.0 * s, 0.0)
    out, _ = fly(flick, 2.0)
    assert_no_crash(out)


def test_rolling_past_100_deg_is_a_tilt_crash_and_a_90_deg_pad_bond_is_not():
    def traj(t):       # 1.5 rad/s, slower than the tumbling rule, to 130 deg
        return np.array([1.0, 0.0, -2.0]), rotation_from_euler(min(1.5 * max(t - 1.0, 0.0), 2.27), 0.0, 0.0)
    out, _ = fly(traj, 3.0)
    t, v = first_crash(out)
    t_100 = 1.0 + math.radians(100) / 1.5
    assert v.reason.startswith("tilt ") and v.reason.endswith("deg from upright")
    assert t_100 + CFG.tilt_hold_s - 0.03 < t <= t_100 + CFG.tilt_hold_s + 0.03

    a = math.radians(90)
    n, rot = pad_normal(a), rotation_from_euler(0.0, a, 0.0)
    touch = PAD_C + SKID_M * n
    out, _ = fly(lambda t: (touch - n * 1.0 * min(t - 1.0, 0.0), rot), 4.0, pad=pad_est(a))
    assert_no_crash(out)


# ---------------------------------------------------------------- flags, staleness, latching

def tip_over(t):
    return np.array([0.0, 0.0, REST_Z]), rotation_from_euler(2.0 * max(t - 1.0, 0.0), 0.0, 0.0)


def test_nothing_is_judged_when_not_watching_or_once_bonded():
    for flags in (ImpactFlags(watching=False), ImpactFlags(watching=True, bonded=True)):
        out, _ = fly(tip_over, 3.0, flags=flags)
        assert_no_crash(out)


def test_a_crash_is_latched_and_a_stale_estimate_changes_nothing():
    out, st = fly(tip_over, 3.0)
    assert all(v.crash for t, v in out if t >= first_crash(out)[0])
    est = estimate_step(None, PoseSample("heli", 0.01, np.array([0.0, 0.0, -1.0]), np.array([1.0, 0, 0, 0]), 0.01))
    st0, _ = impact_step(ImpactState(), est, None, WATCH, CFG)
    st1, v = impact_step(st0, est, None, WATCH, CFG)
    assert st1 is st0 and not v.crash
    assert impact_step(ImpactState(), None, None, WATCH, CFG)[1].crash is False


def test_config_takes_the_skid_depth_from_the_vehicle_file():
    from gcs.mission.vehiclefile import load_vehicle
    from procs import ROOT
    v = load_vehicle(ROOT / "vehicles" / "eolo-pro.yaml")
    cfg = ImpactConfig.for_vehicle(v, 1.2)
    assert (cfg.skid_depth_m, cfg.rotor_radius_m, cfg.hub_height_m, cfg.tail_length_m, cfg.pad_size_m) == (
        v.skid_depth_m, v.rotor_radius_m, v.hub_height_m, v.tail_length_m, 1.2)
    assert cfg == CFG                      # the tests' geometry is the shipped vehicle's
    assert cfg.points_frd_m.shape == (3, 14)


# ---------------------------------------------------------------- the compiled geometry
@pytest.mark.parametrize("seed", [0, 1])
def test_the_compiled_geometry_is_the_numpy_formulas(seed):
    """The tick's geometry (gcs.estimation.impact._geometry) against the same quantities in
    NumPy, the detector's formulas before they were compiled: over random poses near the floor
    and the pad, the deepest point and the point in the plate the same, the depths, clearances,
    closing speed and the distance to the plate equal to rounding."""
    from gcs.estimation.impact import _geometry
    rng = np.random.default_rng(seed)
    for k in range(400):
        pad = pad_est(math.radians(rng.uniform(0.0, 90.0)))
        rot = Rotation.random(random_state=int(rng.integers(1 << 30)))
        r = rot.as_matrix()
        cg = PAD_C + rng.normal(0.0, 0.4, 3) if k % 2 else np.array([0.0, 0.0, -0.2]) + rng.normal(0.0, 0.2, 3)
        vel = rng.normal(0.0, 2.0, 3)
        pts = r @ CFG.points_frd_m + cg[:, None]
        skid = cg + CFG.skid_depth_m * r[:, 2]
        rp_t, half = pad.dcm.T, 0.5 * CFG.pad_size_m
        local = rp_t @ (pts - pad.center_ned_m[:, None])
        in_plate = ((np.abs(local[:2]) <= half).all(axis=0) & (local[2] > CFG.strike_depth_m)
                    & (local[2] < CFG.pad_thickness_m))
        s, c = rp_t @ (skid - pad.center_ned_m), rp_t @ (cg - pad.center_ned_m)
        got = _geometry(r, cg, vel, CFG.points_frd_m, CFG.skid_depth_m, CFG.floor_down_m, CFG.contact_height_m, True,
                        pad.center_ned_m, pad.dcm, half, CFG.strike_depth_m, CFG.pad_thickness_m)
        floor_i, floor_depth, floor_clear, on_floor, strike_pad, on_pad, closing_pad, legs = got
        assert floor_i == int(pts[2].argmax())
        assert floor_depth == pytest.approx(pts[2, floor_i] - CFG.floor_down_m, abs=1e-12)
        assert floor_clear == pytest.approx(CFG.floor_down_m - max(pts[2, floor_i], skid[2]), abs=1e-12)
        assert on_floor == (CFG.floor_down_m - skid[2] < CFG.contact_height_m)
        assert strike_pad == (int(in_plate.argmax()) if in_plate.any() else -1)
        assert on_pad == (abs(s[0]) <= half and abs(s[1]) <= half and -CFG.contact_height_m < s[2] < CFG.pad_thickness_m)
        assert closing_pad == pytest.approx(float(rp_t[2] @ vel), abs=1e-12)
        assert math.hypot(*legs) == pytest.approx(math.hypot(max(abs(c[0]) - half, 0.0), max(abs(c[1]) - half, 0.0),
                                                             c[2]), abs=1e-12)
