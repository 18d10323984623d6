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
from gcs.control.flare import FlareModel, brake_time_s, pitch_path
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
def model(shaping: AttitudeShaping, delay_s: float = 0.0) -> FlareModel:
    """The mission's planner model with this shaping and no command delay (unless given)."""
    return dataclasses.replace(CFG.flare_model, shaping=shaping, delay_s=delay_s)


def t_to(path, level_rad, dt=0.01) -> float:
    return (int(np.argmax(np.asarray(path) >= level_rad)) + 1) * dt


def test_shaping_slows_the_predicted_pitch_up_and_more_with_a_longer_tc():
    """A longer ATC_INPUT_TC slows the pitch-up. Against no shaping at all the comparison holds
    for a unit rate feedforward (the shaped target is then a slowed command); the shipped
    vehicle feeds 1.57 times the target's rate forward, which at TC 0.05 s outruns the plain law."""
    a = math.radians(60.0)
    t90 = {tc: t_to(pitch_path(0.0, 0.0, 0.0, a, model(AttitudeShaping(tc)), 150), 0.9 * a) for tc in (0.05, 0.15, 0.3)}
    assert t90[0.05] < t90[0.15] < t90[0.3]
    unit = {tc: t_to(pitch_path(0.0, 0.0, 0.0, a, dataclasses.replace(model(AttitudeShaping(tc)), rate_ff_gain=1.0), 150),
                     0.9 * a) for tc in (0.05, 0.15, 0.3)}
    t90_off = t_to(pitch_path(0.0, 0.0, 0.0, a, model(OFF), 150), 0.9 * a)
    assert t90_off < unit[0.05] < unit[0.15] < unit[0.3]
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


def test_a_command_delay_shifts_the_path_by_its_steps():
    """With a delay of d steps and the commands already sent all equal to the current one, a
    vehicle at rest on that command stays there for d steps, then flies the undelayed path;
    a different history of commands sent changes the first steps."""
    a = math.radians(60.0)
    for s in (OFF, AttitudeShaping(0.05)):
        m0, m4 = model(s), model(s, delay_s=0.04)
        base = pitch_path(0.3, 0.0, 0.3, a, m0, 60)
        late = pitch_path(0.3, 0.0, 0.3, a, m4, 64)
        assert late[:4] == pytest.approx([0.3] * 4, abs=1e-12)      # a vehicle at rest on its command
        assert late[4:] == pytest.approx(base, abs=1e-12)
        other = pitch_path(0.3, 0.0, 0.3, a, m4, 64, cmd_history_rad=[0.5] * 4)
        assert other[3] > late[3]


def test_brake_hold_depends_on_the_shaping():
    tilt = math.radians(20.0)
    fast, slow = (brake_time_s(2.0, 0.0, 0.0, tilt, model(s)) for s in (OFF, AttitudeShaping(0.3)))
    assert fast != slow and 0.0 < fast < 3.0 and 0.0 < slow < 3.0


# ---------------------------------------------------------------- oracle: one candidate at a time
def reference_fly(rel, v0, th, qs, thrust, n, a, skid, m, history):
    """One candidate, scalar Python: the integrator _fly is for every candidate at once."""
    nd = int(round(m.thrust_delay_s / m.dt_s))
    hist = list(history)[-nd:] if history and nd else []
    cmds = [thrust[0]] * (nd - len(hist)) + hist + list(thrust[:len(thrust) - nd])
    x, z = rel
    vx, vz = v0[0], v0[2]
    for i in range(len(th)):
        h = x * n[0] + z * n[1]
        ac = max(math.cos(th[i] - a), 0.1)
        dist = (h + skid + m.hub_height_m * ac) / ac
        ge = 1.0
        if m.rotor_radius_m > 0 and dist < 8 * m.rotor_radius_m:
            kk = m.rotor_radius_m / (4 * max(dist, 0.5 * m.rotor_radius_m))
            ge = 1.0 / (1.0 - kk * kk)
        t = max(cmds[i] * ge, 0.0) / m.mass_kg
        vx = (1 - m.drag_per_s * m.dt_s) * vx - m.dt_s * t * math.sin(th[i])
        vz = (1 - m.drag_per_s * m.dt_s) * vz + m.dt_s * (GRAVITY_M_S2 - t * math.cos(th[i]))
        x, z = x + vx * m.dt_s, z + vz * m.dt_s
        end_lift = skid * (1.0 - math.cos(th[i] - a)) - m.skid_half_length_m * abs(math.sin(th[i] - a))
        if x * n[0] + z * n[1] + end_lift <= 0.0 < h:     # the leading skid end at the plate
            return (x, z), (vx, vz), (i + 1) * m.dt_s, th[i], abs(qs[i])
    return (x, z), (vx, vz), math.inf, 0.0, 0.0


@pytest.mark.parametrize("extra", [{}, {"thrust_delay_s": 0.0, "rotor_radius_m": 0.0}])
def test_vectorised_integrator_equals_the_step_loop(extra):
    from gcs.control.flare import _fly, pitch_response, thrust_laws
    rng = np.random.default_rng(7)
    m = dataclasses.replace(CFG.flare_model, **extra)
    a = float(CFG.pad_nominal_pitch_rad)
    n = np.array([-math.sin(a), -math.cos(a)])
    steps = int(m.horizon_s / m.dt_s)
    reached = 0
    for _ in range(40):
        rel = rng.normal(0.0, 0.6, 2) - 0.8 * n
        v0 = np.array([-2.5 * n[0], 0.0, -2.5 * n[1]]) + rng.normal(0.0, 0.7, 3)    # towards the pad
        th0 = rng.uniform(-0.3, 1.0)
        th, q = pitch_response(th0, rng.uniform(-2, 2), th0, a, m, steps)
        laws = thrust_laws(np.array(th)[:, None], a, m)[:, 0, :]
        cols = rng.choice(laws.shape[1], 12, replace=False)
        hist = list(rng.uniform(5.0, 20.0, 15)) if rng.random() < 0.5 else None
        # the compiled laws (laws_of, evaluated in the kernel) against thrust_laws' arrays
        thp, qp = np.array(th)[:, None], np.array(q)[:, None]
        got = _fly(rel, v0, thp, qp, np.zeros(cols.size, int), cols, n, a, CFG.skid_depth_m, m, hist)
        assert list(got[5]) == list(laws[0, cols])                      # each candidate's first command
        for c in range(cols.size):
            want = reference_fly(rel, v0, th, q, list(laws[:, cols[c]]), n, a, CFG.skid_depth_m, m, hist)
            assert got[2][c] == want[2]
            assert got[0][c] == pytest.approx(want[0], abs=1e-9) and got[1][c] == pytest.approx(want[1], abs=1e-9)
            if math.isfinite(want[2]):
                assert got[3][c] == pytest.approx(want[3]) and got[4][c] == pytest.approx(want[4])
                reached += 1
    assert reached > 30                        # the sample covers contacts
