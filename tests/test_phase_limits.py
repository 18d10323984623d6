"""Every phase ends (issue 11): from any phase and any input sequence, the sequencer reaches DONE
within the sum of the phase limits (gcs.mission.sequencer.flight_limit_s), each visit to a
phase lasts at most its limit (phase_limit_s) and no phase is entered more often than
phase_visits allows.

Seeded random sequences (numpy's default_rng, one seed per case, so a failure replays
exactly): inputs drawn from a pool that mixes healthy ones (link up, mocap fresh, armed,
guided), so that the phases' own rules get their turn, with adversarial ones (a vehicle that
never arms, never disarms, never lands, mocap and link that come and go, a vehicle stuck on
the pad), and time steps from 10 ms to 2.5 s.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gcs.mission.sequencer import (Inputs, Phase, SeqState, flight_limit_s, phase_limit_s, phase_visits, step)

from gcs.control.excitation import ExciteParams, schedule
from gcs.control.probe import ProbeParams

from test_sequencer import (AT_HOVER, AT_RECOVER, CFG, OCFG, ON_GROUND, ON_THE_PAD, N, P_TD, PAD, RUNUP_S, est,
                            glide)

ESTIMATES = [None, ON_GROUND, AT_HOVER, AT_RECOVER, ON_THE_PAD, glide(0.3), glide(0.65), glide(1.5),
             est([3.0, 2.0, -2.0]), est(P_TD + 0.5 * N, 0.5 * N), est([0.0, 0.0, -0.5], [0.0, 0.0, 0.5]),
             est(P_TD, 0.1 * N, ON_THE_PAD.rot)]
DT_S = (0.01, 0.05, 0.2, 1.0, 2.5)
# with an excitation schedule: HOVER -> EXCITE -> LAND (the pad kept, so that every phase can be
# started from)
ECFG = replace(CFG, excitation=schedule(CFG.hover_pos_ned_m, CFG.hover_yaw_rad, ExciteParams()))
PCFG = replace(CFG, probe=ProbeParams())      # a landing with the response probe: HOVER -> PROBE -> HOVER
DT_MAX_S = max(DT_S)


def random_inputs(rng: np.random.Generator, t: float) -> Inputs:
    e = ESTIMATES[rng.integers(len(ESTIMATES))]
    healthy = rng.random() < 0.5
    b = (lambda p=0.5: bool(rng.random() < p))
    return Inputs(
        t_s=t, est=e, est_fresh=e is not None and (healthy or b(0.8)), pad=PAD if b(0.9) else None,
        link_ok=healthy or b(0.9), armed=healthy or b(0.7), guided=healthy or b(0.8), landed=b(0.3),
        runup_s=[None, RUNUP_S, 1e6][rng.integers(3)], rpm_ok=[None, False, True][rng.integers(3)],
        operator_abort=b(0.05), crash=None if healthy or b(0.98) else "tumbling 14 rad/s",
        battery_low=b(0.1), dt_s=float(DT_S[rng.integers(len(DT_S))]), mocap_rate_ok=healthy or b(0.8),
        params_ok=healthy or b(0.8), link_fresh=healthy or b(0.9))


def fly(phase: Phase, seed: int, cfg) -> tuple[SeqState, float, list[tuple[Phase, float]]]:
    rng = np.random.default_rng([seed, list(Phase).index(phase)])
    s = SeqState(phase=phase, t_phase_s=0.0, phases=((phase.value, 0.0),), after_abort=bool(rng.random() < 0.5))
    t, limit = 0.0, flight_limit_s(cfg) + sum(phase_visits(p, cfg) for p in Phase) * DT_MAX_S
    visits: list[tuple[Phase, float]] = [(phase, 0.0)]
    while s.phase is not Phase.DONE and t <= limit:
        i = random_inputs(rng, t)
        t += i.dt_s
        prev = s.phase
        s, _ = step(s, replace(i, t_s=t), cfg)
        in_phase_s = t - visits[-1][1]
        lim = phase_limit_s(prev, cfg)
        # a visit ends by its limit, give or take the one step that crossed it
        assert in_phase_s <= lim + i.dt_s + 1e-9, (prev, in_phase_s, lim)
        if s.phase is not prev or s.t_phase_s == t and len(s.phases) > len(visits):
            visits.append((s.phase, t))
    return s, t, visits


@pytest.mark.parametrize("cfg", [CFG, OCFG, ECFG, PCFG], ids=["closed_loop", "open_loop", "identify", "probe"])
@pytest.mark.parametrize("phase", [p for p in Phase if p is not Phase.DONE], ids=lambda p: p.value)
def test_every_phase_reaches_done_within_the_sum_of_the_limits(phase, cfg):
    slowest = 0.0
    for seed in range(25):
        s, t, visits = fly(phase, seed, cfg)
        assert s.phase is Phase.DONE, (seed, [p.value for p, _ in visits][-10:])
        assert s.outcome is not None
        assert t <= flight_limit_s(cfg) + len(visits) * DT_MAX_S
        for p in Phase:
            assert sum(1 for v, _ in visits if v is p) <= phase_visits(p, cfg) + (p is phase), (seed, p)
        slowest = max(slowest, t)
    assert slowest > 0.0


def test_the_limits_cover_every_phase_but_done():
    assert {p for p in Phase if phase_limit_s(p, CFG) is None} == {Phase.DONE}
    assert all(phase_limit_s(p, CFG) > 0.0 for p in Phase if p not in (Phase.DONE, Phase.EXCITE, Phase.PROBE))
    assert phase_limit_s(Phase.EXCITE, CFG) == 0.0 and phase_limit_s(Phase.EXCITE, ECFG) > 40.0
    assert phase_limit_s(Phase.PROBE, CFG) == 0.0 and phase_limit_s(Phase.PROBE, PCFG) == pytest.approx(1.1)
    assert flight_limit_s(CFG) == pytest.approx(sum(phase_visits(p, CFG) * (phase_limit_s(p, CFG) or 0.0)
                                                    for p in Phase))


def test_a_vehicle_stuck_on_the_pad_in_recover_is_put_down_not_flown_at_full_collective():
    """The issue's hang: RECOVER commanded collective 1.00 to a bonded vehicle for as long as it
    ran. Now, on the pad: the pull-off's modest thrust, and after recover_stuck_s still: BONDED."""
    s = SeqState(phase=Phase.RECOVER, t_phase_s=0.0, phases=(("RECOVER", 0.0),), after_abort=True, recoveries=1)
    t = 0.0
    while s.phase is Phase.RECOVER and t < CFG.recover_max_s:
        t += 0.05
        s, out = step(s, Inputs(t_s=t, est=ON_THE_PAD, est_fresh=True, pad=PAD, link_ok=True, armed=True,
                                guided=True, landed=False), CFG)
        if s.phase is Phase.RECOVER:
            assert out.guidance.collective < 0.8
    assert s.phase is Phase.BONDED and t == pytest.approx(CFG.recover_stuck_s, abs=0.06)
