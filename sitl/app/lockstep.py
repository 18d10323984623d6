"""The SITL's side of lockstep (docs/architecture.md, "Lockstep protocol"): at the end of every
frame a FRAME on the lockstep channel, the wait for the ground station's ANSWER, then the
MAVLink messages that the answer counts, handed to the autopilot in the order they were sent.
The channel is simulation machinery: an emulated link loss stops MAVLink, not this."""
from __future__ import annotations

import sys
import time

from contract.lockstep import FRAME_RESEND_S, STRAGGLER_WAIT_S, Answer, Frame, Stragglers, t_us_from_s
from sitl.autopilot.emulator import Autopilot
from sitl.io.link import VehicleLink
from sitl.io.lockstep import LockstepClient

LOCKSTEP_WAIT_S = 10.0     # wall time a standalone vehicle waits for an answer before running on
START_WAIT_S = 60.0        # wall time the vehicle waits at t = 0 for a ground station


def handle_all(link: VehicleLink, ap: Autopilot, msgs, t: float) -> None:
    """Hand messages to the autopilot, unless the link is (emulated) down."""
    if link.down:
        return
    for m in msgs:
        try:
            ap.handle(m, t)
        except Exception as e:  # a message we cannot act on must never stop the vehicle
            ap.handler_errors += 1
            if ap.handler_errors <= 5:
                print(f"sitl: dropped {m.get_type()}: {type(e).__name__}: {e}", file=sys.stderr)


class Lockstep:
    def __init__(self, client: LockstepClient, link: VehicleLink, ap: Autopilot, mocap_pub, log,
                 peer_alive=None):
        """``peer_alive``: for a SITL started by its ground station (``--exit-with-parent``), says
        whether that process still exists; then the SITL waits for its answers as long as it
        does, however long the machine stalls it, and runs free only once it is gone. None
        (a standalone SITL): it runs free after ``LOCKSTEP_WAIT_S`` without an answer.
        ``mocap_pub``: the mocap's sender (``MocapPublisher`` or ``QtmServer``); its ``sent``
        is the FRAME's ``mocap_sent``: datagrams, or QTM data frames."""
        self.peer_alive = peer_alive
        self.client = client
        self.link = link
        self.ap = ap
        self.mocap_pub = mocap_pub
        self.log = log
        self.answered_t_us = -1           # the newest frame the ground station has answered
        self._stragglers = Stragglers()    # the ground station's MAVLink messages
        self.straggler_timeouts = 0
        self.frames_resent = 0

    def _frame(self, t_s: float) -> Frame:
        return Frame(t_us_from_s(t_s), self.link.sent, self.mocap_pub.sent, self.link.mav.srcSystem)

    def _ours(self, a: Answer) -> bool:
        return self.ap.gcs_sysid is None or a.gcs_sysid == self.ap.gcs_sysid

    def start(self, announce) -> bool:
        """Simulation time 0: ``announce()`` (the vehicle's heartbeat) and the frame-0 FRAME, every
        0.5 s of wall time until a ground station answers; False after ``START_WAIT_S``."""
        deadline = time.monotonic() + START_WAIT_S
        while time.monotonic() < deadline:
            announce()
            self.client.send(self._frame(0.0))
            answer = self._await_answer(0, time.monotonic() + FRAME_RESEND_S)
            if answer is not None:
                self._collect(answer, 0.0)
                return True
        return False

    def end_frame(self, t_s: float) -> bool:
        """FRAME for the frame that ends at ``t_s``, then block until its ANSWER (the FRAME is sent
        again every 0.5 s: it or the answer may be lost) and the messages it counts. False if
        no answer came within ``LOCKSTEP_WAIT_S``: the caller then runs free."""
        frame = self._frame(t_s)
        self.client.send(frame)
        start = time.monotonic()
        while self._waiting(start):
            answer = self._await_answer(frame.t_us, time.monotonic() + FRAME_RESEND_S)
            if answer is not None:
                self._collect(answer, t_s)
                return True
            self.frames_resent += 1
            self.client.send(frame)
        self.log("lockstep: the ground station is gone, running free in real time" if self.peer_alive is not None
                 else "lockstep: no answer from the ground station for 10 s, running free in real time")
        return False

    def _waiting(self, since_wall_s: float) -> bool:
        """Wait on for the answer? While the ground station lives (embedded), else ``LOCKSTEP_WAIT_S``."""
        if self.peer_alive is not None:
            return self.peer_alive()
        return time.monotonic() - since_wall_s < LOCKSTEP_WAIT_S

    def frame_free(self, t_s: float) -> bool:
        """Running free: the FRAME still goes out (the ground station ticks on it), nothing is
        waited for. True if an answer newer than any before has arrived: lockstep again."""
        self.client.send(self._frame(t_s))
        newer = [a.t_us for a in self.client.poll(0.0) if a.t_us > self.answered_t_us and self._ours(a)]
        if newer:
            self.answered_t_us = max(newer)
        return bool(newer)

    def _await_answer(self, t_us: int, until_wall_s: float) -> Answer | None:
        while (remaining := until_wall_s - time.monotonic()) > 0:
            for a in self.client.poll(remaining):
                if a.t_us == t_us and self._ours(a):
                    return a            # answers to older frames are duplicates: ignored
        return None

    def _collect(self, answer: Answer, t_s: float) -> None:
        """Read the link until it has every message the answer counts (at most STRAGGLER_WAIT_S,
        then the rest is written off), handing each to the autopilot at this frame's time."""
        self.answered_t_us = answer.t_us
        deadline = time.monotonic() + STRAGGLER_WAIT_S
        handle_all(self.link, self.ap, self.link.poll(0.0), t_s)
        while (missing := self._stragglers.missing(answer.mavlink_sent,
                                                   self.link.received_from.get(answer.gcs_sysid, 0))) > 0:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.straggler_timeouts += 1
                self._stragglers.write_off(missing)
                return
            handle_all(self.link, self.ap, self.link.poll(remaining), t_s)

    def stats(self) -> dict:
        return {"frames_sent": self.client.frames_sent, "frames_resent": self.frames_resent,
                "straggler_timeouts": self.straggler_timeouts, "written_off": self._stragglers.lost,
                "bad": self.client.bad, "foreign": self.client.foreign}
