"""gcs/mission/sequencer.py: every phase transition and every abort reason that ``step`` can produce.

The configurations are the ground station's own (gcs.runner.build_config on missions/*.yaml);
inputs, estimates and states are built by hand so that each test pins one rule.
"""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation

from gcs.estimation.estimator import Estimate, PadEstimate
from gcs.control.approach import glide_angle_rad
from gcs.control.excitation import ExciteParams, schedule as excite_schedule
from gcs.control.probe import ProbeParams
from gcs.estimation.bond import looks_bonded
from gcs.estimation.pad_frame import alignment_rad, touchdown_point
from gcs.mission.sequencer import (FLIGHT_PHASES, HANDLERS, AbortReason, Approach, Brake, Flare, Hover, Idle, Inputs,
                                   Land, OpenLoopAttitude, Outcome, Phase, Request, SeqState, Silent, pitch_rate, step)

from conftest import config_for

CFG, _, _ = config_for("slope60")
HCFG, _, _ = config_for("hover")
OCFG, _, _ = config_for("abort_demo")      # open-loop flare, fixed x_switch
CENTER = np.asarray(CFG.pad_nominal_center_ned_m)
PITCH = float(CFG.pad_nominal_pitch_rad)
P_TD, N = touchdown_point(CENTER, PITCH, CFG)
GAMMA = glide_angle_rad(PITCH, CFG.glide_rad)
VX_TARGET = CFG.approach_speed_m_s * math.cos(GAMMA)
PAD = PadEstimate(CENTER, q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, PITCH, 0.0])), 50, 0.0)
ON_PAD_ROT = Rotation.from_euler("ZYX", [0.0, PITCH, 0.0])


def est(pos, vel=(0.0, 0.0, 0.0), rot=None, omega=(0.0, 0.0, 0.0), t=0.0) -> Estimate:
    return Estimate(t, t, np.array(pos, float), np.array(vel, float), rot if rot is not None else Rotation.identity(),
                    np.array(omega, float))


ON_GROUND = est([0.0, 0.0, -0.16])
RUNUP_S = 10.0                                          # ArduPilot's H_RSC_RUNUP_TIME default
SPOOL_S = CFG.arming_delay_s + RUNUP_S + CFG.spool_margin_s   # arming to the run-up's end
AT_HOVER = est(CFG.hover_pos_ned_m)
AT_RECOVER = est(CFG.recover_pos_ned_m)
ON_THE_PAD = est(P_TD, rot=ON_PAD_ROT)                 # skids on the plate, still: what a bond looks like


def glide(h_m: float, speed=None) -> Estimate:
    """On the approach line, h_m from the touchdown plane, flying down it."""
    v = CFG.approach_speed_m_s if speed is None else speed
    return est(P_TD + h_m * N, v * np.array([math.cos(GAMMA), 0.0, math.sin(GAMMA)]))


def inp(t: float, e: Estimate | None = ON_GROUND, **kw) -> Inputs:
    base = dict(t_s=t, est=e, est_fresh=e is not None, pad=PAD, link_ok=True, armed=True, guided=True,
                landed=False, runup_s=RUNUP_S)
    base.update(kw)
    return Inputs(**base)


def state(phase: Phase, t0: float = 0.0, **kw) -> SeqState:
    return SeqState(phase=phase, t_phase_s=t0, phases=((phase.value, t0),), **kw)


def names(s: SeqState) -> list[str]:
    return [p for p, _ in s.phases]


# ================================================================= PREFLIGHT
@pytest.mark.parametrize("missing", ["link", "mocap", "mocap_rate", "pad"])
def test_preflight_waits_for_each_check(missing):
    kw = {"link_ok": missing != "link", "pad": None if missing == "pad" else PAD, "guided": False,
          "mocap_rate_ok": missing != "mocap_rate"}
    e = None if missing == "mocap" else ON_GROUND
    s, out = step(SeqState(), inp(0.0, e, **kw), CFG)
    s, out = step(s, inp(10.0, e, **kw), CFG)
    assert s.phase is Phase.PREFLIGHT
    assert out.requests == ()
    assert isinstance(out.guidance, Idle) and out.guidance.collective == CFG.zero_thrust_collective


def test_preflight_requests_guided_and_retries():
    s, out = step(SeqState(), inp(0.0, guided=False), CFG)
    assert s.phase is Phase.PREFLIGHT and out.requests == (Request.MODE_GUIDED,)
    s, out = step(s, inp(1.0, guided=False), CFG)
    assert out.requests == ()                           # not before request_retry_s
    s, out = step(s, inp(CFG.request_retry_s, guided=False), CFG)
    assert out.requests == (Request.MODE_GUIDED,)


def test_preflight_to_arm_when_guided():
    s, out = step(SeqState(), inp(0.0), CFG)
    assert s.phase is Phase.ARM
    assert out.requests == (Request.INTERLOCK_LOW,)     # the interlock low first, the ARM after it
    assert names(s) == ["PREFLIGHT", "ARM"]


def test_hover_mission_needs_no_pad():
    s, out = step(SeqState(), inp(0.0, pad=None, guided=False), HCFG)
    assert out.requests == (Request.MODE_GUIDED,)
    s, _ = step(s, inp(0.1, pad=None), HCFG)
    assert s.phase is Phase.ARM


@pytest.mark.parametrize("link_ok, fresh, rate_ok, pad, failure", [
    (False, True, True, PAD, "link"),
    (True, False, True, PAD, "mocap"),
    (True, True, False, PAD, "mocap_rate"),
    (True, False, False, PAD, "mocap"),         # no pose at all: the rate is not a separate failure
    (True, True, True, None, "pad"),
    (False, False, True, None, "link,mocap,pad"),
    (False, True, False, None, "link,mocap_rate,pad"),
])
def test_preflight_timeout_names_the_missing_check(link_ok, fresh, rate_ok, pad, failure):
    kw = dict(link_ok=link_ok, est_fresh=fresh, pad=pad, mocap_rate_ok=rate_ok)
    s, _ = step(SeqState(), inp(5.0, **kw), CFG)
    s, _ = step(s, inp(5.0 + CFG.preflight_timeout_s, **kw), CFG)
    assert s.phase is Phase.PREFLIGHT                   # not yet: strictly longer than the timeout
    s, out = step(s, inp(5.0 + CFG.preflight_timeout_s + 0.01, **kw), CFG)
    assert s.phase is Phase.DONE
    assert s.outcome == "aborted"
    assert s.abort_reason is AbortReason.PREFLIGHT
    assert s.preflight_failure == failure
    assert isinstance(out.guidance, Silent)
    assert any(failure.split(",")[0] in e for e in out.events)


# ================================================================= ARM, SPOOL_UP
def test_preflight_ok_asks_the_interlock_low_before_the_first_arm():
    s, out = step(state(Phase.PREFLIGHT), inp(0.0, armed=False), CFG)
    assert s.phase is Phase.ARM and out.requests == (Request.INTERLOCK_LOW,)
    s, out = step(s, inp(0.1, armed=False), CFG)
    assert out.requests == ()                                   # not yet: the interlock settles
    s, out = step(s, inp(CFG.interlock_settle_s, armed=False), CFG)
    assert out.requests == (Request.ARM,)
    s, out = step(s, inp(CFG.interlock_settle_s + 0.1, armed=False), CFG)
    assert out.requests == ()                                   # one ARM a round


def test_arm_to_spool_up_when_armed():
    s, out = step(state(Phase.ARM), inp(0.2, armed=True), CFG)
    assert s.phase is Phase.SPOOL_UP
    assert out.requests == (Request.INTERLOCK_HIGH,)


def test_arm_retries_interlock_low_then_arm():
    s, out = step(state(Phase.ARM), inp(0.3, armed=False), CFG)
    assert s.phase is Phase.ARM and out.requests == (Request.INTERLOCK_LOW,)
    s, out = step(s, inp(0.3 + CFG.interlock_settle_s, armed=False), CFG)
    assert out.requests == (Request.ARM,)
    s, out = step(s, inp(0.3 + CFG.request_retry_s + 0.01, armed=False), CFG)
    assert out.requests == (Request.INTERLOCK_LOW,)


@pytest.mark.parametrize("rpm_ok", [None, True])
def test_spool_up_waits_for_the_autopilots_run_up_estimate(rpm_ok):
    s, out = step(state(Phase.SPOOL_UP), inp(SPOOL_S - 0.01, rpm_ok=rpm_ok), CFG)
    assert s.phase is Phase.SPOOL_UP and isinstance(out.guidance, Idle)   # an RPM at speed is not enough
    s, out = step(s, inp(SPOOL_S, rpm_ok=rpm_ok), CFG)
    assert s.phase is Phase.TAKEOFF


