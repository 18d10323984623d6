"""The fault-spec grammar: ``KIND@START[:DURATION]``, e.g. ``mocap_dropout@12.5s:0.5s``.

Both sides parse it: the SITL applies faults (sitl/app/faults.py schedules them), and the
ground station checks an ``--inject`` before it hands it to the SITL it starts.

Kinds (docs/reliability.md):
  mocap_dropout   no mocap frame at all for DURATION
  mocap_freeze    mocap repeats its last frame (same timestamp) for DURATION
  mocap_jump      one helicopter frame 1.5 m off at START (an outlier)
  pad_hidden      the pad is not published for DURATION (default: the whole flight)
  link_loss       MAVLink both ways is lost for DURATION (lockstep pacing still counts answers)
  battery_low     the battery drops to 10 % remaining at START
  gust            a 5.5 N eastward gust (0.43 g) on the vehicle for DURATION
  stream_refused  the vehicle never sends RPM for DURATION (default: the whole flight), though it
                  ACKs requests for it, as ArduPilot does with no RPM sensor configured
"""
from __future__ import annotations

import re
from dataclasses import dataclass

KINDS = ("mocap_dropout", "mocap_freeze", "mocap_jump", "pad_hidden", "link_loss", "battery_low", "gust",
         "stream_refused")
_SPEC = re.compile(r"^(?P<kind>[a-z_]+)@(?P<start>\d+(?:\.\d+)?)s?(?::(?P<dur>\d+(?:\.\d+)?)s?)?$")


@dataclass(frozen=True, slots=True)
class Fault:
    kind: str
    start_s: float
    duration_s: float

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.start_s + self.duration_s


def parse_fault(spec: str) -> Fault:
    m = _SPEC.match(spec.strip())
    if not m:
        raise ValueError(f"{spec!r} is not KIND@START[:DURATION], e.g. mocap_dropout@12.5s:0.5s")
    kind = m["kind"]
    if kind not in KINDS:
        raise ValueError(f"unknown fault kind {kind!r} (one of {', '.join(KINDS)})")
    default = {"mocap_jump": 0.011, "battery_low": 0.001, "pad_hidden": 1e9, "stream_refused": 1e9}.get(kind, 1.0)
    dur = float(m["dur"]) if m["dur"] else default
    return Fault(kind, float(m["start"]), dur)
