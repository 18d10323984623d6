"""The ground station's one clock. Nothing else in gcs/ reads the wall clock or sleeps
(the signing timestamp, which MAVLink defines as UTC time, comes from here too).

* ``WallClock``: seconds since start, monotonic (real links, real-time SITL).
* ``SimClock``: lockstep simulation time, advanced by the SITL's frame markers (each FRAME
  on the lockstep channel sets it to the frame's time, ``gcs.app.pacer.Lockstep``), so a
  lockstep flight is a pure function of its seed however fast the machine is.
"""
from __future__ import annotations

import time


class WallClock:
    def __init__(self):
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def observe(self, t_s: float) -> None:
        pass

    @staticmethod
    def wall() -> float:
        return time.monotonic()


class SimClock:
    def __init__(self):
        self._t = 0.0

    def now(self) -> float:
        return self._t

    def observe(self, t_s: float) -> None:
        t_s = round(t_s * 1e6) / 1e6   # whole microseconds: ms and us stamps of one instant agree
        if t_s > self._t:
            self._t = t_s

    @staticmethod
    def wall() -> float:
        return time.monotonic()


def unix_time_s() -> float:
    """UTC seconds since 1970: log names, the tlog epoch, MAVLink signing timestamps."""
    return time.time()


def local_stamp() -> str:
    """A local date-time for log directory names, e.g. 20261213-093000."""
    return time.strftime("%Y%m%d-%H%M%S")


def monotonic_s() -> float:
    return time.monotonic()


def sleep_s(seconds: float) -> None:
    if seconds > 0:
        time.sleep(seconds)