def test_spool_up_run_up_estimate_follows_the_vehicles_parameters():
    s, _ = step(state(Phase.SPOOL_UP), inp(CFG.arming_delay_s + 3.0 + CFG.spool_margin_s, runup_s=3.0), CFG)
    assert s.phase is Phase.TAKEOFF


def test_an_rpm_sensor_below_governed_speed_holds_the_take_off():
    s, _ = step(state(Phase.SPOOL_UP), inp(SPOOL_S + 1.0, rpm_ok=False), CFG)
    assert s.phase is Phase.SPOOL_UP


def test_without_a_run_up_estimate_the_rpm_decides():
    s, _ = step(state(Phase.SPOOL_UP), inp(4.0, runup_s=None, rpm_ok=None), CFG)
    assert s.phase is Phase.SPOOL_UP
    s, _ = step(state(Phase.SPOOL_UP), inp(4.0, runup_s=None, rpm_ok=True), CFG)
    assert s.phase is Phase.TAKEOFF


def test_spool_up_waits_and_reasserts_interlock():
    s, out = step(state(Phase.SPOOL_UP), inp(0.5), CFG)
    assert s.phase is Phase.SPOOL_UP and out.requests == ()
    s, out = step(s, inp(1.5), CFG)
    assert out.requests == (Request.INTERLOCK_HIGH,)


def test_spool_up_timeout_disarms():
    s, out = step(state(Phase.SPOOL_UP), inp(SPOOL_S + CFG.spool_timeout_s + 0.01, rpm_ok=False), CFG)
    assert s.phase is Phase.DISARM
    assert s.abort_reason is AbortReason.TAKEOFF_TIMEOUT
    assert out.requests == (Request.INTERLOCK_LOW, Request.DISARM)


def test_spool_up_timeout_ends_aborted_not_landed():
    s, _ = step(state(Phase.SPOOL_UP), inp(SPOOL_S + CFG.spool_timeout_s + 0.01, rpm_ok=False), CFG)
    s, _ = step(s, inp(SPOOL_S + CFG.spool_timeout_s + 0.5, rpm_ok=False, armed=False), CFG)
    assert s.phase is Phase.DONE
    assert s.outcome == "aborted"


# ================================================================= TAKEOFF
def test_takeoff_to_hover_at_the_hover_point():
    near = est(CFG.hover_pos_ned_m + np.array([0.0, 0.0, 0.9 * CFG.tolerance_m]))
    s, out = step(state(Phase.TAKEOFF), inp(3.0, near), CFG)
    assert s.phase is Phase.HOVER
    assert isinstance(out.guidance, Hover)
    np.testing.assert_allclose(out.guidance.pos_ned_m, CFG.hover_pos_ned_m)


def test_on_the_floor_the_takeoff_is_open_loop_with_a_rising_collective():
    s, out = step(state(Phase.TAKEOFF, 3.0), inp(3.0, ON_GROUND), CFG)
    assert s.phase is Phase.TAKEOFF and isinstance(out.guidance, OpenLoopAttitude)   # no integrator runs
    assert (out.guidance.roll_rad, out.guidance.pitch_rad) == (0.0, 0.0)
    c0 = out.guidance.collective
    assert c0 == pytest.approx(CFG.zero_thrust_collective
                               + CFG.liftoff_thrust_start * (CFG.hover_collective - CFG.zero_thrust_collective))
    s, out = step(s, inp(4.0, ON_GROUND), CFG)
    assert out.guidance.collective > c0
    s, out = step(s, inp(60.0 - 45.0, ON_GROUND), CFG)
    assert out.guidance.collective == pytest.approx(
        CFG.zero_thrust_collective + CFG.liftoff_thrust_max * (CFG.hover_collective - CFG.zero_thrust_collective))


def test_after_lift_off_the_altitude_target_ramps_from_where_the_vehicle_is():
    s, _ = step(state(Phase.TAKEOFF), inp(0.0, ON_GROUND), CFG)
    up = est([0.0, 0.0, -0.16 - CFG.liftoff_h_m - 0.01])
    s, out = step(s, inp(0.5, up, dt_s=0.01), CFG)
    assert isinstance(out.guidance, Hover) and any("lift-off" in e for e in out.events)
    z0 = out.guidance.pos_ned_m[2]
    assert z0 == pytest.approx(-0.16 - CFG.liftoff_h_m - 0.01 - CFG.takeoff_climb_m_s * 0.01)
    for k in range(1, 800):
        s, out = step(s, inp(0.5 + 0.01 * k, up, dt_s=0.01), CFG)
    assert out.guidance.pos_ned_m[2] == pytest.approx(CFG.hover_pos_ned_m[2])   # never past the hover point
    np.testing.assert_allclose(out.guidance.pos_ned_m[:2], CFG.hover_pos_ned_m[:2])


def test_takeoff_timeout_lands():
    s, out = step(state(Phase.TAKEOFF), inp(CFG.takeoff_timeout_s + 0.01, ON_GROUND), CFG)
    assert s.phase is Phase.LAND
    assert s.abort_reason is AbortReason.TAKEOFF_TIMEOUT
    assert s.after_abort


# ================================================================= HOVER
def test_hover_holds_then_approaches_on_a_pad_mission():
    s, out = step(state(Phase.HOVER, 10.0), inp(10.0 + CFG.hold_s - 0.01, AT_HOVER), CFG)
    assert s.phase is Phase.HOVER
    assert isinstance(out.guidance, Hover)
    s, out = step(s, inp(10.0 + CFG.hold_s, AT_HOVER), CFG)
    assert s.phase is Phase.APPROACH
    assert s.abort_reason is AbortReason.NONE and s.approach_vx_m_s == 0.0


def test_hover_mission_lands_after_the_hold():
    at = est(HCFG.hover_pos_ned_m)
    s, _ = step(state(Phase.HOVER, 0.0), inp(HCFG.hold_s - 0.01, at, pad=None), HCFG)
    assert s.phase is Phase.HOVER
    s, out = step(s, inp(HCFG.hold_s, at, pad=None), HCFG)
    assert s.phase is Phase.LAND
    assert s.abort_reason is AbortReason.NONE and not s.after_abort


def test_low_battery_in_hover_lands_instead_of_approaching():
    s, out = step(state(Phase.HOVER, 0.0), inp(CFG.hold_s, AT_HOVER, battery_low=True), CFG)
    assert s.phase is Phase.LAND
    assert s.abort_reason is AbortReason.LOW_BATTERY
    assert s.after_abort


def test_operator_abort_in_hover_lands():
    s, _ = step(state(Phase.HOVER, 0.0), inp(0.5, AT_HOVER, operator_abort=True), CFG)
    assert s.phase is Phase.LAND
    assert s.abort_reason is AbortReason.OPERATOR and s.after_abort


def test_hover_after_an_abort_holds_the_recovery_point_then_lands():
    s0 = state(Phase.HOVER, 0.0, after_abort=True, abort_reason=AbortReason.LANDING_SEQUENCE)
    s, out = step(s0, inp(1.0, AT_RECOVER), CFG)
    assert s.phase is Phase.HOVER
    np.testing.assert_allclose(out.guidance.pos_ned_m, CFG.recover_pos_ned_m)
    s, out = step(s, inp(CFG.recover_hold_s, AT_RECOVER), CFG)
    assert s.phase is Phase.LAND                 # never a second landing attempt
    assert s.abort_reason is AbortReason.LANDING_SEQUENCE


# ================================================================= APPROACH
def test_approach_follows_the_glide_line_and_ramps_speed():
    e = glide(1.5)
    s, out = step(state(Phase.APPROACH, 0.0), inp(0.01, e), CFG)
    g = out.guidance
    assert s.phase is Phase.APPROACH
    assert isinstance(g, Approach)
    assert g.vx_m_s == pytest.approx(CFG.approach_accel_m_s2 * 0.01)
    assert g.vz_ff_m_s == pytest.approx(g.vx_m_s * math.tan(GAMMA))
    assert g.z_m == pytest.approx(float(e.pos_ned_m[2]), abs=1e-9)      # on the line: z command = z
    assert g.y_m == pytest.approx(CENTER[1])
    s, out = step(replace(s, approach_vx_m_s=VX_TARGET), inp(0.02, e), CFG)
    assert out.guidance.vx_m_s == pytest.approx(VX_TARGET)                # capped at the target


def test_approach_operator_abort():
    s, out = step(state(Phase.APPROACH, 0.0), inp(0.5, glide(1.5), operator_abort=True), CFG)
    assert s.phase is Phase.ABORT and s.abort_reason is AbortReason.OPERATOR


@pytest.mark.parametrize("reason, text", [(AbortReason.OPERATOR, "abort (operator): braked, recovering"),
                                          (AbortReason.LOW_BATTERY, "abort (low_battery): braked, recovering"),
                                          (AbortReason.LANDING_SEQUENCE, "missed: recovering")])
