"""The helicopter's pose forwarded to the autopilot's own estimator (ArduPilot EKF3 external
navigation): which estimate goes out, when, and what the message says. Pure: the estimate in,
the state and the messages to send out; ``gcs.io.link.VehicleLink.send_extnav`` encodes them.

What ArduPilot does with them (master, 2025; docs/autopilot.md has the emulated rows):

* ``VISION_POSITION_ESTIMATE`` (``GCS_MAVLINK::handle_vision_position_estimate`` ->
  ``handle_common_vision_position_estimate_data``, ``libraries/GCS_MAVLink/GCS_Common.cpp``):
  ``usec`` is any offboard clock in microseconds, mapped to the autopilot's own milliseconds by
  ``correct_offboard_timestamp_usec_to_ms`` (``libraries/AP_RTC/JitterCorrection.cpp``): no time
  sync is needed, only a clock that never goes back. x, y, z are the vision frame, NED with
  ``VISO_ORIENT`` 0; roll, pitch, yaw the body's (FRD) Euler angles in it, radians. The
  covariance is the upper-right triangle of the 6x6 pose covariance (x, y, z, roll, pitch, yaw)
  row by row, 21 floats; ArduPilot reads only the diagonal, ``posErr = sqrt(c[0] + c[6] +
  c[11])``, ``angErr = sqrt(c[15] + c[18] + c[20])``, NaN in ``c[0]`` meaning "unknown", and
  floors them at ``VISO_POS_M_NSE`` and ``VISO_YAW_M_NSE`` (``AP_VisualOdom_MAV::
  handle_pose_estimate``). A changed ``reset_counter`` stamps a reset time
  (``AP_VisualOdom_Backend::get_reset_timestamp_ms``) and EKF3 then resets its position to the
  new one instead of fighting the jump (``NavEKF3_core::writeExtNavData``, ``posReset``).
* EKF3 drops a sample less than ``extNavIntervalMin_ms`` (20 ms) after the last one
  (``writeExtNavData``): 50 Hz is the most it fuses; faster is wasted link.
* ``SET_GPS_GLOBAL_ORIGIN`` sets the EKF origin once (``GCS_MAVLINK::set_ekf_origin``: ignored
  once one is set), the only origin a vehicle without GPS gets; sent again every
  ``ORIGIN_RESEND_S`` until the vehicle reports its origin (``origin_confirmed``).

Decimation: from the mocap's 100 Hz to ``rate_hz`` on the poses' capture times, with a schedule
(so 30 Hz from 100 Hz alternates 30 and 40 ms) and never two closer than 20 ms. The reset counter
counts the estimate's restarts and jumps: a capture gap of ``RESTART_GAP_S`` or more (a mocap
outage, or a jump the estimator refused until the gap grew that long) restarts the estimator; and
a pose farther than ``JUMP_M`` (plus what ``JUMP_ACCEL_M_S2`` could add over the interval) from
where the last one's velocity predicts is a jump the estimator took (the mocap re-aligned, a
marker swap it could not tell from fast motion). Either way the autopilot must take the new
position as a reset, not as an innovation of a metre.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

from gcs.estimation.estimator import RESTART_GAP_S, Estimate

MIN_INTERVAL_S = 0.020      # EKF3 extNavIntervalMin_ms (AP_NavEKF3.h): closer samples are dropped
# SET_GPS_GLOBAL_ORIGIN again this often until the vehicle reports GPS_GLOBAL_ORIGIN: ArduPilot
# refuses one its AHRS cannot take yet, and a radio can lose it. ArduPilot answers only the one
# that sets its origin (GCS_MAVLINK::set_ekf_origin sends MSG_ORIGIN then; a later one is ignored
# unanswered), so if that answer is lost the resends go on, ignored, at 1 Hz (21 B/s).
ORIGIN_RESEND_S = 1.0
MAX_RATE_HZ = 1.0 / MIN_INTERVAL_S
# A forwarded pose this far from the last one's prediction is a jump: ten times the worst position
# error a flown manoeuvre leaves between two poses (3 m/s, filtered velocity, 40 ms apart: a few cm)
JUMP_M = 0.2
JUMP_ACCEL_M_S2 = 20.0      # 2 g, more than the helicopter can do: its share over the interval is not a jump
_EPS_S = 1e-6               # a microsecond: capture times arrive on the wire in whole microseconds
# ArduPilot SITL's default location (Tools/autotest/locations.txt, CMAC): an origin the EKF accepts;
# a lab sets its own (extnav.origin_* in the mission)
DEFAULT_ORIGIN = (-35.363261, 149.165230, 584.0)


@dataclass(frozen=True, slots=True)
class ExtNavConfig:
    """The mission's ``extnav`` section, in SI."""
    enabled: bool = True
    rate_hz: float = 30.0
    position_sigma_m: float = 0.01
    attitude_sigma_rad: float = math.radians(1.0)
    origin_lat_deg: float = DEFAULT_ORIGIN[0]
    origin_lon_deg: float = DEFAULT_ORIGIN[1]
    origin_alt_m: float = DEFAULT_ORIGIN[2]


