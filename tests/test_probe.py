"""The response probe (gcs/control/probe.py) and its phase: the pitch doublet flown before the
approach, the response delay read from it, and the switch and flare planned with that delay.

The vehicle here is the planner's own pitch model run with a delay the ground station does not
know, plus mocap-like noise: what the fit must recover. The probe's flight against the SITL's
rotor and servos is measured in the integration test and the campaigns (docs/performance.md)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gcs.control.flare import _pitch_step, _response_args, delay_steps
from gcs.control.probe import ProbeParams, fit_extra_delay, probe_pitch_cmd_rad, probed_model
from gcs.mission.missionfile import MissionError, load_mission
from gcs.mission.sequencer import Flare, Hover, Phase, step

from conftest import MISSIONS, config_for
from test_sequencer import AT_HOVER, CFG, est, inp, state

P = ProbeParams()
M = CFG.flare_model


def vehicle_pitch(cmds, m, theta0=0.0, noise_rad=0.0, seed=0) -> np.ndarray:
    """The pitch one tick after each command, from ``m``'s response (its delay included)."""
    rng = np.random.default_rng(seed)
    n, args = delay_steps(m), _response_args(m)
    th, q, tt, wt, out = theta0, 0.0, theta0, 0.0, []
    for i in range(len(cmds)):
        c = cmds[i - n] if i >= n else theta0
        th, q, tt, wt = _pitch_step(th, q, tt, wt, c, *args)
        out.append(th + noise_rad * rng.standard_normal())
    return np.array(out)


def probe_cmds(theta0: float = 0.0) -> list[float]:
    return [probe_pitch_cmd_rad(k * M.dt_s, theta0, P) for k in range(int(round(P.duration_s / M.dt_s)))]


def test_the_doublet_goes_nose_up_then_down_then_holds_then_ends():
    assert probe_pitch_cmd_rad(0.0, 0.1, P) == pytest.approx(0.1 + P.step_rad)
    assert probe_pitch_cmd_rad(P.step_s + 0.01, 0.1, P) == pytest.approx(0.1 - P.step_rad)
    assert probe_pitch_cmd_rad(2 * P.step_s + 0.01, 0.1, P) == pytest.approx(0.1)
    assert probe_pitch_cmd_rad(P.duration_s, 0.1, P) is None


@pytest.mark.parametrize("extra_s", [-0.03, 0.0, 0.02, 0.05, 0.08])
def test_the_fit_reads_the_delay_it_was_not_told_at_lab_noise(extra_s):
    cmds = probe_cmds(0.05)
    meas = vehicle_pitch(cmds, replace(M, delay_s=M.delay_s + extra_s), 0.05, noise_rad=math.radians(0.3), seed=3)
    fit = fit_extra_delay(meas, cmds, 0.05, 0.0, M, P)
    assert fit.extra_delay_s == pytest.approx(extra_s)
    assert fit.samples == len(cmds)
    assert fit.rms_rad < math.radians(0.5)                       # the noise, no model error left
    assert probed_model(M, fit).delay_s == pytest.approx(M.delay_s + extra_s)


def test_a_delay_past_the_candidates_reads_as_the_largest_and_a_short_record_is_refused():
    cmds = probe_cmds()
    fit = fit_extra_delay(vehicle_pitch(cmds, replace(M, delay_s=M.delay_s + 0.15)), cmds, 0.0, 0.0, M, P)
    assert fit.extra_delay_s == max(P.extra_delays_s)
    with pytest.raises(ValueError, match="too few"):
        fit_extra_delay([0.0] * 5, [0.1] * 5, 0.0, 0.0, M, P)


PCFG = replace(CFG, probe=P)