def test_an_abort_braked_in_the_air_is_named_for_what_it_was(reason, text):
    """An operator abort is not reported as a missed landing (the first round said "missed")."""
    s, out = step(state(Phase.ABORT, 0.0, abort_reason=reason), inp(CFG.abort_brake_s, glide(1.0, 0.0)), CFG)
    assert s.phase is Phase.RECOVER and s.abort_reason is reason
    assert out.events == (text,)


def test_approach_low_battery_aborts():
    s, out = step(state(Phase.APPROACH, 0.0), inp(0.5, glide(1.5), battery_low=True), CFG)
    assert s.phase is Phase.ABORT and s.abort_reason is AbortReason.LOW_BATTERY


def test_approach_corridor_breach_aborts():
    outside = est([3.0, 2.0, -2.0], [2.0, 0.5, 0.0])
    assert CFG.corridor.margin_m(outside.pos_ned_m) < 0.0
    s, out = step(state(Phase.APPROACH, 0.0), inp(0.5, outside), CFG)
    assert s.phase is Phase.ABORT and s.abort_reason is AbortReason.CORRIDOR
    assert s.corridor_min_margin_m < 0.0


def test_approach_switches_to_flare_online():
    e = glide(1.1)
    s, out = step(state(Phase.APPROACH, 0.0, approach_vx_m_s=VX_TARGET), inp(1.0, e), CFG)
    assert s.phase is Phase.FLARE
    assert s.flare_plan is not None and s.flare_plan.feasible
    assert abs(s.flare_plan.offset_m) <= CFG.switch_offset_tol_m
    assert s.flare_switch_x_m == pytest.approx(e.pos_ned_m[0])
    assert s.flare_t_contact_s == s.flare_plan.t_contact_s
    assert s.pitch_cmd_rad == pytest.approx(e.euler[1])


@pytest.mark.parametrize("dy, vy", [(0.3, 0.0), (-0.3, 0.0), (0.0, 0.8), (0.1, -0.8)])
def test_no_flare_off_the_pads_centre_line(dy, vy):
    """Issue 11: the flare is planned in the approach's vertical plane, so the switch requires
    the vehicle near the centre line and not drifting across it; still off it near the pad, the
    approach aborts while the brake can stop (a gust pushed one 0.62 m aside into the flare)."""
    e0 = glide(1.1)
    e = replace(e0, pos_ned_m=e0.pos_ned_m + [0.0, dy, 0.0], vel_ned_m_s=e0.vel_ned_m_s + [0.0, vy, 0.0])
    s, out = step(state(Phase.APPROACH, 0.0, approach_vx_m_s=VX_TARGET), inp(1.0, e), CFG)
    assert s.phase is Phase.ABORT and s.abort_reason is AbortReason.NO_FLARE_SOLUTION
    assert any("off the pad's centre line" in ev for ev in out.events)
    on_line = replace(e0, pos_ned_m=e0.pos_ned_m + [0.0, 0.1, 0.0], vel_ned_m_s=e0.vel_ned_m_s + [0.0, 0.3, 0.0])
    assert step(state(Phase.APPROACH, 0.0, approach_vx_m_s=VX_TARGET), inp(1.0, on_line), CFG)[0].phase is Phase.FLARE


def test_a_late_feasible_plan_is_flown_even_off_centre():
    """Near the pad any feasible plan is taken, even one landing 0.2-0.35 m from the centre:
    waiting for a centred one leaves only the softest contact (a 75 deg flight whose feasible
    plans lay 0.16-0.20 m up the plate for three ticks crashed on it)."""
    e = glide(0.95)
    e = replace(e, pos_ned_m=e.pos_ned_m + [0.0, 0.0, -0.04])
    s, out = step(state(Phase.APPROACH, 0.0, approach_vx_m_s=VX_TARGET), inp(1.0, e), CFG)
    assert s.phase is Phase.FLARE and s.flare_plan.feasible
    assert CFG.switch_offset_tol_m < abs(s.flare_plan.offset_m) <= 0.35
    assert s.flare_plan.t_contact_s <= CFG.late_switch_contact_s
    strict = replace(CFG, late_switch_contact_s=0.0)
    assert step(state(Phase.APPROACH, 0.0, approach_vx_m_s=VX_TARGET), inp(1.0, e), strict)[0].phase is Phase.APPROACH


def test_approach_does_not_switch_before_reaching_approach_speed():
    s, out = step(state(Phase.APPROACH, 0.0, approach_vx_m_s=0.0), inp(1.0, glide(1.1)), CFG)
    assert s.phase is Phase.APPROACH


def test_approach_too_close_without_a_solution_aborts_before_approach_speed():
    s, out = step(state(Phase.APPROACH, 0.0, approach_vx_m_s=0.0), inp(1.0, glide(0.2)), CFG)
    assert s.phase is Phase.ABORT
    assert s.abort_reason is AbortReason.NO_FLARE_SOLUTION


def test_approach_too_close_at_speed_flies_the_softest_contact():
    """At approach speed and too near the pad to brake short of it, the sequencer flares on
    the planner's best (infeasible) plan rather than brake into the pad, and says so."""
    s, out = step(state(Phase.APPROACH, 0.0, approach_vx_m_s=VX_TARGET), inp(1.0, glide(0.2)), CFG)
    assert s.phase is Phase.FLARE and s.flare_plan is not None and not s.flare_plan.feasible
    assert any("softest contact" in e for e in out.events)


def test_open_loop_approach_switches_at_x_switch():
    assert not OCFG.closed_loop_flare and OCFG.x_switch_m is not None
    before = est([OCFG.x_switch_m - 0.01, 0.0, -1.9], [2.5, 0.0, 0.0])
    s, _ = step(state(Phase.APPROACH, 0.0), inp(1.0, before), OCFG)
    assert s.phase is Phase.APPROACH
    at = est([OCFG.x_switch_m, 0.0, -1.9], [2.5, 0.0, 0.0])
    s, _ = step(s, inp(1.01, at), OCFG)
    assert s.phase is Phase.FLARE
    assert s.flare_switch_x_m == pytest.approx(OCFG.x_switch_m)


# ================================================================= FLARE
def flare_state(t0=0.0, t_contact=0.3):
    return state(Phase.FLARE, t0, pitch_cmd_rad=0.0, flare_t_contact_s=t_contact, flare_switch_x_m=3.8)


def test_flare_filters_pitch_towards_the_pad_and_holds_the_touchdown_altitude():
    s, out = step(flare_state(), inp(0.01, glide(0.6), dt_s=0.01), CFG)
    g = out.guidance
    assert s.phase is Phase.FLARE and isinstance(g, Flare)
    want = PITCH + (0.0 - PITCH) * math.exp(-0.01 / CFG.flare_tau_s)
    assert g.pitch_cmd_rad == pytest.approx(want)
    assert s.pitch_cmd_rad == pytest.approx(want)
    assert g.z_m == pytest.approx(P_TD[2])
    assert g.thrust_n is not None and 0.0 <= g.thrust_n <= CFG.flare_model.thrust_max_n


def test_flare_cuts_thrust_at_contact():
    s, out = step(flare_state(), inp(0.1, est(P_TD + 0.01 * N, -0.5 * N, ON_PAD_ROT)), CFG)
    assert s.phase is Phase.FLARE
    assert out.guidance.thrust_n == 0.0


DOWN_THE_PLATE = np.array([-math.cos(PITCH), 0.0, math.sin(PITCH)])   # along the plate, downslope (NED)


@pytest.mark.parametrize("along_m_s,recovers", [(0.5, False), (0.8, False), (0.95, True), (1.2, True)])
def test_a_first_contact_faster_along_a_steep_plate_than_the_velcro_holds_recovers_at_once(along_m_s, recovers):
    """Lab slope75 seed 1072: a first contact at 1.01 m/s along the plate (0.88 in the estimate)
    did not bond, slid for the 0.12 s the slide test waits, and the recovery's tail met the floor."""
    e = est(P_TD + 0.01 * N, -0.5 * N + along_m_s * DOWN_THE_PLATE, ON_PAD_ROT)
    s, out = step(flare_state(), inp(0.1, e), CFG)
    if recovers:
        assert s.phase is Phase.RECOVER and s.abort_reason is AbortReason.MISSED
        assert any("faster than the Velcro holds" in ev for ev in out.events)
    else:
        assert s.phase is Phase.FLARE and s.at_plane_since_s == 0.1


def test_on_a_shallow_pad_a_fast_first_contact_waits_for_the_slide_test():
    cfg, _, _ = config_for("slope10")
    a = cfg.pad_nominal_pitch_rad
    c = np.asarray(cfg.pad_nominal_center_ned_m)
    pad = PadEstimate(c, q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, a, 0.0])), 50, 0.0)
    td, n = touchdown_point(c, a, cfg)
    down = np.array([-math.cos(a), 0.0, math.sin(a)])
    e = est(td + 0.01 * n, -0.5 * n + 1.2 * down, Rotation.from_euler("ZYX", [0.0, a, 0.0]))
    s, _ = step(flare_state(), inp(0.1, e, pad=pad), cfg)
    assert s.phase is Phase.FLARE


