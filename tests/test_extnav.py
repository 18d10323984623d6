"""Poses to the vehicle (issue 13): the helicopter's estimate forwarded to the autopilot's EKF as
VISION_POSITION_ESTIMATE, decimated from the mocap rate on capture times, strictly increasing
usec, the reset counter on each estimator restart, ArduPilot's covariance layout, the origin
once; and what the emulated autopilot accepts and counts."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.estimation.estimator import RESTART_GAP_S, PoseSample, estimate_step
from gcs.estimation.extnav import (MIN_INTERVAL_S, ExtNavConfig, ForwardState, GlobalOrigin, VisionPose,
                                   forward_step, pose_covariance)
from gcs.io.link import VehicleLink

Q0 = np.array([1.0, 0.0, 0.0, 0.0])


def _flight(times_s, cfg=ExtNavConfig(), pos=lambda t: np.array([0.1 * t, 0.0, -1.0])):
    """Feed poses captured at ``times_s`` through the estimator and the forwarder, as the runner
    does once per tick; the messages sent, in order."""
    est, st, out = None, ForwardState(), []
    for t in times_s:
        est = estimate_step(est, PoseSample("heli", t, pos(t), Q0, t))
        st, msgs = forward_step(st, est, cfg)
        out += msgs
    return st, out


def _poses(msgs):
    return [m for m in msgs if isinstance(m, VisionPose)]


MOCAP_100HZ = [k * 0.01 for k in range(301)]        # 3 s at 100 Hz


@pytest.mark.parametrize("rate_hz,intervals_ms", [(50, {20}), (25, {40}), (30, {30, 40}), (10, {100})])
def test_decimation_from_100_hz_keeps_the_rate_on_capture_times(rate_hz, intervals_ms):
    _, msgs = _flight(MOCAP_100HZ, ExtNavConfig(rate_hz=rate_hz))
    usec = [p.usec for p in _poses(msgs)]
    gaps = {round((b - a) / 1000) for a, b in zip(usec, usec[1:])}
    assert gaps == intervals_ms
    assert len(usec) - 1 == pytest.approx(3.0 * rate_hz, abs=1)      # the rate, averaged


def test_never_faster_than_ekf3_fuses():
    """EKF3 drops a sample less than 20 ms after the last (extNavIntervalMin_ms): a 50 Hz
    schedule on a jittery 200 Hz stream still spaces them 20 ms at least."""
    times = sorted({round(k * 0.005 + (0.002 if k % 3 == 0 else 0.0), 6) for k in range(400)})
    _, msgs = _flight(times, ExtNavConfig(rate_hz=50))
    usec = [p.usec for p in _poses(msgs)]
    assert min(b - a for a, b in zip(usec, usec[1:])) >= MIN_INTERVAL_S * 1e6 - 1


def test_usec_is_the_capture_time_and_strictly_increases():
    """The capture time, not the receive time; a repeated or older estimate sends nothing."""
    est = estimate_step(None, PoseSample("heli", 12.34, np.zeros(3), Q0, t_rx_s=99.0))
    st, msgs = forward_step(ForwardState(), est, ExtNavConfig())
    assert _poses(msgs)[0].usec == 12_340_000
    assert forward_step(st, est, ExtNavConfig())[1] == ()                  # the same pose again
    older = estimate_step(None, PoseSample("heli", 12.0, np.zeros(3), Q0, t_rx_s=99.1))
    assert forward_step(st, older, ExtNavConfig())[1] == ()                # an older one
    _, msgs = _flight([0.0, 0.01, 0.02, 0.05, 0.5, 0.51, 1.2, 1.3])
    usec = [p.usec for p in _poses(msgs)]
    assert all(b > a for a, b in zip(usec, usec[1:]))


def test_the_pose_is_ned_position_and_zyx_euler_of_the_estimate():
    q = np.array([math.cos(0.25), 0.0, 0.0, math.sin(0.25)])           # yaw 0.5 rad
    est = estimate_step(None, PoseSample("heli", 1.0, np.array([1.0, -2.0, -3.0]), q, 1.0))
    pose = _poses(forward_step(ForwardState(), est, ExtNavConfig())[1])[0]
    assert pose.pos_ned_m == (1.0, -2.0, -3.0)
    assert pose.euler_rad == pytest.approx((0.0, 0.0, 0.5))


def test_reset_counter_counts_estimator_restarts_after_an_outage():
    """A capture gap of RESTART_GAP_S or more restarts the estimator; the next pose carries a new
    reset counter, so the EKF resets to it instead of rejecting a jump. A shorter gap does not."""
    times = [k * 0.01 for k in range(50)]                                   # to 0.49 s
    times += [0.49 + RESTART_GAP_S + 0.1 + k * 0.01 for k in range(50)]     # a 0.6 s outage
    times += [times[-1] + 0.3 + k * 0.01 for k in range(20)]               # a 0.3 s dropout: no restart
    st, msgs = _flight(times)
    counters = [p.reset_counter for p in _poses(msgs)]
    assert counters[0] == 0 and counters[-1] == 1 and st.resets == 1
    assert counters == sorted(counters)                                     # changes once, at the outage


def test_a_jump_the_estimator_refused_is_a_reset_once_it_is_taken():
    """Mocap re-aligned by 1 m: the estimator refuses the jump as a glitch until the gap reaches
    RESTART_GAP_S, then takes it; that pose goes out with the counter incremented."""
    jump_at = 1.0
    st, msgs = _flight([k * 0.01 for k in range(200)],
                       pos=lambda t: np.array([0.0, 0.0 if t < jump_at else 1.0, -1.0]))
    poses = _poses(msgs)
    first_moved = next(p for p in poses if p.pos_ned_m[1] == 1.0)
    assert first_moved.reset_counter == 1 and st.resets == 1
    assert all(p.reset_counter == 0 for p in poses if p.usec < first_moved.usec)


def test_reset_counter_wraps_at_256():
    st = ForwardState(last_t_s=0.0, next_due_s=0.03, reset_counter=255)
    est = estimate_step(None, PoseSample("heli", 5.0, np.zeros(3), Q0, 5.0))
    st, msgs = forward_step(st, est, ExtNavConfig())
    assert _poses(msgs)[0].reset_counter == 0


def test_covariance_is_the_upper_triangle_arudpilot_reads_the_diagonal_of():
    """Oracle: the 6x6 matrix's upper triangle row by row (numpy's triu order); ArduPilot's
    posErr = sqrt(c0 + c6 + c11), angErr = sqrt(c15 + c18 + c20) (GCS_Common.cpp)."""
    sp, sa = 0.01, math.radians(1.0)
    c = pose_covariance(sp, sa)
    full = np.diag([sp ** 2] * 3 + [sa ** 2] * 3)
    assert len(c) == 21
    assert c == tuple(full[np.triu_indices(6)])
    assert [i for i, v in enumerate(c) if v != 0.0] == [0, 6, 11, 15, 18, 20]
    assert math.sqrt(c[0] + c[6] + c[11]) == pytest.approx(math.sqrt(3) * sp)
    assert math.sqrt(c[15] + c[18] + c[20]) == pytest.approx(math.sqrt(3) * sa)


def test_origin_goes_once_before_the_first_pose_and_nothing_when_disabled():
    st, msgs = _flight(MOCAP_100HZ[:50])
    assert isinstance(msgs[0], GlobalOrigin) and isinstance(msgs[1], VisionPose)
    assert sum(isinstance(m, GlobalOrigin) for m in msgs) == 1 and st.origin_sent
    assert _flight(MOCAP_100HZ, ExtNavConfig(enabled=False))[1] == []


def test_the_origin_is_sent_again_until_the_vehicle_reports_it():
    """ArduPilot ignores an origin that comes before its EKF runs, and a radio can lose one: sent
    every ORIGIN_RESEND_S until GPS_GLOBAL_ORIGIN says the vehicle holds one, then never again."""
    from dataclasses import replace
    from gcs.estimation.extnav import ORIGIN_RESEND_S
    times = [k * 0.01 for k in range(350)]                       # 3.5 s of 100 Hz mocap
    st, msgs = _flight(times)
    origins = [k for k, m in enumerate(msgs) if isinstance(m, GlobalOrigin)]
    assert len(origins) == 1 + int(3.5 // ORIGIN_RESEND_S)        # at 0, 1, 2, 3 s
    assert all(isinstance(msgs[k + 1], VisionPose) for k in origins) and not st.origin_confirmed
    est, st, out = None, ForwardState(), []
    for t in times:                                               # confirmed after the first
        est = estimate_step(est, PoseSample("heli", t, np.array([0.0, 0.0, -1.0]), Q0, t))
        st, m = forward_step(st, est, ExtNavConfig())
        out += m
        if t >= 0.05:
            st = replace(st, origin_confirmed=True)
    assert sum(isinstance(m, GlobalOrigin) for m in out) == 1


def test_the_link_encodes_them_as_ardupilot_decodes_them():
    link = VehicleLink("udpin:127.0.0.1:0")
    sent = []
    link._send = sent.append
    try:
        cov = pose_covariance(0.01, 0.02)
        link.send_extnav((GlobalOrigin(-35.363261, 149.16523, 584.0),
                          VisionPose(1_230_000, (1.0, 2.0, -3.0), (0.1, -0.2, 0.3), cov, 7)))
    finally:
        link.close()
    sender = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    origin, vpe = (sender.decode(bytearray(m.pack(sender))) for m in sent)
    assert (origin.target_system, origin.latitude, origin.longitude, origin.altitude) == (1, -353632610, 1491652300, 584000)
    assert vpe.usec == 1_230_000 and (vpe.x, vpe.y, vpe.z) == (1.0, 2.0, -3.0) and vpe.reset_counter == 7
    assert (vpe.roll, vpe.pitch, vpe.yaw) == pytest.approx((0.1, -0.2, 0.3))
    assert tuple(vpe.covariance) == pytest.approx(cov)


def test_a_flown_approach_with_mocap_noise_is_never_a_jump():
    """3 m/s along the glide line, braking at 1 g, 2 mm of noise: no reset."""
    rng = np.random.default_rng(0)

    def pos(t):
        x = 3.0 * t - 0.5 * 9.8 * max(0.0, t - 1.5) ** 2
        return np.array([x, 0.0, -2.0 + 1.5 * t]) + rng.normal(0.0, 0.002, 3)
    st, _ = _flight([k * 0.01 for k in range(200)], pos=pos)
    assert st.resets == 0 and st.sent > 50
