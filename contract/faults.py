"""The fault-spec grammar: ``KIND@START[:DURATION]``, e.g. ``mocap_dropout@12.5s:0.5s``.

START is a simulation time, or a time after the vehicle's first lift-off, ``liftoff+4s``: the
ground phases (preflight, arming, the rotor run-up) take as long as the vehicle's parameters
say, so a fault meant for the hover or the approach is best placed from the lift-off, which
the SITL sees in its own physics.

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
  stream_refused  the vehicle never sends EXTENDED_SYS_STATE for DURATION (default: the whole
                  flight), though it ACKs requests for it (a firmware that lacks the message)
"""
from __future__ import annotations

import re
from dataclasses import dataclass

KINDS = ("mocap_dropout", "mocap_freeze", "mocap_jump", "pad_hidden", "link_loss", "battery_low", "gust",
         "stream_refused")
ANCHORS = ("liftoff",)
_SPEC = re.compile(r"^(?P<kind>[a-z_]+)@(?:(?P<anchor>[a-z]+)\+)?(?P<start>\d+(?:\.\d+)?)s?"
                   r"(?::(?P<dur>\d+(?:\.\d+)?)s?)?$")


@dataclass(frozen=True, slots=True)
class Fault:
    kind: str
    start_s: float            # simulation time, or after the anchor event
    duration_s: float
    anchor: str | None = None  # None: start_s is a simulation time

    def active(self, t_s: float, anchor_t_s: float | None = 0.0) -> bool:
        """At ``t_s``, with the anchor event at ``anchor_t_s`` (None: it has not happened)."""
        if anchor_t_s is None:
            return False
        start = self.start_s + (anchor_t_s if self.anchor else 0.0)
        return start <= t_s < start + self.duration_s


def parse_fault(spec: str) -> Fault:
    m = _SPEC.match(spec.strip())
    if not m:
        raise ValueError(f"{spec!r} is not KIND@[liftoff+]START[:DURATION], e.g. mocap_dropout@12.5s:0.5s "
                         f"or gust@liftoff+4s:1s")
    if m["anchor"] is not None and m["anchor"] not in ANCHORS:
        raise ValueError(f"unknown anchor {m['anchor']!r} in {spec!r} (one of {', '.join(ANCHORS)})")
    kind = m["kind"]
    if kind not in KINDS:
        raise ValueError(f"unknown fault kind {kind!r} (one of {', '.join(KINDS)})")
    default = {"mocap_jump": 0.011, "battery_low": 0.001, "pad_hidden": 1e9, "stream_refused": 1e9}.get(kind, 1.0)
    dur = float(m["dur"]) if m["dur"] else default
    return Fault(kind, float(m["start"]), dur, m["anchor"])