def test_flare_always_ends_in_the_abort_sequence():
    s, _ = step(flare_state(0.0, t_contact=0.3), inp(0.64, glide(0.3)), CFG)
    assert s.phase is Phase.FLARE
    s, out = step(s, inp(0.65, glide(0.3)), CFG)
    assert s.phase is Phase.ABORT
    assert s.abort_reason is AbortReason.LANDING_SEQUENCE


def test_flare_ends_at_flare_max_s_without_a_predicted_contact():
    s, _ = step(state(Phase.FLARE, 0.0), inp(CFG.flare_max_s, glide(0.6)), CFG)
    assert s.phase is Phase.ABORT and s.abort_reason is AbortReason.LANDING_SEQUENCE


def test_flare_operator_abort():
    s, _ = step(flare_state(), inp(0.05, glide(0.6), operator_abort=True), CFG)
    assert s.phase is Phase.ABORT and s.abort_reason is AbortReason.OPERATOR


def test_flare_receding_from_the_pad_is_missed():
    away = est(P_TD + 0.5 * N, 0.5 * N)                  # 0.5 m out, moving away along the normal
    s, _ = step(flare_state(), inp(0.05, away), CFG)
    assert s.phase is Phase.ABORT and s.abort_reason is AbortReason.MISSED


# ================================================================= ABORT
def test_looks_bonded_requires_still_aligned_and_on_the_plate():
    def bonded(e: Estimate) -> bool:
        return looks_bonded(e, float((e.pos_ned_m - P_TD) @ N), alignment_rad(e.dcm, N))
    assert bonded(ON_THE_PAD)
    assert not bonded(est(P_TD + 0.1 * N, rot=ON_PAD_ROT))
    assert not bonded(est(P_TD, [0.0, 0.0, 0.2], ON_PAD_ROT))
    assert not bonded(est(P_TD, rot=Rotation.identity()))
    assert not bonded(est(P_TD, rot=ON_PAD_ROT, omega=[0.0, 0.5, 0.0]))


def test_abort_on_the_pad_is_a_pull_off_then_bonded_once_held_still_under_it():
    """Issue 11: the abort is a pull-off test. On the pad the vehicle is pulled away along the
    pad normal with a modest thrust; held still after pull_min_s of it: BONDED."""
    s = state(Phase.ABORT, 1.0, abort_reason=AbortReason.LANDING_SEQUENCE)
    s, out = step(s, inp(1.0, ON_THE_PAD), CFG)
    g = out.guidance
    assert s.phase is Phase.ABORT and s.pull_since_s == 1.0 and isinstance(g, OpenLoopAttitude)
    assert g.pitch_rad == pytest.approx(min(PITCH, CFG.pull_tilt_max_rad)) and g.roll_rad == 0.0
    weights = (g.collective - CFG.zero_thrust_collective) / (CFG.hover_collective - CFG.zero_thrust_collective)
    assert weights == pytest.approx(CFG.pull_weights) and g.collective < 0.8      # modest, never full collective
    s, out = step(s, inp(1.0 + CFG.pull_min_s - 0.01, ON_THE_PAD), CFG)
    assert s.phase is Phase.ABORT
    s, out = step(s, inp(1.0 + CFG.pull_min_s, ON_THE_PAD), CFG)
    assert s.phase is Phase.BONDED
    assert out.requests == (Request.INTERLOCK_LOW,)            # rotor down first, disarm after it settles
    assert isinstance(out.guidance, Idle) and out.guidance.collective == CFG.zero_thrust_collective
    assert s.abort_reason is AbortReason.LANDING_SEQUENCE


@pytest.mark.parametrize("how", ["off_the_plane", "moving_away"])
def test_a_vehicle_that_follows_the_pull_off_is_not_bonded(how):
    s = state(Phase.ABORT, 1.0, abort_reason=AbortReason.LANDING_SEQUENCE)
    s, _ = step(s, inp(1.0, ON_THE_PAD), CFG)
    e = est(P_TD + 0.1 * N, rot=ON_PAD_ROT) if how == "off_the_plane" else est(P_TD, 0.3 * N, ON_PAD_ROT)
    s, out = step(s, inp(1.2, e), CFG)
    assert s.phase is Phase.RECOVER and s.after_abort and s.recoveries == 1
    assert isinstance(out.guidance, Brake)


def test_pull_off_undecided_at_its_limit_goes_to_the_safe_state():
    """On the pad, neither still nor moving away (creeping at 0.1 m/s along the plate) until
    pull_max_s: rotor down and disarm, never more thrust; outcome aborted, not bonded."""
    creeping = est(P_TD, 0.1 * np.array([math.cos(PITCH), 0.0, -math.sin(PITCH)]), ON_PAD_ROT)
    s = state(Phase.ABORT, 1.0, abort_reason=AbortReason.LANDING_SEQUENCE)
    for t in np.arange(1.0, 1.0 + CFG.pull_max_s - 0.005, 0.05):
        s, out = step(s, inp(float(t), creeping), CFG)
        assert s.phase is Phase.ABORT and isinstance(out.guidance, OpenLoopAttitude)
    s, out = step(s, inp(1.0 + CFG.pull_max_s, creeping), CFG)
    assert s.phase is Phase.DISARM and not s.bonded
    assert out.requests == (Request.INTERLOCK_LOW, Request.DISARM) and isinstance(out.guidance, Idle)
    s, _ = step(s, inp(1.1 + CFG.pull_max_s, creeping, armed=False), CFG)
    assert s.phase is Phase.DONE and s.outcome == "aborted"


def test_abort_in_the_air_brakes_and_pulls_off_once_it_reaches_the_pad():
    s = state(Phase.ABORT, 1.0)
    s, out = step(s, inp(1.0, est(P_TD + 0.3 * N, rot=ON_PAD_ROT)), CFG)
    assert isinstance(out.guidance, Brake) and s.pull_since_s is None
    s, out = step(s, inp(1.3, ON_THE_PAD), CFG)
    assert isinstance(out.guidance, OpenLoopAttitude) and s.pull_since_s == 1.3
    s, _ = step(s, inp(1.3 + CFG.pull_min_s - 0.01, ON_THE_PAD), CFG)
    assert s.phase is Phase.ABORT                     # the pull-off's own time, not the phase's
    s, _ = step(s, inp(1.3 + CFG.pull_min_s, ON_THE_PAD), CFG)
    assert s.phase is Phase.BONDED


def test_abort_to_recover_after_0_6_s_otherwise():
    falling = est(P_TD + 0.4 * N, [-1.0, 0.0, 1.0])
    s = state(Phase.ABORT, 1.0, abort_reason=AbortReason.LANDING_SEQUENCE)
    s, out = step(s, inp(1.59, falling), CFG)
    assert s.phase is Phase.ABORT
    assert isinstance(out.guidance, Brake)
    assert -CFG.corridor.ceiling_m < out.guidance.z_m <= -1.0               # brake altitude kept in the corridor
    s, _ = step(s, inp(1.0 + CFG.abort_brake_s, falling), CFG)
    assert s.phase is Phase.RECOVER
    assert s.after_abort
    assert s.abort_reason is AbortReason.LANDING_SEQUENCE


# ================================================================= BONDED, RECOVER
def test_bonded_waits_for_the_rotor_then_disarms():
    s, out = step(state(Phase.BONDED, 2.0), inp(2.1, ON_THE_PAD), CFG)
    assert s.phase is Phase.BONDED
    assert isinstance(out.guidance, Idle) and out.requests == ()
    s, out = step(s, inp(2.0 + CFG.bonded_settle_s - 0.01, ON_THE_PAD), CFG)
    assert s.phase is Phase.BONDED
    s, out = step(s, inp(2.0 + CFG.bonded_settle_s, ON_THE_PAD), CFG)
    assert s.phase is Phase.DISARM and s.bonded
    assert out.requests == (Request.DISARM,)


def test_bonded_to_disarm_at_once_when_already_disarmed_then_done_bonded():
    s, out = step(state(Phase.BONDED, 2.0), inp(2.1, ON_THE_PAD, armed=False), CFG)
    assert s.phase is Phase.DISARM and s.bonded
    s, out = step(s, inp(2.2, ON_THE_PAD, armed=False), CFG)
    assert s.phase is Phase.DONE and s.outcome == "bonded"
    assert isinstance(out.guidance, Silent)


