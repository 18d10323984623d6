"""gcs/control/shaping.py and the flare planner's model of the vehicle's attitude shaping:
the shaping value type, its agreement with the emulator's, the shaped pitch path, and the
vectorised planner against the per-step loop it replaced (an oracle)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from contract.frames import GRAVITY_M_S2, dcm_from_euler, so3_log_matrix
from gcs.app.config import build_config, planner_shaping
from gcs.control.flare import FlareModel, FlarePlan, brake_time_s, pitch_path, plan_flare
from gcs.control.shaping import AttitudeShaping, shaped_rate
from gcs.estimation.pad_frame import touchdown_plane
from gcs.mission.missionfile import load_mission
from sitl.autopilot import attitude as sitl_attitude
from sitl.autopilot.emulator import DEFAULT_PARAMS

from conftest import MISSIONS, config_for

CFG, _, _ = config_for("slope60")
OFF = AttitudeShaping(enabled=False)


# ---------------------------------------------------------------- the value type
def test_defaults_are_ardupilots():
    s = AttitudeShaping()
    assert (s.input_tc_s, s.rate_max_rad_s, s.enabled) == (0.15, 0.0, True)
    assert s.accel_max_rad_s2 == pytest.approx(math.radians(1100.0))


def test_from_params_in_ardupilot_units():
    s = AttitudeShaping.from_params({"ATC_INPUT_TC": 0.2, "ATC_ACCEL_P_MAX": 72000.0, "ATC_RATE_P_MAX": 180.0,
                                     "ATC_RATE_FF_ENAB": 0})
    assert s == AttitudeShaping(0.2, pytest.approx(math.radians(720.0)), pytest.approx(math.pi), False)
    assert AttitudeShaping.from_params({}) == AttitudeShaping()                    # missing: the default
    assert AttitudeShaping.from_params({"GUID_TIMEOUT": 0.5}) == AttitudeShaping()
    assert AttitudeShaping.from_params({"ATC_INPUT_TC": 0.05}).input_tc_s == 0.05


def test_the_ground_stations_defaults_are_the_emulators():
    """Both sides describe ArduPilot's defaults; the pitch axis of the emulator's stock
    parameters is the ground station's default shaping."""
    sitl = sitl_attitude.Shaping.from_params(DEFAULT_PARAMS)
    gcs = AttitudeShaping()
    assert (sitl.input_tc_s, sitl.accel_max_rad_s2[1], sitl.rate_max_rad_s[1], sitl.enabled) == pytest.approx(
        (gcs.input_tc_s, gcs.accel_max_rad_s2, gcs.rate_max_rad_s, gcs.enabled))


def test_planner_shaping_takes_what_the_ground_station_sets():
    assert planner_shaping({}) == AttitudeShaping()
    assert planner_shaping({"GUID_TIMEOUT": 0.5, "ATC_INPUT_TC": 0.05}).input_tc_s == 0.05
    station = build_config(load_mission(MISSIONS / "slope60.yaml"))
    assert station.seq.flare_model.shaping == AttitudeShaping.from_params(station.vehicle_params)
    assert station.seq.flare_model.shaping.input_tc_s == station.vehicle_params["ATC_INPUT_TC"]


@pytest.mark.parametrize("s", [AttitudeShaping(), AttitudeShaping(0.05), AttitudeShaping(rate_max_rad_s=1.5)])
def test_shaped_rate_is_the_emulators_shaper_on_the_pitch_axis(s):
    """The ground station's scalar shaper and the emulator's 3-axis one, stepped alike, give
    the same pitch target for a pitch step (the two sides share no code, only ArduPilot)."""
    dt = 0.001
    sh = sitl_attitude.Shaping(s.input_tc_s, (s.accel_max_rad_s2,) * 3, (s.rate_max_rad_s,) * 3, True)
    cmd_rad = math.radians(70.0)
    tgt, th, w = sitl_attitude.Target(dcm_from_euler(0.0, 0.0, 0.0)), 0.0, 0.0
    for _ in range(800):
        tgt = sitl_attitude.shape(tgt, dcm_from_euler(0.0, cmd_rad, 0.0), sh, dt)
        th += w * dt
        w = shaped_rate(cmd_rad - th, w, s, dt)
        assert w == pytest.approx(tgt.omega_rad_s[1], abs=1e-9)
    assert th == pytest.approx(float(so3_log_matrix(tgt.dcm)[1]), abs=1e-9)


