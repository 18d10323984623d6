"""A flare whose every thrust law misses the plate is called missed and recovered at once (issue 11).

Found in a held-out lab run (seed 2037, flown with an earlier fit of the flare model): from
0.06 s into the flare the planner's best contact was the plate's lower edge; it cut the thrust
to fall onto it, and the vehicle fell past the edge to the floor at 3.4 m/s. Here the
sequencer's FLARE runs on the real estimator and planner with a vehicle 0.5 m off a 60 deg
pad, beside its lower edge, falling at 2.4 m/s: no law can put it on the plate.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation
from gcs.estimation.estimator import PadEstimate, PoseSample, estimate_step
from gcs.estimation.pad_frame import pad_frame
from gcs.mission.sequencer import AbortReason, Inputs, Phase, SeqState, step

from conftest import config_for

CFG, _, _ = config_for("slope60")
DT_S = 0.01


def fly(start_ned_m: np.ndarray, vel_ned_m_s: np.ndarray, pitch_rad: float, ticks: int):
    a = math.radians(60.0)
    center = np.array([4.5, 0.0, -1.2])
    pad = PadEstimate(center, q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, a, 0.0])), 200, 0.0)
    q = q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, pitch_rad, 0.0]))
    st = SeqState(phase=Phase.FLARE, t_phase_s=0.0, phases=(("FLARE", 0.0),), flare_t_contact_s=0.7,
                  pitch_cmd_rad=pitch_rad, flare_cmds_rad=(pitch_rad,) * 20)
    est, events, t = None, [], -0.2
    while t < ticks * DT_S:
        est = estimate_step(est, PoseSample("heli", t, start_ned_m + vel_ned_m_s * t, q, t))
        if t >= 0.0:
            st, out = step(st, Inputs(t_s=t, est=est, est_fresh=True, pad=pad, link_ok=True, armed=True,
                                      guided=True, landed=False, dt_s=DT_S), CFG)
            events.extend(out.events)
            if st.phase is not Phase.FLARE:
                return st, events, t
        t = round(t + DT_S, 6)
    return st, events, t


def test_a_flare_that_can_only_miss_the_plate_recovers():
    a = math.radians(60.0)
    frame = pad_frame(np.array([4.5, 0.0, -1.2]), a, CFG.skid_depth_m)
    downslope = -np.array([math.cos(a), 0.0, -math.sin(a)])
    start = frame.touchdown_ned_m + 0.5 * frame.normal_ned + 0.55 * downslope
    st, events, t = fly(start, np.array([0.0, 0.0, 2.4]), math.radians(52.0), 30)
    assert st.phase is Phase.RECOVER and st.abort_reason is AbortReason.MISSED, events
    assert any("best plan misses the plate" in e for e in events), events
    assert t <= (CFG.off_plate_ticks + 1) * DT_S          # three re-plans, not the rest of the flare


def test_a_flare_on_its_way_to_the_plate_flies_on():
    """The same vehicle 0.5 m off the pad's centre, closing on it at 1 m/s: no miss called."""
    a = math.radians(60.0)
    frame = pad_frame(np.array([4.5, 0.0, -1.2]), a, CFG.skid_depth_m)
    start = frame.touchdown_ned_m + 0.5 * frame.normal_ned
    st, events, _ = fly(start, -1.0 * frame.normal_ned, math.radians(52.0), 30)
    assert not any("misses the plate" in e for e in events), events