def test_disarm_after_a_bond_retries_until_disarmed():
    s = state(Phase.DISARM, 3.0, bonded=True, after_abort=False)
    s, out = step(s, inp(3.1, ON_THE_PAD), CFG)
    assert s.phase is Phase.DISARM and out.requests == (Request.INTERLOCK_LOW, Request.DISARM)
    s, out = step(s, inp(3.2, ON_THE_PAD), CFG)
    assert out.requests == ()
    s, out = step(s, inp(3.11 + CFG.request_retry_s, ON_THE_PAD), CFG)
    assert out.requests == (Request.INTERLOCK_LOW, Request.DISARM)


def test_recover_brakes_then_returns_to_the_recovery_point():
    s0 = state(Phase.RECOVER, 0.0, after_abort=True)
    s, out = step(s0, inp(0.1, est([4.0, 0.0, -1.5], [1.5, 0.0, 0.0])), CFG)
    assert s.phase is Phase.RECOVER and isinstance(out.guidance, Brake)
    s, out = step(s, inp(0.5, est([4.2, 0.0, -1.5], [0.1, 0.0, 0.0])), CFG)
    assert isinstance(out.guidance, Hover)
    np.testing.assert_allclose(out.guidance.pos_ned_m, CFG.recover_pos_ned_m)
    s, out = step(s, inp(0.6, est([4.1, 0.0, -1.5], [0.5, 0.0, 0.0])), CFG)
    assert isinstance(out.guidance, Hover)                                   # once braked, stays homing
    s, _ = step(s, inp(3.0, est(CFG.recover_pos_ned_m + [1.9 * CFG.tolerance_m, 0.0, 0.0])), CFG)
    assert s.phase is Phase.HOVER and s.after_abort


# ================================================================= LAND, DISARM
@pytest.mark.parametrize("cfg, after_abort, xy", [
    (CFG, False, CFG.hover_pos_ned_m[:2]),
    (CFG, True, CFG.recover_pos_ned_m[:2]),
    (HCFG, True, HCFG.hover_pos_ned_m[:2]),
])
def test_land_descends_over_the_right_point(cfg, after_abort, xy):
    s, out = step(state(Phase.LAND, 0.0, after_abort=after_abort), inp(0.1, est([2.0, 0.0, -1.0])), cfg)
    assert s.phase is Phase.LAND and isinstance(out.guidance, Land)
    np.testing.assert_allclose(out.guidance.pos_ned_m[:2], xy)
    assert out.guidance.descent_m_s == cfg.landing_descent_m_s


@pytest.mark.parametrize("how", ["low_and_slow", "landed_flag"])
def test_land_to_disarm_after_half_a_second_down(how):
    e, kw = (ON_GROUND, {}) if how == "low_and_slow" else (est([0.0, 0.0, -0.5]), {"landed": True})
    s, _ = step(state(Phase.LAND, 0.0), inp(1.0, e, **kw), CFG)
    s, _ = step(s, inp(1.5, e, **kw), CFG)
    assert s.phase is Phase.LAND
    s, out = step(s, inp(1.51, e, **kw), CFG)
    assert s.phase is Phase.DISARM
    assert out.requests == (Request.INTERLOCK_LOW, Request.DISARM)


@pytest.mark.parametrize("entry", ["touchdown", "bonded"])
def test_one_disarm_per_retry_period(entry):
    """The transition into DISARM sends the first DISARM; the next one waits ``request_retry_s``
    (the first round sent a second DISARM on the very next tick, and the vehicle refused both)."""
    if entry == "touchdown":
        s, _ = step(state(Phase.LAND, 0.0), inp(1.0), CFG)
        s, out = step(s, inp(1.51), CFG)
    else:
        s, out = step(state(Phase.BONDED, 0.0, bonded=True), inp(CFG.bonded_settle_s, ON_THE_PAD), CFG)
    assert s.phase is Phase.DISARM and Request.DISARM in out.requests
    t0 = s.t_phase_s
    sent = []
    for t in np.arange(t0 + 0.01, t0 + CFG.request_retry_s + 0.005, 0.01):
        s, out = step(s, inp(float(t), ON_GROUND), CFG)
        sent += [round(float(t) - t0, 2) for r in out.requests if r is Request.DISARM]
    assert sent == [round(CFG.request_retry_s, 2)]


def test_land_does_not_disarm_while_descending():
    s = state(Phase.LAND, 0.0)
    for t in np.arange(1.0, 3.0, 0.1):
        s, _ = step(s, inp(float(t), est([0.0, 0.0, -0.18], [0.0, 0.0, 0.3])), CFG)
    assert s.phase is Phase.LAND


@pytest.mark.parametrize("after_abort, outcome", [(False, "landed"), (True, "aborted")])
def test_disarm_to_done(after_abort, outcome):
    s, out = step(state(Phase.DISARM, 0.0, after_abort=after_abort), inp(0.5, armed=True), CFG)
    assert s.phase is Phase.DISARM and out.requests == (Request.INTERLOCK_LOW, Request.DISARM)
    s, out = step(s, inp(0.6, armed=False), CFG)
    assert s.phase is Phase.DONE and s.outcome == outcome
    assert isinstance(out.guidance, Silent)


# ================================================================= global transitions
@pytest.mark.parametrize("phase", sorted(FLIGHT_PHASES, key=lambda p: p.value))
def test_mocap_stale_in_flight_goes_to_failsafe_land(phase):
    """Still at the hover point: nothing to brake, level at the hover collective, then LAND mode."""
    s, out = step(state(phase, 0.0), inp(1.0, AT_HOVER, est_fresh=False), CFG)
    assert s.phase is Phase.FAILSAFE_LAND
    assert s.abort_reason is AbortReason.MOCAP_LOST
    g = out.guidance
    assert isinstance(g, OpenLoopAttitude)
    assert (g.roll_rad, g.pitch_rad) == (0.0, 0.0)
    assert g.collective == pytest.approx(CFG.hover_collective)
    s, out = step(s, inp(1.01, AT_HOVER, est_fresh=False), CFG)
    assert out.requests == (Request.MODE_LAND,)
    assert isinstance(out.guidance, Silent)


def test_hover_collective_in_the_config_is_the_models_trim():
    _, model, _ = config_for("slope60")
    assert (CFG.hover_collective - model.collective_zero_thrust) * model.thrust_per_collective_n == \
        pytest.approx(model.mass_kg * 9.80665)


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0])
def test_mocap_lost_while_moving_brakes_open_loop_then_lands(yaw_deg):
    """Flying north at 2 m/s, level: pitch up against the motion, collective raised by 1/cos(tilt)."""
    yaw = math.radians(yaw_deg)
    moving = est([2.5, 0.0, -1.5], [2.0, 0.0, 0.0], rot=Rotation.from_euler("ZYX", [yaw, 0.0, 0.0]))
    s, out = step(state(Phase.APPROACH, 0.0), inp(1.0, moving, est_fresh=False), CFG)
    assert s.phase is Phase.FAILSAFE_LAND and s.abort_reason is AbortReason.MOCAP_LOST
    g = out.guidance
    tilt = math.atan(CFG.brake_decel_m_s2 / 9.80665)
    assert isinstance(g, OpenLoopAttitude) and out.requests == ()
    assert g.yaw_rad == pytest.approx(yaw)
    # the commanded tilt decelerates: thrust tilted against the velocity, in world axes
    thrust_dir = -Rotation.from_euler("ZYX", [g.yaw_rad, g.pitch_rad, g.roll_rad]).apply([0.0, 0.0, 1.0])
    assert thrust_dir[0] < 0.0 and abs(thrust_dir[1]) < 1e-9
    assert math.acos(-thrust_dir[2]) == pytest.approx(tilt)
    c0 = CFG.zero_thrust_collective
    assert g.collective == pytest.approx(c0 + (CFG.hover_collective - c0) / math.cos(tilt))
    # the hold time comes from the pitch-response model (gcs.flare.brake_time_s): the speed
    # extrapolated over the detection delay, ending level at -0.3 m/s; longer than |v| / a
    from gcs.control.flare import brake_time_s
    duration = s.failsafe_brake.duration_s
    assert duration == pytest.approx(brake_time_s(2.0, 0.0, 0.0, tilt, CFG.flare_model))
    assert duration > 2.0 / CFG.brake_decel_m_s2
    s, out = step(s, inp(1.0 + duration - 0.01, moving, est_fresh=False), CFG)
    assert out.guidance == g and out.requests == ()
    s, out = step(s, inp(1.0 + duration + 0.01, moving, est_fresh=False), CFG)
    assert isinstance(out.guidance, Silent) and out.requests == (Request.MODE_LAND,)


def test_failsafe_land_retries_land_mode_then_done_when_disarmed():
    s, out = step(state(Phase.FAILSAFE_LAND, 0.0, abort_reason=AbortReason.MOCAP_LOST),
                  inp(0.5, AT_HOVER, est_fresh=False), CFG)
    assert s.phase is Phase.FAILSAFE_LAND and out.requests == (Request.MODE_LAND,)
    assert isinstance(out.guidance, Silent)
    s, out = step(s, inp(1.0, AT_HOVER, est_fresh=False), CFG)
    assert out.requests == ()
    s, out = step(s, inp(1.1, AT_HOVER, est_fresh=False, armed=False), CFG)
    assert s.phase is Phase.DONE and s.outcome == "failsafe"
    assert s.abort_reason is AbortReason.MOCAP_LOST


