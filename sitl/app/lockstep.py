"""The SITL's side of lockstep: the frame marker, the wait for the ground station's answer,
and handing what arrives to the autopilot (docs/architecture.md, "Lockstep protocol")."""
from __future__ import annotations

import sys
import time

from sitl.autopilot.emulator import Autopilot
from sitl.io.link import MocapPublisher, VehicleLink

LOCKSTEP_WAIT_S = 10.0     # wall time the vehicle waits for an answer before running on


def handle_all(link: VehicleLink, ap: Autopilot, msgs, t: float, last_answer_ms: int,
                expect_ms: int | None = None) -> tuple[bool, int]:
    """Hand messages to the autopilot (unless the link is down) and spot the lockstep answer:
    a SET_ATTITUDE_TARGET or SYSTEM_TIME from the owning ground station stamped with this
    frame's time (``expect_ms``; any newer stamp when None). Old, duplicated or forged-old
    frames never count. Pacing is simulation machinery, so it survives an emulated link loss."""
    answered = False
    for m in msgs:
        kind = m.get_type()
        if (kind in ("SET_ATTITUDE_TARGET", "SYSTEM_TIME") and ap.gcs_sysid is not None
                and m.get_srcSystem() == ap.gcs_sysid and m.time_boot_ms > last_answer_ms
                and (expect_ms is None or m.time_boot_ms == expect_ms)):
            last_answer_ms = int(m.time_boot_ms)
            answered = True
        if not link.down:
            try:
                ap.handle(m, t)
            except Exception as e:  # a message we cannot act on must never stop the vehicle
                ap.handler_errors += 1
                if ap.handler_errors <= 5:
                    print(f"sitl: dropped {kind}: {type(e).__name__}: {e}", file=sys.stderr)
    return answered, last_answer_ms


def marker(link: VehicleLink, mocap_pub: MocapPublisher, t: float):
    """The frame marker: SYSTEM_TIME, time_boot_ms = the frame's time, and in time_unix_usec
    how many MAVLink messages (low 32 bits) and mocap datagrams (high 32 bits) were sent before
    it. Loopback datagrams sent from different CPUs can overtake each other; with the counts
    the ground station waits for the stragglers before it ticks."""
    counts = (mocap_pub.sent & 0xFFFFFFFF) << 32 | (link.sent & 0xFFFFFFFF)
    return link.mav.system_time_encode(counts, int(round(t * 1000)))


def lockstep_wait(link: VehicleLink, ap: Autopilot, t: float, last_answer_ms: int, log,
                   mocap_pub: MocapPublisher) -> tuple[bool, int]:
    """Block until the ground station's answer to this frame's marker arrives; everything that
    arrives meanwhile is handled as usual. The marker is repeated every 0.5 s in case it or the
    answer was lost on a flooded link (the ground station repeats its answer for a repeated
    marker and never ticks twice on one). Returns (answered, last_answer_ms)."""
    start = time.monotonic()
    next_resend = start + 0.5
    while True:
        now = time.monotonic()
        if now - start >= LOCKSTEP_WAIT_S:
            log("lockstep: no answer from the ground station for 10 s, running free in real time")
            return False, last_answer_ms
        answered, last_answer_ms = handle_all(link, ap, link.poll(max(0.01, min(next_resend - now, 0.5))), t,
                                               last_answer_ms, expect_ms=int(round(t * 1000)))
        if answered:
            return True, last_answer_ms
        if time.monotonic() >= next_resend:
            next_resend += 0.5
            link.send(marker(link, mocap_pub, t), machinery=True)
