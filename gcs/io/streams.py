"""The telemetry streams the ground station asks the vehicle for, and the check that they arrive.

ArduPilot Copter sends nothing but HEARTBEAT (and STATUSTEXT, COMMAND_ACK, PARAM_VALUE) until a
ground station asks: its ``MAVn_*`` stream rates default to 0. So at connect the ground station
requests each stream below with ``MAV_CMD_SET_MESSAGE_INTERVAL`` (``VehicleLink.request_streams``),
and PREFLIGHT refuses to go on until each checked one arrives at ``MIN_RATE_FRACTION`` of its
rate over the last ``WINDOW_S`` (``StreamMonitor.missing``), re-requesting the ones that do not.
Pure: times are passed in.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

WINDOW_S = 1.0
MIN_RATE_FRACTION = 0.7


@dataclass(frozen=True, slots=True)
class Stream:
    name: str              # MAVLink message name
    rate_hz: float
    why: str
    checked: bool = True   # PREFLIGHT waits for it (False: wanted for the flight log only)


# The one list of what the ground station requests, and why (what consumes it).
STREAMS = (
    # any vehicle message keeps the link fresh (link_stale_s = 0.3 s: an approach aborts on a
    # stale link), and only a steady stream does it between 1 Hz heartbeats: 25 Hz gives ~8
    # messages per 0.3 s
    Stream("ATTITUDE", 25.0, "link freshness (link_stale_s)"),
    # battery voltage: battery_low (mission limits.battery_reserve_v)
    Stream("SYS_STATUS", 2.0, "battery"),
    # landed state ON_GROUND / IN_AIR: the landing and disarm phases
    Stream("EXTENDED_SYS_STATE", 2.0, "landed state"),
    # head speed, when the vehicle has an RPM sensor (ArduPilot sends RPM only with RPM1_TYPE set):
    # confirms the run-up (>= 97 % of governed rpm) before take-off; without one, the autopilot's
    # own run-up estimate alone decides (gcs.mission.sequencer, SPOOL_UP)
    Stream("RPM", 5.0, "rotor speed confirmation", checked=False),
    # the attitude the vehicle flew to, folded into the vehicle status: flight log only
    Stream("ATTITUDE_TARGET", 10.0, "flight log", checked=False),
    # the vehicle's accelerometer (the bond's jolt, impacts): flight log only
    Stream("SCALED_IMU", 10.0, "flight log", checked=False),
)


class RateWindow:
    """How often something arrived over the last ``window_s`` (receive times, ground-station clock).
    The stream check and the preflight's mocap-rate check both use it."""

    def __init__(self, window_s: float = WINDOW_S):
        self.window_s = window_s
        self._t: deque = deque()

    def received(self, t_s: float) -> None:
        self._t.append(t_s)
        while self._t and t_s - self._t[0] > self.window_s:
            self._t.popleft()

    def rate_hz(self, now_s: float) -> float:
        """Arrivals in the window ending at ``now_s`` (asked with a clock that never goes back:
        what has left the window is forgotten)."""
        t = self._t
        while t and now_s - t[0] > self.window_s:
            t.popleft()
        return len(t) / self.window_s


class StreamMonitor:
    """Receive rate per message kind over the last ``WINDOW_S``."""

    def __init__(self, streams: tuple[Stream, ...] = STREAMS):
        self.streams = streams
        self._rx: dict[str, RateWindow] = {s.name: RateWindow() for s in streams}

    def received(self, kind: str, t_s: float) -> None:
        w = self._rx.get(kind)
        if w is not None:
            w.received(t_s)

    def rate_hz(self, name: str, now_s: float) -> float:
        return self._rx[name].rate_hz(now_s)

    def low(self, now_s: float, checked_only: bool = False) -> tuple[Stream, ...]:
        """Streams below ``MIN_RATE_FRACTION`` of their rate now."""
        return tuple(s for s in self.streams if (s.checked or not checked_only)
                     and self.rate_hz(s.name, now_s) < MIN_RATE_FRACTION * s.rate_hz)

    def missing(self, now_s: float) -> tuple[str, ...]:
        """The checked streams that are short, e.g. ``("RPM 0.0 Hz of 5 Hz",)``; empty when all arrive."""
        return tuple(f"{s.name} {self.rate_hz(s.name, now_s):.1f} Hz of {s.rate_hz:g} Hz"
                     for s in self.low(now_s, checked_only=True))