@pytest.mark.parametrize("phase", sorted(FLIGHT_PHASES | {Phase.FAILSAFE_LAND}, key=lambda p: p.value))
def test_link_lost_in_flight_stops_commanding(phase):
    s, out = step(state(phase, 0.0), inp(1.0, AT_HOVER, link_ok=False), CFG)
    assert s.phase is Phase.LINK_LOST
    assert s.abort_reason is AbortReason.LINK_LOST and s.outcome is None
    assert isinstance(out.guidance, Silent) and out.requests == ()


def test_link_lost_watches_the_vehicle_land_itself():
    s = state(Phase.LINK_LOST, 0.0, abort_reason=AbortReason.LINK_LOST)
    descending = est([2.0, 0.0, -1.0], [0.0, 0.0, 0.5])
    s, out = step(s, inp(5.0, descending, link_ok=False), CFG)
    assert s.phase is Phase.LINK_LOST and isinstance(out.guidance, Silent)
    s, _ = step(s, inp(10.0, ON_GROUND, link_ok=False), CFG)
    s, _ = step(s, inp(10.9, ON_GROUND, link_ok=False), CFG)
    assert s.phase is Phase.LINK_LOST                    # down, but not yet still for 1 s
    s, out = step(s, inp(11.0, ON_GROUND, link_ok=False), CFG)
    assert s.phase is Phase.DONE and s.outcome == "failsafe"
    assert s.abort_reason is AbortReason.LINK_LOST and isinstance(out.guidance, Silent)


def test_link_lost_gives_up_watching_after_the_watch_time():
    s = state(Phase.LINK_LOST, 0.0, abort_reason=AbortReason.LINK_LOST)
    s, _ = step(s, inp(CFG.link_lost_watch_s, None, link_ok=False), CFG)
    assert s.phase is Phase.LINK_LOST
    s, _ = step(s, inp(CFG.link_lost_watch_s + 0.01, None, link_ok=False), CFG)
    assert s.phase is Phase.DONE and s.outcome == "failsafe"


@pytest.mark.parametrize("phase", [Phase.TAKEOFF, Phase.HOVER, Phase.RECOVER])
def test_predicted_corridor_breach_recovers(phase):
    """Heading for the side wall at 2 m/s, 0.5 m from it: inside now, outside in the look-ahead."""
    x = 2.0
    half = CFG.corridor.half_width_m(x)
    drifting = est([x, half - 0.5, -1.5], [0.0, 2.0, 0.0])
    assert CFG.corridor.margin_m(drifting.pos_ned_m) > 0.0
    s, out = step(state(phase, 0.0), inp(1.0, drifting), CFG)
    assert s.phase is Phase.RECOVER
    assert s.abort_reason is AbortReason.CORRIDOR and s.after_abort
    assert isinstance(out.guidance, Brake)
    # once recovering from a corridor abort, the same prediction does not restart the recovery
    s2, _ = step(s, inp(1.01, drifting), CFG)
    assert s2.t_phase_s == s.t_phase_s


def test_predicted_corridor_breach_in_approach_aborts():
    x = 3.0
    drifting = est([x, CFG.corridor.half_width_m(x) - 0.3, -1.8], [2.5, 2.0, 0.5])
    assert CFG.corridor.margin_m(drifting.pos_ned_m) > 0.0
    s, _ = step(state(Phase.APPROACH, 0.0), inp(1.0, drifting), CFG)
    assert s.phase is Phase.ABORT and s.abort_reason is AbortReason.CORRIDOR


def test_approach_towards_the_far_end_is_not_a_corridor_breach():
    """The approach heads for the pad near the corridor's far end on purpose: the look-ahead
    ignores the ends in APPROACH (the actual position is still checked against them)."""
    near_end = est([CFG.corridor.x_max_m - 0.8, 0.0, -1.5], [2.6, 0.0, 0.0])
    ahead = near_end.pos_ned_m + CFG.corridor_lookahead_s * near_end.vel_ned_m_s
    assert CFG.corridor.margin_m(ahead) < 0.0 <= CFG.corridor.margin_m(ahead, ends=False)
    s, _ = step(state(Phase.APPROACH, 0.0, approach_vx_m_s=VX_TARGET), inp(1.0, near_end), CFG)
    assert s.abort_reason is not AbortReason.CORRIDOR


@pytest.mark.parametrize("phase", [p for p in Phase if p not in (Phase.DONE, Phase.BONDED)])
def test_a_detected_crash_ends_the_flight(phase):
    s, out = step(state(phase, 0.0), inp(1.0, AT_HOVER, crash="rotor disc into the pad"), CFG)
    assert s.phase is Phase.DONE
    assert s.outcome == "crashed" and s.abort_reason is AbortReason.CRASH
    assert out.requests == (Request.INTERLOCK_LOW, Request.FORCE_DISARM)


def test_crash_report_while_bonded_is_ignored():
    """A hard bond can trip the vehicle's impact detector; that is not a crash."""
    s, _ = step(state(Phase.BONDED, 0.0), inp(0.1, ON_THE_PAD, crash="rotor disc into the pad"), CFG)
    assert s.phase is Phase.BONDED and s.outcome is None
    s, _ = step(s, inp(0.2, ON_THE_PAD, crash="rotor disc into the pad", armed=False), CFG)
    assert s.phase is Phase.DISARM and s.bonded


def test_impact_reported_during_the_bond_does_not_turn_the_bond_into_a_crash():
    s, _ = step(state(Phase.BONDED, 0.0), inp(0.1, ON_THE_PAD, crash="rotor disc into the pad"), CFG)
    s, _ = step(s, inp(CFG.bonded_settle_s, ON_THE_PAD, crash="rotor disc into the pad"), CFG)
    assert s.phase is Phase.DISARM
    s, _ = step(s, inp(CFG.bonded_settle_s + 0.1, ON_THE_PAD, crash="rotor disc into the pad"), CFG)   # flag is sticky
    s, _ = step(s, inp(CFG.bonded_settle_s + 0.2, ON_THE_PAD, crash="rotor disc into the pad", armed=False), CFG)
    assert s.phase is Phase.DONE
    assert s.outcome == "bonded"


def test_corridor_margin_is_tracked_only_in_flight():
    s, _ = step(state(Phase.ARM), inp(0.1, est([-5.0, 0.0, 0.0]), armed=False), CFG)
    assert s.corridor_min_margin_m == math.inf
    s, _ = step(state(Phase.HOVER), inp(0.1, AT_HOVER), CFG)
    assert s.corridor_min_margin_m == pytest.approx(CFG.corridor.margin_m(AT_HOVER.pos_ned_m))


def test_pitch_rate_from_body_rates():
    e = est([0, 0, -1], rot=Rotation.from_euler("ZYX", [0.0, 0.2, 0.3]), omega=[0.1, 0.5, 0.2])
    assert pitch_rate(e) == pytest.approx(0.5 * math.cos(0.3) - 0.2 * math.sin(0.3))


# ================================================================= every reason, every phase
# (start state, inputs, config) -> (phase, abort reason): one row per way step() sets a reason
REASONS = {
    AbortReason.LANDING_SEQUENCE: (flare_state(0.0, 0.3), inp(0.65, glide(0.3)), CFG, Phase.ABORT),
    AbortReason.OPERATOR: (state(Phase.APPROACH), inp(0.5, glide(1.5), operator_abort=True), CFG, Phase.ABORT),
    AbortReason.CORRIDOR: (state(Phase.APPROACH), inp(0.5, est([3.0, 2.0, -2.0])), CFG, Phase.ABORT),
    AbortReason.MOCAP_LOST: (state(Phase.HOVER), inp(0.5, AT_HOVER, est_fresh=False), CFG, Phase.FAILSAFE_LAND),
    AbortReason.LINK_LOST: (state(Phase.HOVER), inp(0.5, AT_HOVER, link_ok=False), CFG, Phase.LINK_LOST),
    AbortReason.LOW_BATTERY: (state(Phase.HOVER), inp(CFG.hold_s, AT_HOVER, battery_low=True), CFG, Phase.LAND),
    AbortReason.TAKEOFF_TIMEOUT: (state(Phase.TAKEOFF), inp(CFG.takeoff_timeout_s + 1, ON_GROUND), CFG, Phase.LAND),
    AbortReason.PREFLIGHT: (state(Phase.PREFLIGHT), inp(CFG.preflight_timeout_s + 1, link_ok=False), CFG, Phase.DONE),
    AbortReason.NO_FLARE_SOLUTION: (state(Phase.APPROACH, approach_vx_m_s=0.0), inp(1.0, glide(0.2)), CFG,
                                    Phase.ABORT),
    AbortReason.MISSED: (flare_state(), inp(0.05, est(P_TD + 0.5 * N, 0.5 * N)), CFG, Phase.ABORT),
    AbortReason.PAD_CHECK: (state(Phase.HOVER), inp(CFG.hold_s, AT_HOVER, pad=PadEstimate(
        CENTER + np.array([0.5, 0.0, 0.0]), PAD.q_wxyz, 50, 0.0)), CFG, Phase.LAND),
    AbortReason.CRASH: (state(Phase.FLARE), inp(0.05, glide(0.3), crash="rotor disc into the pad"), CFG, Phase.DONE),
}


