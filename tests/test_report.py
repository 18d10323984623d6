"""The flight's record, ticks.csv row, summary and dashboard snapshot (gcs/app/report.py): pure
functions of plain values, checked without a runner, a link or a socket."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation

from conftest import config_for
from gcs.app import report
from gcs.control.cascade import ControlState
from gcs.control.guidance import Approach, AttitudeTarget, Hover, guide
from gcs.estimation.estimator import Estimate, PadEstimate
from gcs.io.recorder import TICK_COLUMNS
from gcs.io.vehicle_events import StatusText, VehicleStatus, fold
from gcs.estimation.pad_frame import touchdown_point
from gcs.mission.sequencer import Phase, SeqState
from gcs.view.dashboard import Snapshot, plain_line, render_text

SUMMARY_KEYS = {"mission", "outcome", "abort_reason", "sim_time_s", "wall_time_s", "real_time_factor", "hover_error_m", "touchdown",
                "pad_pitch_deg", "approach_heading_deg", "corridor", "phases", "flare", "probe", "link", "mocap", "preflight_failure", "sitl_truth",
                "tick_wall_ms", "realtime", "lockstep", "commands"}     # docs/architecture.md "Summary JSON"


MODEL = config_for("slope60")[1]


def est_at(pos, vel=(0.0, 0.0, 0.0), rot=None, t=10.0) -> Estimate:
    return Estimate(t, t, np.array(pos, float), np.array(vel, float), rot or Rotation.identity(), np.zeros(3))


@pytest.fixture(scope="module")
def slope():
    cfg, _, gains = config_for("slope60")
    pitch = cfg.pad_nominal_pitch_rad
    pad = PadEstimate(np.asarray(cfg.pad_nominal_center_ned_m, float), q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0, pitch, 0])), 50, 1.0)
    return cfg, gains, pad


def summary_of(st=SeqState(), rec=report.FlightRecord(), **kw):
    args = dict(mission="m", st=st, rec=rec, sim_time_s=16.0004, wall_time_s=7.12345, pad_nominal_pitch_rad=None,
                link_rx=10, link_tx=5, link_bad=0, link_foreign=1, straggler_timeouts=0, mocap_received=3,
                mocap_bad=0, mocap_rejected=None, tick_wall_s=[], sitl_truth=None)
    args.update(kw)
    return report.summary(**args)


def test_summary_has_every_documented_key():
    s = summary_of()
    assert set(s) == SUMMARY_KEYS
    assert s["outcome"] == "failsafe" and s["abort_reason"] == "none"      # stopped before DONE
    assert (s["sim_time_s"], s["wall_time_s"]) == (16.0, 7.123)
    assert s["hover_error_m"] == {"rms": None, "max": None} and s["touchdown"] is None
    assert s["corridor"] == {"max_excursion_m": 0.0, "min_margin_m": None, "violated": False}
    assert set(s["link"]) == {"rx", "tx", "bad_packets", "foreign", "lockstep_straggler_timeouts"}
    assert s["tick_wall_ms"] is None and s["lockstep"] is None


def test_the_summary_reports_the_probe_fitted_or_not(slope):
    from gcs.control.probe import ProbeFit
    cfg, _, _ = slope
    assert summary_of()["probe"] is None                                      # none flown
    fit = ProbeFit(0.02, math.radians(1.5), 110)
    st = replace(SeqState(), probe_fit=fit, flare_model=replace(cfg.flare_model, delay_s=cfg.flare_model.delay_s + 0.02))
    assert summary_of(st)["probe"] == {"fitted": True, "ticks": 110, "extra_delay_s": 0.02,
                                       "delay_s": pytest.approx(cfg.flare_model.delay_s + 0.02),
                                       "pitch_rms_deg": pytest.approx(1.5)}
    st = replace(SeqState(), probe_fit=ProbeFit(0.0, math.nan, 40))     # ticks missed: not fitted
    assert summary_of(st)["probe"] == {"fitted": False, "ticks": 40, "extra_delay_s": None, "delay_s": None,
                                       "pitch_rms_deg": None}


def test_summary_of_a_flight(slope):
    cfg, _, _ = slope
    st = replace(SeqState(), phase=Phase.DONE, outcome="bonded", corridor_min_margin_m=-0.25,
                 phases=(("PREFLIGHT", 0.0), ("DONE", 16.0)), flare_switch_x_m=3.5, flare_t_contact_s=0.37)
    s = summary_of(st, pad_nominal_pitch_rad=cfg.pad_nominal_pitch_rad, tick_wall_s=[0.001, 0.002, 0.003],
                   lockstep={"frames": 1600})
    assert s["outcome"] == "bonded" and s["pad_pitch_deg"] == 60.0
    assert s["corridor"] == {"max_excursion_m": 0.25, "min_margin_m": -0.25, "violated": True}
    assert s["phases"] == [{"name": "PREFLIGHT", "t_start_s": 0.0}, {"name": "DONE", "t_start_s": 16.0}]
    assert s["flare"] == {"switch_x_m": 3.5, "predicted_contact_s": 0.37}
    assert s["tick_wall_ms"]["ticks"] == 3 and s["tick_wall_ms"]["p50"] == pytest.approx(2.0)
    assert s["lockstep"] == {"frames": 1600}


def test_hover_error_is_recorded_in_the_first_hover_only(slope):
    cfg, _, _ = slope
    rec = report.FlightRecord()
    hover = replace(SeqState(), phase=Phase.HOVER)
    for d in (0.03, 0.04):
        rec = report.record(rec, hover, est_at(cfg.hover_pos_ned_m + [d, 0, 0]), None, 11.0, cfg)
    rec = report.record(rec, replace(hover, after_abort=True), est_at(cfg.hover_pos_ned_m + [1.0, 0, 0]), None, 12.0, cfg)
    assert rec.hover_n == 2 and rec.hover_max_m == pytest.approx(0.04)
    assert rec.hover_rms_m == pytest.approx(math.sqrt((0.03**2 + 0.04**2) / 2))
    assert report.record(rec, hover, None, None, 13.0, cfg) is rec           # no estimate: nothing


def test_touchdown_is_the_first_tick_at_the_plane_with_the_previous_speed(slope):
    cfg, _, pad = slope
    p_td, n = touchdown_point(pad.center_ned_m, pad.pitch_rad, cfg)
    flare = replace(SeqState(), phase=Phase.FLARE)
    v_prev = -0.9 * n + np.array([0.0, 0.1, 0.0])
    rec = report.record(report.FlightRecord(), flare, est_at(p_td + 0.3 * n, v_prev), pad, 14.60, cfg)
    assert rec.touchdown is None
    on = est_at(p_td + 0.01 * n + np.array([0.0, 0.02, 0.0]), np.zeros(3))
    rec = report.record(rec, flare, on, pad, 14.6401, cfg)
    td = rec.touchdown
    assert td.t_s == 14.64 and td.pos_err_m == pytest.approx(0.02)
    assert td.normal_speed_m_s == pytest.approx(0.9) and td.tangential_speed_m_s == pytest.approx(0.1)
    later = report.record(rec, replace(flare, phase=Phase.ABORT), est_at(p_td, -2.0 * n), pad, 14.7, cfg)
    assert later.touchdown == td                                             # the first one stays
    aligned = Rotation.from_euler("ZYX", [0, pad.pitch_rad, 0])
    bonded = report.record(later, replace(flare, phase=Phase.BONDED), est_at(p_td, rot=aligned), pad, 15.3, cfg)
    assert bonded.touchdown.att_err_deg == pytest.approx(0.0, abs=1e-6)     # the final misalignment
    assert list(bonded.touchdown.as_dict()) == ["t_s", "pos_err_m", "normal_speed_m_s", "tangential_speed_m_s",
                                                "att_err_deg", "first_att_err_deg"]
    assert bonded.touchdown.first_att_err_deg == td.first_att_err_deg == td.att_err_deg    # the first, kept


def test_tick_row_fills_known_columns_only(slope):
    cfg, _, pad = slope
    tgt = AttitudeTarget(0.56, 0.01, -0.02, 0.0)
    row = report.tick_row(12.5, Phase.APPROACH, ("approach", "x"), est_at([1.0, 0.0, -1.5]), tgt,
                          ControlState(0.1, 0.2, 0.3), pad, cfg)
    assert set(row) <= set(TICK_COLUMNS)
    assert row["phase"] == "APPROACH" and row["event"] == "approach | x" and row["collective"] == 0.56
    assert row["i_vz_m_s"] == 0.3 and row["pad_pitch_rad"] == pytest.approx(math.radians(60))
    bare = report.tick_row(0.01, Phase.PREFLIGHT, (), None, None, ControlState(), None, cfg)
    assert set(bare) == {"t_s", "phase", "event", "i_u_m_s", "i_v_m_s", "i_vz_m_s"}


def test_tick_row_logs_the_references_the_loops_tracked(slope):
    """Issue 14: the plots draw position and velocity against their references, so the row
    carries them; an axis no loop closes on (the approach's along-track position) stays empty
    rather than logging a made-up reference. With the pad known, the distance to its
    touchdown point; the collective's limit flag is the dashboard's rule."""
    from gcs.control.guidance import Approach, Hover, guide
    cfg, gains, pad = slope
    _, model, _ = config_for("slope60")
    est = est_at([1.0, 0.1, -1.5], vel=[2.0, 0.0, 0.3])
    g = Approach(y_m=0.0, z_m=-1.6, vx_m_s=3.0, vz_ff_m_s=0.5, yaw_rad=0.0)
    tgt, _, ref = guide(g, est, ControlState(), model, gains, 0.01)
    row = report.tick_row(12.5, Phase.APPROACH, (), est, tgt, ControlState(), pad, cfg, ref)
    assert set(row) <= set(TICK_COLUMNS)
    assert "x_cmd_m" not in row and (row["y_cmd_m"], row["z_cmd_m"]) == (0.0, -1.6)
    assert row["vx_cmd_m_s"] == 3.0                                     # the approach's speed, as flown
    # P-law on the 0.1 m cross-track error, the glide line's feed-forward on z
    assert row["vy_cmd_m_s"] == pytest.approx(-gains.lambda_p * 0.1)
    assert row["vz_cmd_m_s"] == pytest.approx(0.5 - gains.lambda_z * 0.1)
    p_td, _ = touchdown_point(pad.center_ned_m, pad.pitch_rad, cfg)
    assert row["pad_distance_m"] == pytest.approx(float(np.linalg.norm(est.pos_ned_m - p_td)))
    assert row["collective_saturated"] == int(tgt.collective >= 0.999 or tgt.collective <= 0.001)
    _, _, hover = guide(Hover(np.array([2.0, 0.0, -2.64]), 0.0), est, ControlState(), model, gains, 0.01)
    assert list(hover.pos_ned_m) == [2.0, 0.0, -2.64]
    assert report.tick_row(0.5, Phase.HOVER, (), est, AttitudeTarget(1.0, 0, 0, 0), ControlState(), None, cfg,
                           hover)["collective_saturated"] == 1


def test_snapshot_is_plain_values_and_renders(slope):
    cfg, gains, pad = slope
    vehicle = fold(VehicleStatus(), StatusText(6, "Arming motors"), 3.0)
    st = replace(SeqState(), phase=Phase.HOVER, t_phase_s=10.0, phases=(("PREFLIGHT", 0.0), ("HOVER", 10.0)))
    tgt = AttitudeTarget(1.0, gains.tilt_max_rad, 0.0, 0.0)
    snap = report.snapshot(now_s=12.0, mission="slope60", st=st, est=est_at(cfg.hover_pos_ned_m, t=11.99), target=tgt,
                           cs=ControlState(), pad=pad, vehicle=vehicle, cfg=cfg, tilt_max_rad=gains.tilt_max_rad,
                           runup_s=10.0, rpm=None, rates_hz=(50.0, 100.0, 100.0), link_rtt_s=None, link_bad=0,
                           mocap_rate_hz=100.0, mocap_bad=2, mocap_gaps=1, trend=((1.5, 0.0, 0.0, 0.61, 1.2),),
                           events=("12.00 hover",))
    assert isinstance(snap, Snapshot)
    assert snap.phase == "HOVER" and snap.phase_t_s == 2.0 and snap.collective_saturated and snap.tilt_saturated
    assert snap.statustext == ("Arming motors",) and snap.heartbeat_age_s is None and snap.landed_state == "?"
    assert snap.mocap_age_s == pytest.approx(0.01) and snap.pad_distance_m is not None
    assert all(isinstance(v, float) for v in snap.pos_ned_m)
    assert snap.mocap_bad_packets == 2 and snap.mocap_gaps == 1
    assert snap.trend_collective == (0.61,) and snap.trend_margin_m == (1.2,)
    assert snap.pos_cmd_ned_m is None and snap.vel_cmd_ned_m_s is None       # no reference given: dashes
    assert "HOVER" in render_text(snap) and "HOVER" in plain_line(snap)


def test_the_snapshot_carries_the_command_the_loops_tracked(slope):
    """The dashboard's command column (the first round dropped it before the snapshot)."""
    cfg, gains, pad = slope
    e = est_at(cfg.hover_pos_ned_m + np.array([0.0, 0.0, 0.2]), t=11.99)
    st = replace(SeqState(), phase=Phase.HOVER, t_phase_s=10.0, phases=(("HOVER", 10.0),))
    tgt, cs, ref = guide(Hover(cfg.hover_pos_ned_m, 0.0), e, ControlState(), MODEL, gains, 0.01)
    kw = dict(now_s=12.0, mission="slope60", est=e, target=tgt, cs=cs, pad=pad, vehicle=VehicleStatus(), cfg=cfg,
              tilt_max_rad=gains.tilt_max_rad, runup_s=10.0, rpm=None, rates_hz=(50.0, 100.0, 100.0), link_rtt_s=None,
              link_bad=0, mocap_rate_hz=100.0, mocap_bad=0, mocap_gaps=0, trend=(), events=())
    snap = report.snapshot(st=st, ref=ref, **kw)
    assert snap.pos_cmd_ned_m == pytest.approx(tuple(cfg.hover_pos_ned_m))
    assert snap.vel_cmd_ned_m_s[2] < 0.0                                    # 0.2 m low: climb (NED up)
    approach = Approach(0.0, float(cfg.hover_pos_ned_m[2]), 0.8, 0.0, 0.0)
    _, _, ref = guide(approach, e, ControlState(), MODEL, gains, 0.01)
    snap = report.snapshot(st=replace(st, phase=Phase.APPROACH), ref=ref, **kw)
    assert math.isnan(snap.pos_cmd_ned_m[0]) and snap.vel_cmd_ned_m_s[0] == pytest.approx(0.8)   # flown on speed
    assert "+0.80" in render_text(snap, 80, 24)


def test_truth_line_names_the_first_contact_and_the_bounces():
    from gcs.app.report import truth_line
    truth = {"verdict": "crashed", "bounces": 1,
             "first_contact": {"normal_speed_m_s": 0.62, "tangential_speed_m_s": 1.04, "alignment_deg": 7.1}}
    assert truth_line(truth) == ("sitl truth: crashed, first contact 0.62 m/s normal, 1.04 m/s tangential, "
                                 "7.1 deg, 1 bounce")
    assert truth_line({"verdict": "landed", "first_contact": None, "bounces": 0}) == "sitl truth: landed, 0 bounces"


def _summary(**changes) -> dict:
    """A flight summary with the keys ``exit_report`` reads (the shape ``report.summary`` writes)."""
    base = {"mission": "slope60", "outcome": "bonded", "abort_reason": "landing_sequence", "sim_time_s": 16.21,
            "wall_time_s": 6.04, "real_time_factor": 2.684, "pad_pitch_deg": 60.0,
            "touchdown": {"t_s": 14.32, "pos_err_m": 0.051, "normal_speed_m_s": 0.412, "tangential_speed_m_s": 0.118,
                          "att_err_deg": 1.23, "first_att_err_deg": 4.81},
            "corridor": {"max_excursion_m": 0.0, "min_margin_m": 0.42, "violated": False},
            "phases": [{"name": n, "t_start_s": t} for n, t in (("PREFLIGHT", 0.0), ("HOVER", 9.0), ("APPROACH", 12.0),
                                                              ("FLARE", 13.9), ("ABORT", 14.5), ("BONDED", 14.9),
                                                              ("DISARM", 15.9), ("DONE", 16.2))],
            "commands": {"failures": []}, "preflight_failure": None, "realtime": None, "sitl_truth": None,
            "log_dir": "logs/20261219-slope60"}
    base.update(changes)
    return base


def test_the_exit_report_of_a_bond():
    lines = report.exit_report(_summary(), events=[f"{t:7.2f} e{t}" for t in range(10)])
    assert lines[0] == "outcome: bonded (reason landing_sequence), sim 16.2 s, wall 6.0 s (2.7x real time)"
    assert lines[1] == ("first contact (ground station): t 14.32 s, 0.41 m/s normal, 0.12 m/s along the plate, "
                        "0.05 m from the touchdown point, misalignment 4.8 deg; 1.2 deg once bonded")
    assert "corridor: never left, closest 0.42 m inside" in lines and "failsafes: none" in lines
    assert lines[lines.index("last events:") + 1:-1] == [f"  {t:7.2f} e{t}" for t in range(4, 10)]   # the newest six
    assert lines[-1] == ("logs: logs/20261219-slope60 (figures: gcs plot logs/20261219-slope60; "
                         "playback: gcs replay logs/20261219-slope60)")


def test_the_exit_report_of_a_failsafe_names_its_cause():
    s = _summary(outcome="failsafe", abort_reason="mocap_lost", touchdown=None,
                 corridor={"max_excursion_m": 0.31, "min_margin_m": -0.31, "violated": True},
                 phases=[{"name": "HOVER", "t_start_s": 9.0}, {"name": "FAILSAFE_LAND", "t_start_s": 11.25}],
                 commands={"failures": [{"command": "DISARM", "result": "FAILED", "tries": 1, "t_sent_s": 33.32}]},
                 sitl_truth={"verdict": "crashed", "first_contact": None, "bounces": 0})
    lines = report.exit_report(s, events=["  11.25 mocap stale 0.35 s > 0.20 s"])
    assert "first contact (ground station): none, the pad was not touched" in lines
    assert "corridor: LEFT, by up to 0.31 m" in lines
    assert "failsafes: abort mocap_lost, FAILSAFE_LAND at 11.25 s" in lines
    assert "commands refused or unanswered: 1 (DISARM FAILED at 33.32 s)" in lines
    assert "sitl truth: crashed, 0 bounces" in lines and "    11.25 mocap stale 0.35 s > 0.20 s" in lines


def test_the_exit_report_of_an_operator_abort_is_no_failsafe():
    lines = report.exit_report(_summary(outcome="aborted", abort_reason="operator", touchdown=None))
    assert lines[0].startswith("outcome: aborted (reason operator)") and "failsafes: none" in lines


def test_the_run_up_follows_the_sequencers_estimate(slope):
    """No RPM sensor (ArduPilot's default): the dashboard shows the run-up the sequencer waits
    out, from the vehicle's run-up time, never a hard-coded governed speed."""
    cfg, _, _ = slope
    spool = replace(SeqState(), phase=Phase.SPOOL_UP, t_phase_s=20.0)
    wait = cfg.arming_delay_s + 10.0 + cfg.spool_margin_s
    assert report.runup_pct(spool, 20.0, True, 10.0, cfg) == 0.0
    assert report.runup_pct(spool, 20.0 + wait / 2, True, 10.0, cfg) == pytest.approx(50.0)
    assert report.runup_pct(spool, 20.0 + 2 * wait, True, 10.0, cfg) == 100.0
    assert report.runup_pct(spool, 21.0, True, None, cfg) is None                 # run-up time not read yet
    assert report.runup_pct(replace(spool, phase=Phase.HOVER), 40.0, True, 10.0, cfg) == 100.0
    assert report.runup_pct(replace(spool, phase=Phase.DONE), 40.0, False, 10.0, cfg) == 0.0


def test_the_exit_report_wraps_to_the_terminal_at_words():
    lines = report.exit_report(_summary(), events=["  25.50 " + "word " * 30], width=80)
    assert all(len(line) <= 79 for line in lines)
    k = next(i for i, line in enumerate(lines) if line.startswith("first contact (ground station)"))
    assert lines[0].startswith("outcome: bonded") and lines[k + 1].startswith("    plate,")   # continued, indented
    assert " ".join(x.strip() for x in lines) == " ".join(x.strip() for x in report.exit_report(
        _summary(), events=["  25.50 " + "word " * 30]))                      # the same words


def test_every_abort_reason_is_a_failsafe_or_a_decision():
    """A new or renamed reason must be classified, or the exit report's failsafe line would miss it."""
    from gcs.mission.sequencer import AbortReason
    assert report.FAILSAFE_REASONS | report.DECISION_REASONS == {r.value for r in AbortReason}
    assert not report.FAILSAFE_REASONS & report.DECISION_REASONS


def test_tick_row_carries_the_abort_reason_held(slope):
    cfg, _, pad = slope
    row = report.tick_row(20.0, Phase.RECOVER, (), None, None, ControlState(), pad, cfg, abort_reason="corridor")
    assert row["abort_reason"] == "corridor" and set(row) <= set(TICK_COLUMNS)
    assert "abort_reason" not in report.tick_row(5.0, Phase.HOVER, (), None, None, ControlState(), pad, cfg,
                                                 abort_reason="none")