def fly_probe(cfg, extra_s: float, dt_s: float = 0.01, gap_s: tuple[float, float] = (0.0, 0.0)):
    """HOVER after its hold -> PROBE, flown against the model with ``extra_s`` more delay;
    mocap silent between ``gap_s`` (from the probe's start): the estimate holds its last sample."""
    t = 10.0
    s, out = step(state(Phase.HOVER, t - cfg.hold_s - 0.01), inp(t, AT_HOVER), cfg)
    assert s.phase is Phase.PROBE and "response probe" in out.events
    vehicle = replace(cfg.flare_model, delay_s=cfg.flare_model.delay_s + extra_s)
    n, args = delay_steps(vehicle), _response_args(vehicle)
    th, q, tt, wt, sent, seen, t0, e = 0.0, 0.0, 0.0, 0.0, [], [], t, None
    while s.phase is Phase.PROBE:
        t += dt_s
        if e is None or not gap_s[0] <= t - t0 < gap_s[1]:
            e = est(cfg.hover_pos_ned_m, rot=Rotation.from_euler("ZYX", [0.0, th, 0.0]), t=t)
        s, out = step(s, inp(t, e), cfg)
        seen += out.events
        if isinstance(out.guidance, Flare):
            assert out.guidance.thrust_n is None          # the vertical loop holds the height
            assert out.guidance.z_m == cfg.hover_pos_ned_m[2]
            sent.append(out.guidance.pitch_cmd_rad)
            for _ in range(int(round(dt_s / cfg.flare_model.dt_s))):
                c = sent[-1 - n] if len(sent) > n else 0.0
                th, q, tt, wt = _pitch_step(th, q, tt, wt, c, *args)
    return s, out, seen, sent


def test_the_probe_phase_reads_the_delay_and_the_approach_plans_with_it():
    s, out, seen, sent = fly_probe(PCFG, 0.03)
    assert s.phase is Phase.HOVER and isinstance(out.guidance, Hover)
    assert max(sent) == pytest.approx(P.step_rad) and min(sent) == pytest.approx(-P.step_rad)
    assert s.probe_fit.extra_delay_s == pytest.approx(0.03)
    assert s.flare_model.delay_s == pytest.approx(M.delay_s + 0.03)
    assert any(e.startswith("probe: response delay 0.13 s") for e in seen)
    # the hover is held again, then the approach: no second probe
    t = s.t_phase_s + PCFG.hold_s + 0.01
    s2, out = step(s, inp(t, AT_HOVER), PCFG)
    assert s2.phase is Phase.APPROACH and s2.flare_model is s.flare_model


def test_a_probe_with_missed_ticks_is_not_fitted_and_the_vehicle_files_delay_is_flown():
    s, _, seen, _ = fly_probe(PCFG, 0.03, dt_s=0.02)
    assert s.phase is Phase.HOVER and s.flare_model is None
    assert any("not fitted" in e for e in seen)


def test_no_probe_without_the_mission_key():
    t = 10.0
    s, _ = step(state(Phase.HOVER, t - CFG.hold_s - 0.01), inp(t, AT_HOVER), CFG)
    assert s.phase is Phase.APPROACH


def test_an_operator_abort_in_the_probe_lands():
    s, _ = step(state(Phase.PROBE, 0.0), inp(0.05, AT_HOVER, operator_abort=True), PCFG)
    assert s.phase is Phase.LAND and s.after_abort


def test_the_mission_key_reaches_the_config_and_is_refused_without_a_closed_loop_flare(tmp_path):
    cfg, _, _ = config_for("slope75")
    assert cfg.probe is not None and cfg.probe.step_rad == pytest.approx(math.radians(15.0))
    text = (MISSIONS / "abort_demo.yaml").read_text()
    bad = tmp_path / "probe_open_loop.yaml"
    bad.write_text(text.replace("flare:\n", "flare:\n  probe_step_deg: 15\n", 1)
                   .replace("../vehicles/", str(MISSIONS.parent / "vehicles") + "/"))
    with pytest.raises(MissionError, match="flare.probe_step_deg"):
        load_mission(bad)


def test_a_mocap_gap_in_the_probe_is_not_scored():
    """Seen in a lab world run: 0.18 s of mocap lost mid-doublet, the estimate holding its pitch;
    scored, it read +0.02 s for a 27 ms servo. Only the ticks with a new sample are scored."""
    s, _, seen, _ = fly_probe(PCFG, 0.0, gap_s=(0.32, 0.42))
    # the ticks more than 35 ms into the gap are not scored: 7 of the 10
    assert s.probe_fit.extra_delay_s == pytest.approx(0.0) and s.probe_fit.samples == 103
    assert s.probe_fit.rms_rad < math.radians(0.1)
    s, _, seen, _ = fly_probe(PCFG, 0.0, gap_s=(0.3, 0.5))          # a fifth of the probe: not fitted
    assert s.flare_model is None and any("pitch measurements fresh (mocap gaps), not fitted" in e for e in seen)