# ---------------------------------------------------------------- the predicted pitch
def model(shaping: AttitudeShaping) -> FlareModel:
    return dataclasses.replace(CFG.flare_model, shaping=shaping)


def t_to(path, level_rad, dt=0.01) -> float:
    return (int(np.argmax(np.asarray(path) >= level_rad)) + 1) * dt


def test_shaping_slows_the_predicted_pitch_up_and_more_with_a_longer_tc():
    a = math.radians(60.0)
    t90 = {tc: t_to(pitch_path(0.0, 0.0, 0.0, a, model(AttitudeShaping(tc)), 150), 0.9 * a) for tc in (0.05, 0.15, 0.3)}
    t90_off = t_to(pitch_path(0.0, 0.0, 0.0, a, model(OFF), 150), 0.9 * a)
    assert t90_off < t90[0.05] < t90[0.15] < t90[0.3]
    path = pitch_path(0.0, 0.0, 0.0, a, model(AttitudeShaping()), 300)
    assert max(path) < a + math.radians(2.0) and path[-1] == pytest.approx(a, abs=math.radians(0.5))


def test_pitch_path_off_is_the_paper_law_model():
    """Shaping off: the rate demand is k (theta_c - theta), clipped, through the rate lag."""
    m = model(OFF)
    a, th, q, thc = math.radians(60.0), 0.1, 0.5, 0.2
    af, aq = math.exp(-m.dt_s / m.pitch_filter_tau_s), 1.0 - math.exp(-m.dt_s / m.rate_lag_s)
    want = []
    for _ in range(50):
        thc = a + (thc - a) * af
        q += aq * (max(-m.pitch_rate_max_rad_s, min(m.pitch_rate_max_rad_s, m.attitude_gain_per_s * (thc - th))) - q)
        th += q * m.dt_s
        want.append(th)
    assert pitch_path(0.1, 0.5, 0.2, a, m, 50) == pytest.approx(want, abs=1e-12)


def test_brake_hold_depends_on_the_shaping():
    tilt = math.radians(20.0)
    fast, slow = (brake_time_s(2.0, 0.0, 0.0, tilt, model(s)) for s in (OFF, AttitudeShaping(0.3)))
    assert fast != slow and 0.0 < fast < 3.0 and 0.0 < slow < 3.0


