"""The pull-off test against a vehicle that is held and one that merely rests (issue 11).

A bonded vehicle and one resting unbonded on a shallow pad are both still: the old bond test
could not tell them apart. Here the sequencer's ABORT flies its pull-off guidance into a small
planar model of the vehicle on the pad, seen through the stress world's mocap noise (2 mm,
0.5 deg, worlds/stress.yaml) and the real estimator, and must say BONDED for the held one and
RECOVER for the one that rests, on every pad pitch.

The model (deliberately not the SITL's, and slower than it where it matters): a point mass of
the vehicle file's weight; thrust along the body's -z, a first-order lag of 0.1 s after a 40 ms
delay from the commanded collective (the stress world's slowest servo and rotor), through the
vehicle file's collective map; body pitch following the command with the same lag. On the pad:
no penetration, Coulomb friction 0.8 static and 0.5 sliding (the SITL's skid contact,
sitl/physics/pad.py). Held: the vehicle does not move, whatever it is commanded.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import GRAVITY_M_S2, q_wxyz_from_rotation
from gcs.control.guidance import OpenLoopAttitude
from gcs.estimation.estimator import PadEstimate, PoseSample, estimate_step
from gcs.estimation.pad_frame import pad_frame
from gcs.mission.sequencer import AbortReason, Inputs, Phase, SeqState, step

from conftest import config_for

CFG, _, _ = config_for("slope10")
MASS_KG = 1.3
DT_S = 0.01
LAG_S, DELAY_S = 0.1, 0.04
POS_SIGMA_M, ATT_SIGMA_RAD = 0.002, math.radians(0.5)


def pull_off_test(pitch_deg: float, held: bool, seed: int = 0) -> tuple[SeqState, float, float]:
    """Fly ABORT from rest on a pad of ``pitch_deg``; returns the state it left ABORT in (or the
    last one), the time it took, and the most collective commanded in ABORT."""
    a = math.radians(pitch_deg)
    center = np.array([4.0, 0.0, -1.0])
    pad_rot = Rotation.from_euler("ZYX", [0.0, a, 0.0])
    pad = PadEstimate(center, q_wxyz_from_rotation(pad_rot), 200, 0.0)
    frame = pad_frame(center, a, CFG.skid_depth_m)
    n = frame.normal_ned
    pos = np.array(frame.touchdown_ned_m, float)
    vel = np.zeros(3)
    theta, thrust = a, 0.0
    rng = np.random.default_rng([seed, int(pitch_deg)])
    weight = MASS_KG * GRAVITY_M_S2
    per_coll = weight / (CFG.hover_collective - CFG.zero_thrust_collective)
    commands = [CFG.zero_thrust_collective] * int(round(DELAY_S / DT_S))
    est, t = None, 0.0
    for _ in range(50):                         # 0.5 s resting on the pad, rotor idle, before the abort
        est = _sample(est, t, pos, theta, rng)
        t += DT_S
    st = SeqState(phase=Phase.ABORT, t_phase_s=t, phases=(("ABORT", t),), abort_reason=AbortReason.LANDING_SEQUENCE)
    t0, coll_max = t, 0.0
    while st.phase is Phase.ABORT and t - t0 < 5.0:
        st, out = step(st, Inputs(t_s=t, est=est, est_fresh=True, pad=pad, link_ok=True, armed=True, guided=True,
                                  landed=False, dt_s=DT_S), CFG)
        g = out.guidance
        coll = g.collective if isinstance(g, OpenLoopAttitude) else CFG.zero_thrust_collective
        coll_max = max(coll_max, coll) if st.phase is Phase.ABORT else coll_max
        theta_cmd = g.pitch_rad if isinstance(g, OpenLoopAttitude) else theta
        commands.append(coll)
        thrust_cmd = max(0.0, (commands.pop(0) - CFG.zero_thrust_collective) * per_coll)
        k = DT_S / LAG_S
        thrust += k * (thrust_cmd - thrust)
        if not held:
            theta += k * (theta_cmd - theta)
            force = thrust * np.array([-math.sin(theta), 0.0, -math.cos(theta)]) + np.array([0.0, 0.0, weight])
            height = float((pos - frame.touchdown_ned_m) @ n)
            if height <= 1e-9 and force @ n <= 0.0:      # pressed into the pad: the plate pushes back
                f_n = -float(force @ n)
                f_t = force + f_n * n
                v_t = vel - (vel @ n) * n
                if np.linalg.norm(v_t) < 1e-6 and np.linalg.norm(f_t) <= 0.8 * f_n:
                    force = np.zeros(3)                  # static friction holds it
                else:
                    d = v_t if np.linalg.norm(v_t) >= 1e-6 else f_t
                    force = f_t - 0.5 * f_n * d / np.linalg.norm(d)
                vel = vel - min(0.0, float(vel @ n)) * n
            vel = vel + force / MASS_KG * DT_S
            pos = pos + vel * DT_S
        t += DT_S
        est = _sample(est, t, pos, theta, rng)
    return st, t - t0, coll_max


def _sample(est, t, pos, theta, rng):
    rot = Rotation.from_rotvec(rng.normal(0.0, ATT_SIGMA_RAD, 3)) * Rotation.from_euler("ZYX", [0.0, theta, 0.0])
    return estimate_step(est, PoseSample("heli", t, pos + rng.normal(0.0, POS_SIGMA_M, 3), q_wxyz_from_rotation(rot),
                                         t))


@pytest.mark.parametrize("pitch_deg", [0.0, 5.0, 10.0, 15.0, 25.0, 60.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_pull_off_tells_a_held_vehicle_from_one_resting_on_the_pad(pitch_deg, seed):
    held, t_held, c_held = pull_off_test(pitch_deg, held=True, seed=seed)
    rest, t_rest, c_rest = pull_off_test(pitch_deg, held=False, seed=seed)
    assert held.phase is Phase.BONDED, (pitch_deg, held.phase)
    assert rest.phase is Phase.RECOVER, (pitch_deg, rest.phase)
    assert CFG.pull_min_s <= t_held <= CFG.pull_max_s + DT_S     # a decision within the pull-off's window
    assert t_rest <= CFG.pull_min_s                               # the one that follows is seen before
    assert max(c_held, c_rest) < 0.8                              # never full collective


def test_without_the_pull_the_resting_vehicle_would_read_bonded():
    """The reason for the pull: at rest, with no thrust, a vehicle lying on a 10 deg pad is
    exactly as still as a bonded one (friction holds it: tan 10 deg < 0.8)."""
    from gcs.estimation.bond import looks_bonded
    from gcs.estimation.pad_frame import alignment_rad, height_above_plane_m
    a = math.radians(10.0)
    frame = pad_frame(np.array([4.0, 0.0, -1.0]), a, CFG.skid_depth_m)
    rng = np.random.default_rng(3)
    est = None
    for k in range(60):
        est = _sample(est, 0.01 * k, np.array(frame.touchdown_ned_m, float), a, rng)
    assert looks_bonded(est, height_above_plane_m(est.pos_ned_m, frame), alignment_rad(est.dcm, frame.normal_ned))
