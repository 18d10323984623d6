"""When the ground station ticks: one pacer per way of keeping time.

* ``FreeRunning`` (wall clock: real links, a real-time SITL): a tick on each new helicopter
  pose, or every 20 ms when none comes. Its deadline: a tick more than ``PERIOD_S`` +
  ``DEADLINE_TOL_S`` after the one before is *late* (``Tick.late``), a missed deadline, which
  the runner counts and logs (``gcs.app.runner``). A late tick is still one tick, for now:
  ``poll`` has read everything that queued up meanwhile (the estimator folds every pose in), so
  the tick computes its setpoint from the newest pose, at the current time, and no tick is
  made up for the periods missed.
* ``Lockstep`` (the embedded SITL with ``--lockstep``): a tick once per SITL frame, announced
  by a FRAME datagram on the lockstep channel (``contract.lockstep``), answered after the
  tick's MAVLink output.

A pacer never waits: ``waits_on()`` tells the runner's loop what to wait for and for how long,
and ``poll()``, called after each wait, reads what is there (through the runner's ``read``,
which never blocks) and says whether a tick is due. ``ticked()`` is called after the tick.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from contract.lockstep import STRAGGLER_WAIT_S, Answer, Frame, Stragglers


DEADLINE_TOL_S = 0.005       # FreeRunning: a tick this much later than its period has missed its deadline


@dataclass(frozen=True, slots=True)
class Tick:
    t_s: float          # ground-station time of the tick
    dt_s: float         # since the previous tick, clamped to [1 ms, 50 ms]
    gap_s: float | None = None   # since the previous tick, unclamped (None for the first)
    late: bool = False  # later than the pacer's deadline after the previous tick (FreeRunning only)


def is_late(gap_s: float | None, period_s: float, tol_s: float = DEADLINE_TOL_S) -> bool:
    """A tick ``gap_s`` after the previous one has missed its deadline."""
    return gap_s is not None and gap_s > period_s + tol_s


def tick_dt(now_s: float, last_s: float | None) -> float:
    return 0.01 if last_s is None else min(0.05, max(1e-3, now_s - last_s))


class FreeRunning:
    PERIOD_S = 0.02       # without poses, still 50 Hz: the period the deadline is measured against
    WAIT_S = 0.01
    DEADLINE_S = PERIOD_S + DEADLINE_TOL_S

    def __init__(self, clock, link, fds: list[int], read: Callable[[float], bool]):
        self.clock = clock
        self.link = link
        self._fds = fds
        self._read = read
        self._last_s: float | None = None

    def waits_on(self) -> tuple[list[int], float]:
        """Wait for a pose, at most ``WAIT_S`` and never past the period's end (a wait of a
        whole ``WAIT_S`` begun just before it would make the period's own tick late)."""
        if self._last_s is None:
            return self._fds, self.WAIT_S
        return self._fds, min(self.WAIT_S, max(0.0, self._last_s + self.PERIOD_S - self.clock.now()))

    def poll(self) -> Tick | None:
        now = self.clock.now()
        heli_new = self._read(now)
        self.link.service(now)            # heartbeat and retries go out between ticks too
        if heli_new or self._last_s is None or now - self._last_s >= self.PERIOD_S:
            gap = None if self._last_s is None else now - self._last_s
            tick = Tick(now, tick_dt(now, self._last_s), gap, is_late(gap, self.PERIOD_S))
            self._last_s = now
            return tick
        return None

    def ticked(self, tick: Tick) -> None:
        pass

    def stats(self) -> dict | None:
        return None


