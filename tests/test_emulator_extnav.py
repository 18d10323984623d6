"""The emulated autopilot's external navigation (issue 13): VISION_POSITION_ESTIMATE checked and
counted as ArduPilot's AP_VisualOdom and EKF3 would take them, SET_GPS_GLOBAL_ORIGIN once, the
EKF's texts (docs/autopilot.md)."""
from __future__ import annotations

import math

from emulator_helpers import MAV, autopilot, wire
from gcs.estimation.extnav import pose_covariance
from sitl.autopilot.emulator import EKF_READY_S

COV = list(pose_covariance(0.01, math.radians(1.0)))
T0 = EKF_READY_S + 1.0                      # the EKF is up


def vpe(usec, x=1.0, y=0.0, z=-1.0, angles=(0.0, 0.0, 0.0), cov=COV, reset=0):
    return wire(MAV.vision_position_estimate_encode(int(usec), x, y, z, *angles, cov, reset))


def origin(lat=-353632610, lon=1491652300, alt_mm=584000, target=1):
    return wire(MAV.set_gps_global_origin_encode(target, lat, lon, alt_mm))


def feed(ap, usecs, **kw):
    for u in usecs:
        ap.handle(vpe(u, **kw), u * 1e-6 + 0.005)     # 5 ms of latency
    return ap.extnav.report()


def texts(ap):
    """The EKF's STATUSTEXTs sent since (the mode change's "Mode GUIDED_NOGPS" left out)."""
    return [m.text for m in ap.telemetry(T0 + 10, None, 0.0, None, False)
            if m.get_type() == "STATUSTEXT" and m.text.startswith("EKF3")]


def test_a_steady_30_hz_stream_is_all_fused_and_the_ekf_says_so():
    ap = autopilot()
    usecs = [round(T0 * 1e6) + k * 33_333 for k in range(91)]           # 3 s at 30 Hz
    r = feed(ap, usecs)
    assert (r["received"], r["fused"], r["rejected"], r["too_fast"], r["late"]) == (91, 91, 0, 0, 0)
    assert r["fused_rate_hz"] == 30.0
    assert r["max_latency_ms"] == 5.0
    t = texts(ap)
    assert t == ["EKF3 IMU0 is using external nav data", "EKF3 IMU0 initial pos NED = 1.0,0.0,-1.0 (m)"]


def test_faster_than_50_hz_is_dropped_as_ekf3_does():
    """writeExtNavData: a sample less than 20 ms after the last one taken is dropped."""
    r = feed(autopilot(), [round(T0 * 1e6) + k * 10_000 for k in range(100)])     # 100 Hz
    assert r["fused"] == 50 and r["too_fast"] == 50 and r["rejected"] == 0


def test_too_slow_is_counted_late():
    """A gap over 300 ms (AP_VISUALODOM_TIMEOUT_MS: the source reads unhealthy) is counted."""
    r = feed(autopilot(), [round(T0 * 1e6) + k * 400_000 for k in range(5)])
    assert r["fused"] == 5 and r["late"] == 4


def test_a_timestamp_not_after_the_last_is_rejected():
    base = round(T0 * 1e6)
    r = feed(autopilot(), [base, base + 40_000, base + 40_000, base + 20_000, base + 80_000])
    assert r["fused"] == 3 and r["rejected_time"] == 2 and r["rejected"] == 2


def test_nan_fields_are_rejected_but_a_nan_covariance_means_unknown():
    ap = autopilot()
    base = round(T0 * 1e6)
    ap.handle(vpe(base, x=float("nan")), T0)
    ap.handle(vpe(base + 40_000, angles=(0.0, float("nan"), 0.0)), T0)
    ap.handle(vpe(base + 80_000, cov=[-1.0] + COV[1:]), T0)                   # negative variance: posErr NaN
    ap.handle(vpe(base + 120_000, cov=[float("nan")] + COV[1:]), T0)          # unknown: VISO_POS_M_NSE
    r = ap.extnav.report()
    assert r["rejected_invalid"] == 3 and r["fused"] == 1


def test_reset_counter_changes_are_counted():
    base = round(T0 * 1e6)
    ap = autopilot()
    for k, c in enumerate([0, 0, 1, 1, 2, 2, 2]):
        ap.handle(vpe(base + k * 40_000, reset=c), T0)
    assert ap.extnav.report()["resets"] == 2


def test_before_the_ekf_is_up_nothing_is_fused_and_viso_type_0_ignores_all():
    r = feed(autopilot(), [k * 40_000 for k in range(10)])                   # t < ekf_ready_s
    assert r["fused"] == 0 and r["before_ekf"] == 10
    r = feed(autopilot(params={"VISO_TYPE": 0}), [round(T0 * 1e6) + k * 40_000 for k in range(10)])
    assert r["fused"] == 0 and r["ignored"] == 10


def test_the_origin_is_set_once_and_answered():
    ap = autopilot()
    ap.handle(origin(lat=0, lon=0, alt_mm=0), T0)               # Location::is_zero: refused
    ap.handle(origin(lat=950_000_000), T0)                      # check_latlng
    ap.handle(origin(), T0)
    ap.handle(origin(lat=-353000000), T0)                       # already set: ignored
    ap.handle(origin(target=7), T0)                             # not for us: never seen
    r = ap.extnav.report()
    assert r["origin_set"] and r["origin_messages"] == 4 and r["origin_refused"] == 2
    assert r["origin"] == [-353632610, 1491652300, 584000]
    out = ap.telemetry(T0, None, 0.0, None, False)
    assert [m.text for m in out if m.get_type() == "STATUSTEXT" and m.text.startswith("EKF3")] == ["EKF3 IMU0 origin set"]
    (echo,) = [m for m in out if m.get_type() == "GPS_GLOBAL_ORIGIN"]
    assert (echo.latitude, echo.longitude, echo.altitude) == (-353632610, 1491652300, 584000)