def test_every_abort_reason_has_a_scenario():
    assert set(REASONS) == set(AbortReason) - {AbortReason.NONE}


@pytest.mark.parametrize("reason", list(REASONS), ids=lambda r: r.value)
def test_abort_reason_scenario(reason):
    s0, i, cfg, phase = REASONS[reason]
    s, _ = step(s0, i, cfg)
    assert s.phase is phase and s.abort_reason is reason


def test_every_phase_is_reached_in_a_scripted_bonded_flight():
    """PREFLIGHT -> ... -> FLARE -> ABORT -> BONDED -> DISARM -> DONE, one step() at a time."""
    s = SeqState()
    s, _ = step(s, inp(0.0, guided=False, armed=False), CFG)
    s, _ = step(s, inp(0.5, armed=False), CFG)
    s, _ = step(s, inp(1.0), CFG)
    s, _ = step(s, inp(1.0 + SPOOL_S), CFG)
    s, _ = step(s, inp(8.0, AT_HOVER), CFG)
    s, _ = step(s, inp(8.0 + CFG.hold_s, AT_HOVER), CFG)
    assert s.phase is Phase.APPROACH
    t = 8.0 + CFG.hold_s
    for _ in range(8):                       # ramp the forward speed at 10 Hz, far out on the line
        t += 0.1
        s, _ = step(s, inp(t, glide(1.5), dt_s=0.1), CFG)
    assert s.phase is Phase.APPROACH and s.approach_vx_m_s == pytest.approx(VX_TARGET)
    s, _ = step(s, inp(t + 0.1, glide(1.1), dt_s=0.1), CFG)
    assert s.phase is Phase.FLARE
    t_flare = t + 0.1
    s, _ = step(s, inp(t_flare + s.flare_t_contact_s + 0.35 + 1e-9, ON_THE_PAD), CFG)   # (float sums)
    assert s.phase is Phase.ABORT
    t_abort = s.t_phase_s
    s, _ = step(s, inp(t_abort + 0.01, ON_THE_PAD), CFG)
    s, out = step(s, inp(t_abort + 0.51, ON_THE_PAD), CFG)
    assert s.phase is Phase.BONDED
    s, _ = step(s, inp(t_abort + 0.51 + CFG.bonded_settle_s, ON_THE_PAD), CFG)
    assert s.phase is Phase.DISARM
    s, _ = step(s, inp(t_abort + 0.6 + CFG.bonded_settle_s, ON_THE_PAD, armed=False), CFG)
    assert s.phase is Phase.DONE and s.outcome == "bonded"
    assert names(s) == ["PREFLIGHT", "ARM", "SPOOL_UP", "TAKEOFF", "HOVER", "APPROACH", "FLARE", "ABORT",
                        "BONDED", "DISARM", "DONE"]
    assert s.corridor_min_margin_m > 0.0


# ================================================================= properties
ESTIMATES = [None, ON_GROUND, AT_HOVER, AT_RECOVER, ON_THE_PAD, glide(0.3), glide(0.65), glide(1.5),
             est([3.0, 2.0, -2.0])]
any_inputs = st.builds(
    Inputs, t_s=st.floats(0.0, 1e4), est=st.sampled_from(ESTIMATES), est_fresh=st.booleans(),
    pad=st.sampled_from([None, PAD]), link_ok=st.booleans(), armed=st.booleans(), guided=st.booleans(),
    rpm_ok=st.sampled_from([None, False, True]), landed=st.booleans(), operator_abort=st.booleans(), crash=st.sampled_from([None, "tumbling 14 rad/s"]),
    battery_low=st.booleans(), dt_s=st.floats(1e-3, 0.1), mocap_rate_ok=st.booleans())


@settings(max_examples=300)
@given(st.sampled_from(["landed", "bonded", "aborted", "crashed", "failsafe"]),
       st.sampled_from(list(AbortReason)), st.lists(any_inputs, min_size=1, max_size=5),
       st.sampled_from([CFG, HCFG, OCFG]))
def test_done_is_absorbing(outcome, reason, inputs, cfg):
    s0 = state(Phase.DONE, 5.0, outcome=outcome, abort_reason=reason)
    s = s0
    for i in inputs:
        s, out = step(s, i, cfg)
        assert s == s0
        assert out.requests == ()
        assert isinstance(out.guidance, (Silent, Idle))


@settings(max_examples=150, deadline=None)
@given(st.sampled_from([Phase.ABORT, Phase.RECOVER, Phase.HOVER, Phase.LAND]),
       st.lists(any_inputs.filter(lambda i: i.est is not None), min_size=1, max_size=12))
def test_no_second_landing_attempt_after_an_abort(phase, inputs):
    """After an abort the sequencer recovers and lands; it never re-enters APPROACH or FLARE."""
    s = state(phase, 0.0, after_abort=True, abort_reason=AbortReason.LANDING_SEQUENCE)
    t = 0.0
    for i in inputs:
        t += i.dt_s + (i.t_s % 3.0)
        s, _ = step(s, replace(i, t_s=t), CFG)
        assert s.phase not in (Phase.APPROACH, Phase.FLARE)


# ================================================================= the table
def test_every_phase_has_a_handler():
    assert set(HANDLERS) == set(Phase)
    with pytest.raises(TypeError):
        HANDLERS[Phase.DONE] = HANDLERS[Phase.ARM]          # read-only: no module-level mutable dict


# Every edge the module docstring draws, and the global ones (crash, link, mocap, corridor).
EDGES = frozenset({
    (Phase.PREFLIGHT, Phase.ARM), (Phase.PREFLIGHT, Phase.DONE), (Phase.ARM, Phase.SPOOL_UP),
    (Phase.SPOOL_UP, Phase.TAKEOFF), (Phase.SPOOL_UP, Phase.DISARM), (Phase.TAKEOFF, Phase.HOVER),
    (Phase.TAKEOFF, Phase.LAND), (Phase.HOVER, Phase.APPROACH), (Phase.HOVER, Phase.LAND),
    (Phase.APPROACH, Phase.FLARE), (Phase.APPROACH, Phase.ABORT), (Phase.FLARE, Phase.ABORT),
    (Phase.ABORT, Phase.BONDED), (Phase.ABORT, Phase.RECOVER), (Phase.BONDED, Phase.DISARM),
    (Phase.RECOVER, Phase.HOVER), (Phase.LAND, Phase.DISARM), (Phase.DISARM, Phase.DONE),
    (Phase.ARM, Phase.DISARM),                                 # never armed by arm_timeout_s
    (Phase.ABORT, Phase.DISARM),                               # pull-off undecided: the safe state
    (Phase.RECOVER, Phase.BONDED),                             # held by the pad while recovering
    (Phase.FLARE, Phase.RECOVER),                              # missed the plate, or sliding off it
    (Phase.RECOVER, Phase.LAND),                               # recover_max_s
    (Phase.FAILSAFE_LAND, Phase.DONE), (Phase.LINK_LOST, Phase.DONE),
    (Phase.HOVER, Phase.EXCITE), (Phase.EXCITE, Phase.LAND),  # identification missions
    (Phase.HOVER, Phase.PROBE), (Phase.PROBE, Phase.HOVER), (Phase.PROBE, Phase.LAND),   # the response probe
    *((p, Phase.DONE) for p in Phase if p not in (Phase.BONDED, Phase.DONE)),       # crash reported
    *((p, Phase.LINK_LOST) for p in FLIGHT_PHASES | {Phase.FAILSAFE_LAND}),
    *((p, Phase.FAILSAFE_LAND) for p in FLIGHT_PHASES),
    *((p, Phase.RECOVER) for p in (Phase.TAKEOFF, Phase.HOVER, Phase.EXCITE, Phase.PROBE)),   # corridor predicted
})
# an identification mission's schedule (HOVER -> EXCITE -> LAND)
ECFG = replace(CFG, excitation=excite_schedule(CFG.hover_pos_ned_m, CFG.hover_yaw_rad, ExciteParams()))
# a landing with the response probe (HOVER -> PROBE -> HOVER -> APPROACH)
PCFG = replace(CFG, probe=ProbeParams())
# healthy inputs too (no crash, link up, mocap fresh), so that the phases' own rules get a turn
healthy_inputs = st.builds(lambda i, e: replace(i, est=e, crash=None, link_ok=True, est_fresh=True),
                           any_inputs, st.sampled_from(ESTIMATES[1:] + [est(P_TD + 0.5 * N, 0.5 * N)]))  # + receding