class Lockstep:
    """One tick per SITL frame (docs/architecture.md, "Lockstep protocol"). On a FRAME: set the
    SimClock to the frame's time, read mocap and link until everything the FRAME counts has
    arrived (at most ``STRAGGLER_WAIT_S`` of wall time, then written off), tick, and after the
    tick's MAVLink output ANSWER with how many MAVLink messages we have sent. The start frame
    (t = 0) is answered without a tick. A repeated FRAME (our answer was lost) gets the same
    answer again, never a second tick. Between frames nothing is read and nothing is sent, so
    every message is stamped with, and acted on at, the frame it belongs to."""
    WAIT_S = 0.5

    def __init__(self, clock, link, port, data_fds: list[int], read: Callable[[float], bool],
                 received: Callable[[], tuple[int | None, int]]):
        self.clock = clock
        self.link = link
        self.port = port
        self._data_fds = data_fds
        self._read = read
        self._received = received
        self._frame: Frame | None = None       # the frame being collected or ticked
        self._collecting = False
        self._deadline = 0.0
        self._answer: Answer | None = None     # the last answer sent
        self._mocap, self._mavlink = Stragglers(), Stragglers()
        self._last_s: float | None = None
        self.straggler_timeouts = 0
        self.repeated_frames = 0
        self.skipped_frames = 0

    def waits_on(self) -> tuple[list[int], float]:
        if not self._collecting:
            return [self.port.fileno()], self.WAIT_S
        return self._data_fds, max(0.0, self._deadline - self.clock.wall())

    def poll(self) -> Tick | None:
        if not self._collecting:
            frame = self._next_frame()
            if frame is None:
                return None
            self._frame, self._collecting = frame, True
            self.clock.observe(frame.t_s)
            self._deadline = self.clock.wall() + STRAGGLER_WAIT_S
        now = self.clock.now()
        self._read(now)
        if not self._complete():
            return None
        self._collecting = False
        if self._frame.t_us == 0:
            # The start frame: the SITL's clock starts on our answer. Answer once we know the
            # vehicle (our link can only send to it then), after our first heartbeat.
            if self.link.vehicle_seen:
                self.link.service(now)
                self._send_answer()
            return None
        # simulated time: a lockstep tick is never late (the SITL waits for its answer)
        tick = Tick(now, tick_dt(now, self._last_s), None if self._last_s is None else now - self._last_s)
        self._last_s = now
        return tick

    def ticked(self, tick: Tick) -> None:
        self._send_answer()                    # the tick's last word

    def _send_answer(self) -> None:
        self._answer = Answer(self._frame.t_us, self.link.sysid, self.link.tx_count)
        self.port.answer(self._answer)

    def _next_frame(self) -> Frame | None:
        frames = self.port.poll()
        done = -1 if self._answer is None else self._answer.t_us
        new = [f for f in frames if f.t_us > done]
        if not new:
            if self._answer is not None and any(f.t_us == done for f in frames):
                self.repeated_frames += 1
                self.port.answer(self._answer)  # our answer was lost: the same answer again
            return None
        # More than one new frame only when the SITL has given up waiting and runs free: the
        # newest is the one that matters.
        self.skipped_frames += len(new) - 1
        return max(new, key=lambda f: f.t_us)

    def _complete(self) -> bool:
        """Everything the frame counts has arrived, or the wait is over (the rest is written off)."""
        got_mocap, got_link = self._received()
        f = self._frame
        miss_mocap = 0 if got_mocap is None else self._mocap.missing(f.mocap_sent, got_mocap)
        miss_link = self._mavlink.missing(f.mavlink_sent, got_link)
        if miss_mocap == 0 and miss_link == 0:
            return True
        if self.clock.wall() < self._deadline:
            return False
        self.straggler_timeouts += 1
        self._mocap.write_off(miss_mocap)
        self._mavlink.write_off(miss_link)
        return True

    def stats(self) -> dict:
        return {"frames": self.port.frames, "answers": self.port.answers, "repeated_frames": self.repeated_frames,
                "skipped_frames": self.skipped_frames, "straggler_timeouts": self.straggler_timeouts,
                "written_off": {"mocap": self._mocap.lost, "mavlink": self._mavlink.lost},
                "bad": self.port.bad, "foreign": self.port.foreign}