@dataclass(frozen=True, slots=True)
class VisionPose:
    """One VISION_POSITION_ESTIMATE: ``usec`` the capture time (mocap clock, microseconds),
    position NED (m), (roll, pitch, yaw) of FRD in NED (rad, ZYX), the 21-float covariance
    (``pose_covariance``), the reset counter (0..255)."""
    usec: int
    pos_ned_m: tuple[float, float, float]
    euler_rad: tuple[float, float, float]
    covariance: tuple[float, ...]
    reset_counter: int


@dataclass(frozen=True, slots=True)
class GlobalOrigin:
    """One SET_GPS_GLOBAL_ORIGIN: latitude and longitude (deg), altitude (m, AMSL)."""
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True, slots=True)
class ForwardState:
    last_t_s: float | None = None     # capture time of the last pose forwarded
    last_pos_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)   # its position and velocity (the jump test)
    last_vel_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    next_due_s: float | None = None   # the schedule: the next pose forwarded is the first at or after this
    reset_counter: int = 0
    sent: int = 0
    resets: int = 0
    origin_sent: bool = False
    origin_sent_s: float | None = None   # capture time of the pose the origin last went with
    origin_confirmed: bool = False       # the vehicle reported its EKF origin (GPS_GLOBAL_ORIGIN)


@functools.lru_cache(maxsize=8)
def pose_covariance(position_sigma_m: float, attitude_sigma_rad: float) -> tuple[float, ...]:
    """The 6x6 pose covariance of independent errors, diag(sp^2, sp^2, sp^2, sa^2, sa^2, sa^2)
    over (x, y, z, roll, pitch, yaw), as MAVLink carries it: the upper-right triangle row by row
    (row 0 is c[0..5], row 1 c[6..10], ...), so the diagonal is c[0], c[6], c[11], c[15], c[18], c[20]."""
    var = (position_sigma_m ** 2,) * 3 + (attitude_sigma_rad ** 2,) * 3
    return tuple(var[i] if i == j else 0.0 for i in range(6) for j in range(i, 6))


def forward_step(st: ForwardState, est: Estimate | None, cfg: ExtNavConfig
                 ) -> tuple[ForwardState, tuple[GlobalOrigin | VisionPose, ...]]:
    """The messages to send for the estimate now: nothing when forwarding is off, there is no new
    pose, or the schedule says not yet; else the pose (preceded, the first time, by the origin).
    Each pose forwarded is newer than the last by at least ``MIN_INTERVAL_S``, so its ``usec``
    increases strictly."""
    if not cfg.enabled or est is None:
        return st, ()
    t = est.t_s
    if st.last_t_s is not None and (t - st.last_t_s < MIN_INTERVAL_S - _EPS_S):
        return st, ()
    if st.next_due_s is not None and t < st.next_due_s - _EPS_S:
        return st, ()
    period = 1.0 / min(cfg.rate_hz, MAX_RATE_HZ)
    # on schedule, unless the pose is a period or more late (after a gap): then from it
    due = st.next_due_s + period if st.next_due_s is not None and t - st.next_due_s < period else t + period
    pos = tuple(float(v) for v in est.pos_ned_m)
    reset = st.last_t_s is not None and (t - st.last_t_s >= RESTART_GAP_S or _jumped(st, pos, t - st.last_t_s))
    counter = (st.reset_counter + 1) % 256 if reset else st.reset_counter
    pose = VisionPose(int(round(t * 1e6)), pos, tuple(float(a) for a in est.euler),
                      pose_covariance(cfg.position_sigma_m, cfg.attitude_sigma_rad), counter)
    out: tuple[GlobalOrigin | VisionPose, ...] = (pose,)
    origin_due = not st.origin_confirmed and (st.origin_sent_s is None or t - st.origin_sent_s >= ORIGIN_RESEND_S)
    if origin_due:
        out = (GlobalOrigin(cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m), pose)
    # after a reset the estimate's velocity is the jump's, not motion: predict the next from rest
    vel = (0.0, 0.0, 0.0) if reset else tuple(float(v) for v in est.vel_ned_m_s)
    return replace(st, last_t_s=t, last_pos_ned_m=pos, last_vel_ned_m_s=vel,
                   next_due_s=due, reset_counter=counter, sent=st.sent + 1,
                   resets=st.resets + int(reset), origin_sent=True,
                   origin_sent_s=t if origin_due else st.origin_sent_s), out



def _jumped(st: ForwardState, pos: tuple[float, float, float], dt_s: float) -> bool:
    """The pose is farther from the last one's constant-velocity prediction than motion explains."""
    miss = math.dist(pos, tuple(p + v * dt_s for p, v in zip(st.last_pos_ned_m, st.last_vel_ned_m_s)))
    return miss > JUMP_M + 0.5 * JUMP_ACCEL_M_S2 * dt_s * dt_s