@pytest.mark.parametrize("phase", list(Phase), ids=lambda p: p.value)
@settings(max_examples=60, deadline=None)
@given(after_abort=st.booleans(), cfg=st.sampled_from([CFG, OCFG, ECFG, PCFG]),
       inputs=st.lists(st.one_of(healthy_inputs, any_inputs.filter(lambda i: i.est is not None or not i.est_fresh)),
                       min_size=1, max_size=8))
def test_every_step_takes_a_drawn_edge_and_only_done_has_an_outcome(phase, after_abort, cfg, inputs):
    s, t = state(phase, 0.0, after_abort=after_abort), 0.0
    for i in inputs:
        t += i.dt_s + (i.t_s % 3.0)
        prev = s
        s, out = step(s, replace(i, t_s=t), cfg)
        assert s.phase in HANDLERS
        assert s.phase is prev.phase or (prev.phase, s.phase) in EDGES
        if s.phase is not prev.phase:
            assert s.phases[-1] == (s.phase.value, round(t, 3)) and s.t_phase_s == t
        assert (s.outcome is not None) == (s.phase is Phase.DONE and phase is not Phase.DONE)
        assert all(isinstance(r, Request) for r in out.requests)
        assert all(isinstance(e, str) for e in out.events)


def test_outcome_reads_as_the_plain_word():
    """summary.json, the console's closing line and the dashboard show the value, not the enum name."""
    o = Outcome.BONDED
    assert o == "bonded" and o in {"landed", "bonded", "aborted"}
    assert str(o) == f"{o}" == "bonded" and json.dumps({"outcome": o}, indent=2) == '{\n  "outcome": "bonded"\n}'
    assert {x.value for x in Outcome} == {"landed", "bonded", "aborted", "crashed", "failsafe"}


def test_a_refused_disarm_is_asked_again_then_forced_once_the_vehicle_is_still():
    s, out = step(state(Phase.DISARM, 10.0), inp(10.0, ON_GROUND), CFG)
    assert out.requests == (Request.INTERLOCK_LOW, Request.DISARM)
    t = 10.0
    while t < 10.0 + CFG.disarm_force_after_s - 0.05:
        t += 0.1
        s, out = step(s, inp(t, ON_GROUND), CFG)
        assert Request.FORCE_DISARM not in out.requests
    moving = est([0.0, 0.0, -0.16], [0.0, 0.0, 0.5])
    s, out = step(s, inp(10.0 + CFG.disarm_force_after_s + 0.5, moving), CFG)
    assert Request.FORCE_DISARM not in out.requests          # not while mocap sees it move
    s, out = step(s, inp(10.0 + CFG.disarm_force_after_s + 3.0, ON_GROUND), CFG)
    assert out.requests == (Request.INTERLOCK_LOW, Request.FORCE_DISARM)
    s, out = step(s, inp(10.0 + CFG.disarm_force_after_s + 3.1, ON_GROUND, armed=False), CFG)
    assert s.phase is Phase.DONE


def test_after_a_mocap_loss_a_vehicle_seen_down_and_still_is_disarmed_by_the_ground_station():
    """ArduPilot's LAND does not disarm a heli with the interlock high: once mocap is back and
    shows it down and still for 1 s, the ground station lowers the interlock and disarms."""
    s = state(Phase.FAILSAFE_LAND, 0.0, abort_reason=AbortReason.MOCAP_LOST)
    s, out = step(s, inp(0.5, None, est_fresh=False), CFG)
    assert out.requests == (Request.MODE_LAND,)
    s, out = step(s, inp(3.0, ON_GROUND), CFG)
    assert Request.DISARM not in out.requests                 # seen down, not yet for 1 s
    s, out = step(s, inp(4.1, ON_GROUND), CFG)
    assert out.requests == ()                                 # at the next request round
    s, out = step(s, inp(5.1, ON_GROUND), CFG)
    assert out.requests == (Request.INTERLOCK_LOW, Request.DISARM)
    s, out = step(s, inp(4.1 + CFG.disarm_force_after_s + 0.1, ON_GROUND), CFG)
    assert out.requests == (Request.INTERLOCK_LOW, Request.FORCE_DISARM)
    s, out = step(s, inp(16.0, ON_GROUND, armed=False), CFG)
    assert s.phase is Phase.DONE and s.outcome == "failsafe"


def test_level_beside_a_shallow_pad_in_its_touchdown_plane_is_not_on_the_pad():
    """The touchdown plane goes on beyond the plate: a vehicle hovering level 1.5 m short of a
    10 deg pad, at the plane's height, is aligned within 15 deg and on the plane, yet not on the
    pad. RECOVER flies it home (no pull-off guidance), ABORT brakes it (no pull-off)."""
    cfg, _, _ = config_for("slope10")
    c, a = np.asarray(cfg.pad_nominal_center_ned_m), float(cfg.pad_nominal_pitch_rad)
    td, n = touchdown_point(c, a, cfg)
    beside = td - 1.5 * np.array([math.cos(a), 0.0, -math.sin(a)])       # down the slope, in the plane
    pad = PadEstimate(c, q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, a, 0.0])), 50, 0.0)
    e = est(beside)
    assert alignment_rad(e.dcm, n) < math.radians(15.0) and abs(float((beside - td) @ n)) < 1e-9
    s, out = step(state(Phase.RECOVER, 0.0, after_abort=True), inp(0.1, e, pad=pad), cfg)
    assert isinstance(out.guidance, (Brake, Hover))
    s, out = step(state(Phase.ABORT, 0.0), inp(0.1, e, pad=pad), cfg)
    assert isinstance(out.guidance, Brake) and s.pull_since_s is None
    on = est(td, rot=Rotation.from_euler("ZYX", [0.0, a, 0.0]))
    s, out = step(state(Phase.ABORT, 0.0), inp(0.1, on, pad=pad), cfg)
    assert isinstance(out.guidance, OpenLoopAttitude) and s.pull_since_s == 0.1


@pytest.mark.parametrize("offset_m,pitch_deg,approach", [
    ((0.0, 0.0, 0.0), 0.0, True), ((0.2, 0.0, 0.0), 0.0, True), ((0.0, 0.2, 0.0), 3.0, True),
    ((2.0, 0.0, 0.0), 0.0, False), ((0.0, 1.0, 0.0), 0.0, False), ((0.0, 0.0, 0.0), 8.0, False),
])
def test_the_measured_pad_is_checked_against_its_survey_before_the_approach(offset_m, pitch_deg, approach):
    """A pad mocap measures 2 m north or 1 m east of its survey, or 8 deg off its pitch, is
    refused with the reason named (issue 11); within the mission's tolerance the approach flies."""
    pad = PadEstimate(CENTER + np.array(offset_m),
                      q_wxyz_from_rotation(Rotation.from_euler("ZYX", [0.0, PITCH + math.radians(pitch_deg), 0.0])), 50, 0.0)
    s, out = step(state(Phase.HOVER), inp(CFG.hold_s, AT_HOVER, pad=pad), CFG)
    if approach:
        assert s.phase is Phase.APPROACH
    else:
        assert s.phase is Phase.LAND and s.abort_reason is AbortReason.PAD_CHECK
        assert any(e.startswith("no approach: the measured pad") for e in out.events), out.events


def test_the_sequencers_state_update_is_dataclasses_replace():
    """_evolve (the sequencer's own replace, at half the cost) makes what dataclasses.replace
    makes, field for field, and refuses a field SeqState does not have as replace does."""
    from dataclasses import fields, replace
    from gcs.mission.sequencer import _evolve
    base = SeqState(phase=Phase.FLARE, t_phase_s=3.0, phases=(("PREFLIGHT", 0.0),), recoveries=1)
    for f in fields(SeqState):
        value = getattr(base, f.name)
        other = {bool: lambda v: not v, int: lambda v: v + 1, float: lambda v: v + 0.5,
                 tuple: lambda v: v + (("x", 1.0),)}.get(type(value), lambda v: v)(value)
        got, want = _evolve(base, **{f.name: other}), replace(base, **{f.name: other})
        assert got == want and type(got) is SeqState
        assert all(getattr(got, g.name) is getattr(want, g.name) for g in fields(SeqState))
    assert _evolve(base, phase=Phase.ABORT, t_phase_s=4.0) == replace(base, phase=Phase.ABORT, t_phase_s=4.0)
    with pytest.raises(TypeError):
        _evolve(base, no_such_field=1)
    with pytest.raises(TypeError):
        replace(base, no_such_field=1)