# ---------------------------------------------------------------- oracle: the loop it replaced
def reference_plan(pos_ned_m, vel_ned_m_s, pitch_rad, pitch_cmd_rad, pad_center_ned_m, pad_pitch_rad, skid_depth_m,
                   m, pitch_rate_rad_s=0.0) -> FlarePlan:
    """The planner as it was: every candidate's pitch and translation stepped together, one
    10 ms step at a time, paper-law pitch model (shaping off)."""
    a = pad_pitch_rad
    n = np.array([-math.sin(a), -math.cos(a)])
    t_up = np.array([math.cos(a), -math.sin(a)])
    p0 = touchdown_plane(pad_center_ned_m, [n[0], 0.0, n[1]], skid_depth_m)
    rel = np.array([pos_ned_m[0] - p0[0], pos_ned_m[2] - p0[2]])
    const = np.linspace(0.0, m.thrust_max_n, m.n_thrust)
    kappa = np.linspace(0.6, 1.6, m.n_thrust)
    k = 2 * m.n_thrust
    is_null = np.r_[np.zeros(m.n_thrust, bool), np.ones(m.n_thrust, bool)]
    level = np.r_[const, kappa]
    w_null = m.mass_kg * GRAVITY_M_S2 * math.sin(a)

    def thrust_of(theta):
        null = level * w_null / np.maximum(np.sin(a - theta), 0.05)
        return np.clip(np.where(is_null, null, level), 0.0, m.thrust_max_n)
    x = np.tile(rel, (k, 1))
    v = np.tile([vel_ned_m_s[0], vel_ned_m_s[2]], (k, 1)).astype(float)
    th = np.full(k, float(pitch_rad))
    q = np.full(k, float(pitch_rate_rad_s))
    thc = float(pitch_cmd_rad)
    done = np.zeros(k, bool)
    t_c = np.full(k, np.inf)
    x_c, v_c, th_c = np.zeros((k, 2)), np.zeros((k, 2)), np.zeros(k)
    af = math.exp(-m.dt_s / m.pitch_filter_tau_s)
    aq = 1.0 - math.exp(-m.dt_s / m.rate_lag_s)
    qmax = m.pitch_rate_max_rad_s
    h_prev = x @ n
    for i in range(int(m.horizon_s / m.dt_s)):
        thc = a + (thc - a) * af
        q = q + aq * (np.clip(m.attitude_gain_per_s * (thc - th), -qmax, qmax) - q)
        th = th + q * m.dt_s
        thrust = thrust_of(th)
        acc = np.stack([-thrust / m.mass_kg * np.sin(th), GRAVITY_M_S2 - thrust / m.mass_kg * np.cos(th)], 1)
        acc -= m.drag_per_s * v
        v = v + acc * m.dt_s
        x = x + v * m.dt_s
        h = x @ n
        hit = (~done) & (h <= 0.0) & (h_prev > 0.0)
        t_c[hit] = (i + 1) * m.dt_s
        x_c[hit], v_c[hit], th_c[hit] = x[hit], v[hit], th[hit]
        done |= hit
        h_prev = h
    s = x_c @ t_up
    vn, vt, err = -(v_c @ n), np.abs(v_c @ t_up), np.abs(th_c - a)
    cost = np.where(done, (s / 0.1) ** 2 + (vt / 0.3) ** 2 + ((vn - m.target_normal_speed_m_s) / 0.25) ** 2
                    + (err / m.align_tol_rad) ** 2, 1e6 + np.abs(h_prev))
    j = int(np.argmin(cost))
    thrust_now = float(thrust_of(np.array([float(pitch_rad)]).repeat(k))[j])
    feasible = bool(done[j] and err[j] <= m.align_tol_rad and abs(s[j]) <= 0.35 and vt[j] <= m.max_tangential_speed_m_s
                    and m.min_normal_speed_m_s <= vn[j] <= m.max_normal_speed_m_s)
    return FlarePlan(feasible, thrust_now, float(t_c[j]), float(s[j]), float(vn[j]), float(vt[j]), float(err[j]))


def test_vectorised_planner_equals_the_step_loop():
    rng = np.random.default_rng(7)
    m = model(OFF)
    center = np.asarray(CFG.pad_nominal_center_ned_m)
    reached = feasible = 0
    for _ in range(150):
        pos, vel = center + rng.normal(0.0, 0.6, 3), rng.normal(0.0, 2.0, 3)
        th = rng.uniform(-0.3, 1.0)
        args = (pos, vel, th, th + rng.uniform(-0.2, 0.5), center, float(CFG.pad_nominal_pitch_rad), CFG.skid_depth_m,
                m, rng.uniform(-2.0, 2.0))
        want, got = reference_plan(*args), plan_flare(*args)
        assert got.feasible == want.feasible and got.t_contact_s == want.t_contact_s
        for f in ("thrust_n", "offset_m", "normal_speed_m_s", "tangential_speed_m_s", "pitch_error_rad"):
            assert getattr(got, f) == pytest.approx(getattr(want, f), abs=1e-9), f
        reached += math.isfinite(want.t_contact_s)
        feasible += want.feasible
    assert reached > 30 and feasible > 0          # the sample covers contacts, misses and a feasible plan
