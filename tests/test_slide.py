"""A vehicle the Velcro did not take slides off a steep pad: the sequencer must see it and fly
away at once, and must not see it on one that is held (issue 11).

Found in the lab campaign: an unbonded contact on the 60 deg pad sat out the rest of the flare
at zero thrust, slid down the plate at about 6 m/s^2 and struck the floor tail first before the
pull-off had started. Here the sequencer's FLARE (and then ABORT) runs on the real estimator
fed with the stress world's mocap noise (2 mm, 0.5 deg, worlds/stress.yaml) of a vehicle on
the pad that is either held (it does not move) or sliding: from rest along the plate at
g (sin a - mu cos a), the skid contact's sliding friction mu 0.5 (sitl/physics/pad.py).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import GRAVITY_M_S2, q_wxyz_from_rotation
from gcs.estimation.bond import SLIDE_MIN_SAMPLES, SLIDE_MIN_SPAN_S, SLIDE_SPEED_M_S, SLIDE_WINDOW_S
from gcs.estimation.estimator import PadEstimate, PoseSample, estimate_step
from gcs.estimation.pad_frame import pad_frame
from gcs.mission.sequencer import Inputs, Phase, SeqState, step

from conftest import config_for

CFG, _, _ = config_for("slope60")
DT_S = 0.01
POS_SIGMA_M, ATT_SIGMA_RAD = 0.002, math.radians(0.5)
MU_SLIDING = 0.5


def fly_on_pad(pitch_deg: float, held: bool, seed: int) -> tuple[list[tuple[float, Phase]], list[str], float]:
    """FLARE over the last 0.3 s before the skids seat on a pad of ``pitch_deg`` and then whatever
    follows, until 1.5 s after the seating; returns the phases by time from the seating, the
    events and the seating time."""
    a = math.radians(pitch_deg)
    center = np.array([4.5, 0.0, -1.2])
    pad = PadEstimate(center, q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, a, 0.0])), 200, 0.0)
    frame = pad_frame(center, a, CFG.skid_depth_m)
    downslope = -np.array([math.cos(a), 0.0, -math.sin(a)])
    accel = 0.0 if held else GRAVITY_M_S2 * (math.sin(a) - MU_SLIDING * math.cos(a))
    rng = np.random.default_rng([seed, int(pitch_deg), int(held)])
    t_seat = 0.3
    # the flare's last 0.3 s: into the plate at 1.4 m/s and down it at 0.6 m/s (the default
    # helicopter's first contact on slope60), so that a fit reaching back before the contact
    # would read a slide that is not there
    st = SeqState(phase=Phase.FLARE, t_phase_s=t_seat - 0.5, phases=(("FLARE", t_seat - 0.5),),
                  flare_t_contact_s=0.5, pitch_cmd_rad=a)
    phases, events, est, t = [], [], None, 0.0
    while t - t_seat < 1.5 and st.phase in (Phase.FLARE, Phase.ABORT):
        s = t - t_seat
        if s < 0.0:
            pos = frame.touchdown_ned_m - (frame.normal_ned * 1.4 + downslope * 0.6) * s
        else:
            pos = frame.touchdown_ned_m + downslope * 0.5 * accel * s * s
        est = _sample(est, t, pos, a, rng)
        st, out = step(st, Inputs(t_s=t, est=est, est_fresh=True, pad=pad, link_ok=True, armed=True, guided=True,
                                  landed=False, dt_s=DT_S), CFG)
        phases.append((s, st.phase))
        events.extend(out.events)
        t += DT_S
    return phases, events, t_seat


def _sample(est, t, pos, theta, rng):
    rot = Rotation.from_rotvec(rng.normal(0.0, ATT_SIGMA_RAD, 3)) * Rotation.from_euler("ZYX", [0.0, theta, 0.0])
    return estimate_step(est, PoseSample("heli", t, pos + rng.normal(0.0, POS_SIGMA_M, 3),
                                         q_wxyz_from_rotation(rot), t))


@pytest.mark.parametrize("pitch_deg", [30.0, 45.0, 60.0, 75.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_vehicle_sliding_off_the_pad_is_recovered_at_once(pitch_deg, seed):
    phases, events, _ = fly_on_pad(pitch_deg, held=False, seed=seed)
    t_rec = next(s for s, p in phases if p is Phase.RECOVER)
    a = math.radians(pitch_deg)
    slid_m = 0.5 * GRAVITY_M_S2 * (math.sin(a) - MU_SLIDING * math.cos(a)) * t_rec ** 2
    assert slid_m < 0.1, (pitch_deg, t_rec, slid_m)     # a few centimetres down a 1.2 m plate
    if pitch_deg >= 45.0:                                 # fast slides: seen by the slide test itself
        assert t_rec <= CFG.slide_check_after_s + 0.12, (pitch_deg, t_rec)
        assert any("sliding on the pad" in e for e in events)


@pytest.mark.parametrize("pitch_deg", [30.0, 45.0, 60.0, 75.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_held_vehicle_is_never_read_as_sliding(pitch_deg, seed):
    phases, events, _ = fly_on_pad(pitch_deg, held=True, seed=seed)
    assert not any("sliding" in e for e in events), events
    assert all(p is not Phase.RECOVER for _, p in phases)
    assert phases[-1][1] is Phase.BONDED          # the flare ends, the pull-off finds it held


def test_the_threshold_stands_well_clear_of_the_fit_noise():
    """SLIDE_SPEED_M_S against the in-plane speed a held vehicle reads on the 0.1 s fit, over
    many noisy windows (gcs/estimation/bond.py derives it; this checks the derivation)."""
    from gcs.estimation.motion import fit_motion
    a = math.radians(60.0)
    n = np.array([-math.sin(a), 0.0, -math.cos(a)])
    rng = np.random.default_rng(7)
    est, speeds = None, []
    for k in range(3000):
        est = _sample(est, k * DT_S, np.array([4.0, 0.0, -1.0]), a, rng)
        m = fit_motion(est, SLIDE_WINDOW_S, SLIDE_MIN_SAMPLES, SLIDE_MIN_SPAN_S)
        if m is not None:
            v = m.vel_ned_m_s
            speeds.append(float(np.linalg.norm(v - (v @ n) * n)))
    assert max(speeds) < 0.5 * SLIDE_SPEED_M_S, max(speeds)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_vehicle_pivoting_onto_the_plate_is_not_read_as_sliding(seed):
    """Touching 18 deg short of aligned, a held vehicle pivots onto the plate about its rear skid
    ends at 3 rad/s: its CG swings across the plate at about the skid depth times that rate
    (0.5 m/s), its skids stay where they are. The slide test judges the skid plane's point, so
    the seating is not a slide; the CG's own motion would have read one (found in the default
    world's slope45 flight and a slope60 fault flight once contacts came 15 to 19 deg short)."""
    from gcs.estimation.bond import sliding
    a, d, half_skid = math.radians(60.0), CFG.skid_depth_m, 0.2
    frame = pad_frame(np.array([4.5, 0.0, -1.2]), a, d)
    pose = lambda th: Rotation.from_euler("ZYX", [0.0, th, 0.0])       # noqa: E731
    pivot = frame.touchdown_ned_m + pose(a).apply([-half_skid, 0.0, d])  # the rear skid ends, on the plate
    rng = np.random.default_rng([seed, 45])
    est = None
    for k in range(11):
        th = min(a, a - math.radians(18.0) + 3.0 * k * DT_S)
        est = _sample(est, k * DT_S, pivot - pose(th).apply([-half_skid, 0.0, d]), th, rng)
    assert not sliding(est, frame.normal_ned, d)
    assert sliding(est, frame.normal_ned, 0.0)
