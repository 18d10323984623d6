"""External navigation into the emulated autopilot: what ArduPilot's AP_VisualOdom (``VISO_TYPE``
1, MAVLink) and EKF3's external-nav input do with ``VISION_POSITION_ESTIMATE`` and
``SET_GPS_GLOBAL_ORIGIN``, kept as counts for the truth JSON. The emulator's attitude and
position come from JSBSim, not from an EKF: these samples are checked and counted, not fused
into the flight (docs/autopilot.md, the external-navigation rows).

ArduPilot (master, 2025):

* ``VISO_TYPE`` 0 (the default): ``AP::visualodom()`` is null and every vision message is ignored
  (``GCS_MAVLINK::handle_common_vision_position_estimate_data``).
* covariance: ``posErr = sqrt(c[0] + c[6] + c[11])`` unless ``c[0]`` is NaN (then "unknown", 0,
  floored at ``VISO_POS_M_NSE``); ``writeExtNavData`` drops a NaN position or posErr.
* ``writeExtNavData`` drops a sample less than ``extNavIntervalMin_ms`` (20 ms) after the last one
  it took, and any before the filter has initialised (here: before ``ekf_ready_s``).
* ``get_reset_timestamp_ms``: a changed reset counter is a position reset (from 0 at boot).
* ``AP_VisualOdom_Backend::healthy``: unhealthy after ``AP_VISUALODOM_TIMEOUT_MS`` (300 ms) without a sample.
* the first sample fused: "EKF3 IMU0 is using external nav data" and "EKF3 IMU0 initial pos NED =
  N,E,D (m)" (``NavEKF3_core::setAidingMode``, once per core; one core here).
* ``SET_GPS_GLOBAL_ORIGIN`` (``handle_set_gps_global_origin``, ``set_ekf_origin``): a bad latitude or
  longitude, an altitude beyond +-``LOCATION_ALT_MAX_M`` or a zero location is dropped; the first
  valid one sets the origin ("EKF3 IMU0 origin set", ``NavEKF3_core::setOrigin``, and
  GPS_GLOBAL_ORIGIN sent back); later ones are ignored.

**(emulator)** stricter than ArduPilot, so that a ground station's bug shows: a timestamp not
after the last one is rejected and counted (ArduPilot's jitter correction would absorb it), and
so is a message with a NaN angle (ArduPilot would take its position and skip the yaw).
"""
from __future__ import annotations

import math

EXTNAV_MIN_INTERVAL_US = 20_000     # NavEKF3 extNavIntervalMin_ms
VISUALODOM_TIMEOUT_US = 300_000     # AP_VISUALODOM_TIMEOUT_MS
LOCATION_ALT_MAX_M = 83000          # AP_Common/Location.h


class ExtNav:
    """Counts of what came in and what an ArduPilot EKF3 would have fused."""

    def __init__(self):
        self.received = 0
        self.fused = 0
        self.ignored = 0            # VISO_TYPE 0
        self.before_ekf = 0         # dropped: the filter not yet initialised
        self.too_fast = 0           # dropped: less than 20 ms after the last fused
        self.late = 0               # fused, but more than 300 ms after the last (the source was unhealthy)
        self.rejected_time = 0      # (emulator) usec not after the last one's
        self.rejected_invalid = 0   # a NaN position, angle or covariance
        self.resets = 0             # reset counter changes
        self.origin_set = False
        self.origin_messages = 0
        self.origin_refused = 0
        self.origin: tuple[int, int, int] | None = None
        self.max_latency_ms = 0.0   # the vehicle's time minus the sample's, in the SITL's one clock
        self._last_usec: int | None = None
        self._last_fused_usec: int | None = None
        self._first_fused_usec: int | None = None
        self._reset_counter = 0     # AP_VisualOdom_Backend::_last_reset_counter

    def position_estimate(self, msg, t_s: float, viso_type: int, ekf_ready: bool) -> list[str]:
        """One VISION_POSITION_ESTIMATE; returns the STATUSTEXTs it causes."""
        self.received += 1
        if viso_type == 0:
            self.ignored += 1
            return []
        pos = (msg.x, msg.y, msg.z)
        cov = msg.covariance
        pos_err = 0.0 if math.isnan(cov[0]) else cov[0] + cov[6] + cov[11]
        if not all(math.isfinite(v) for v in (*pos, msg.roll, msg.pitch, msg.yaw)) or not pos_err >= 0.0:
            self.rejected_invalid += 1
            return []
        usec = int(msg.usec)
        if self._last_usec is not None and usec <= self._last_usec:
            self.rejected_time += 1
            return []
        self._last_usec = usec
        if msg.reset_counter != self._reset_counter:
            self._reset_counter = msg.reset_counter
            self.resets += 1
        if not ekf_ready:
            self.before_ekf += 1
            return []
        if self._last_fused_usec is not None and usec - self._last_fused_usec < EXTNAV_MIN_INTERVAL_US:
            self.too_fast += 1
            return []
        if self._last_fused_usec is not None and usec - self._last_fused_usec > VISUALODOM_TIMEOUT_US:
            self.late += 1
        self.max_latency_ms = max(self.max_latency_ms, t_s * 1e3 - usec * 1e-3)
        first = self._first_fused_usec is None
        if first:
            self._first_fused_usec = usec
        self._last_fused_usec = usec
        self.fused += 1
        if not first:
            return []
        return ["EKF3 IMU0 is using external nav data",
                f"EKF3 IMU0 initial pos NED = {pos[0]:3.1f},{pos[1]:3.1f},{pos[2]:3.1f} (m)"]

    def set_origin(self, msg) -> bool:
        """One SET_GPS_GLOBAL_ORIGIN; True when it set the origin (the caller then says so and
        sends GPS_GLOBAL_ORIGIN)."""
        self.origin_messages += 1
        lat, lon, alt_mm = int(msg.latitude), int(msg.longitude), int(msg.altitude)
        if (abs(lat) > 900_000_000 or abs(lon) > 1_800_000_000 or abs(alt_mm) > LOCATION_ALT_MAX_M * 1000
                or (lat == 0 and lon == 0 and alt_mm == 0)):
            self.origin_refused += 1
            return False
        if self.origin_set:
            return False
        self.origin_set, self.origin = True, (lat, lon, alt_mm)
        return True

    def report(self) -> dict:
        """The truth JSON's ``extnav``: counts, and the rate fused (first to last sample's usec)."""
        span_us = (None if self._first_fused_usec is None or self._last_fused_usec == self._first_fused_usec
                   else self._last_fused_usec - self._first_fused_usec)
        return {
            "received": self.received, "fused": self.fused,
            "fused_rate_hz": None if span_us is None else round((self.fused - 1) / (span_us * 1e-6), 2),
            "rejected": self.rejected_time + self.rejected_invalid,
            "rejected_time": self.rejected_time, "rejected_invalid": self.rejected_invalid,
            "too_fast": self.too_fast, "late": self.late, "before_ekf": self.before_ekf, "ignored": self.ignored,
            "resets": self.resets, "max_latency_ms": round(self.max_latency_ms, 3),
            "origin_set": self.origin_set, "origin_messages": self.origin_messages,
            "origin_refused": self.origin_refused,
            "origin": None if self.origin is None else list(self.origin),
        }
