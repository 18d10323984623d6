"""Command bookkeeping: every COMMAND_LONG the ground station sends, matched to its own
COMMAND_ACK, retried, and settled with a result. No I/O and no clock: the link
(``gcs.io.link``) hands in requests, ACKs and the time, and sends the copies this returns.

**Why per-id serialization.** COMMAND_ACK names only the command id (its ``progress`` and
``result_param2`` are 0 from ArduPilot), so two instances of one id in flight at once (an ARM
and a DISARM, both ``MAV_CMD_COMPONENT_ARM_DISARM``; a mode GUIDED_NOGPS and a LAND; interlock
high and low, both ``MAV_CMD_DO_AUX_FUNCTION``; two ``SET_MESSAGE_INTERVAL`` for different
messages) cannot be told apart by their ACKs. So per command id at most one instance is
*open* (sent, not settled); a newer request of the same id with other parameters waits in
that id's queue, in order, and replaces a queued one with the same ``supersede_key`` (the same
message for ``SET_MESSAGE_INTERVAL``/``REQUEST_MESSAGE``, the same aux function for
``DO_AUX_FUNCTION``, any queued one for the others: the latest wish wins). A request identical
to the open instance is not queued again (its retries already carry it).

**Why an instance drains before the next one goes.** A retry is a new copy of the same
COMMAND_LONG (``confirmation`` = try number, as MAVLink's command protocol says), and
ArduPilot never reads ``confirmation``: it executes every copy again and ACKs each one
(``GCS_MAVLINK::handle_command_long``, ``libraries/GCS_MAVLink/GCS_Common.cpp``:
``mavlink_msg_command_ack_send(chan, packet.command, result, 0, 0, msg.sysid, msg.compid)``).
An instance settled by the ACK of its first copy may still have ACKs of its later copies on
the way; were the next instance of the id sent at once, such a duplicate would settle it. So a
settled instance keeps its id's slot until every copy it sent has had its final ACK (each copy
gets exactly one; ``IN_PROGRESS`` does not count), or until ``RETRY_S`` has passed since its
last copy went out: the same bound by which the retry rule judges a copy's ACK lost, so a
settled instance holds the next one back for at most ``RETRY_S``, and not at all when every
copy was answered (the usual case: one copy, one ACK). An ACK is credited to the oldest
instance in the slot that still has an unanswered copy (ArduPilot answers one link's commands
in order); an ACK with none outstanding is counted ``stray`` and ignored. What no bookkeeping
can tell apart is an ACK later than ``RETRY_S`` after its copy, arriving after the next
instance went out: the retry period must exceed the link's round trip.

**Results** (MAV_RESULT): ACCEPTED settles; IN_PROGRESS keeps waiting without retrying (up to
``IN_PROGRESS_TIMEOUT_S`` without news); TEMPORARILY_REJECTED is retried after the retry
period, and settles as refused when the last try is rejected too; DENIED, FAILED,
UNSUPPORTED, CANCELLED (and any other) settle as refused; no ACK after ``MAX_TRIES`` copies
settles as unanswered. Each settled instance becomes one ``CommandResult``.

**Emergency requests** (``urgent``: the force-disarm) do not wait: the open instance of the id
is settled as superseded (it keeps its slot, so its ACKs are still credited to it first) and
the urgent one goes out at once; a crash must not wait up to five retry periods behind a
plain DISARM nobody answers.

**Addressing.** ArduPilot accepts commands from any ground station (``GCS_MAVLINK::accept_packet``
without ``MAV_OPTIONS`` bit 0) and fills ``COMMAND_ACK.target_system/target_component`` with the
sender's ids, so an ACK addressed to another ground station (non-zero and not ours), or sent by
a component other than the autopilot we command, is counted ``foreign`` and ignored.
"""
from __future__ import annotations

from dataclasses import dataclass

from contract.ids import (AUTOPILOT_COMPID, AUX_SWITCH_HIGH, FORCE_DISARM_MAGIC, GCS_COMPID, GCS_SYSID, MODE_NAMES,
                          MOTOR_INTERLOCK_AUX)
from contract.mav import mavlink
from gcs.io.vehicle_events import (ARM, DISARM, FORCE_DISARM, INTERLOCK_HIGH, INTERLOCK_LOW, CommandAck, CommandResult,
                                   mode_kind, stream_kind)

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
IN_PROGRESS = mavlink.MAV_RESULT_IN_PROGRESS
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED

ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
AUX_FUNCTION = mavlink.MAV_CMD_DO_AUX_FUNCTION
SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
REQUEST_MESSAGE = mavlink.MAV_CMD_REQUEST_MESSAGE

# commands whose param1 names what they act on (a message, an aux function): queued requests
# for different param1 wait side by side instead of replacing each other
KEYED_BY_PARAM1 = frozenset({SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, AUX_FUNCTION})


def result_name(result: int | None) -> str:
    if result is None:
        return "unanswered"
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry is not None else f"result {result}"


def _message_name(msg_id: float) -> str:
    cls = mavlink.mavlink_map.get(int(msg_id))
    return cls.msgname if cls is not None else str(int(msg_id))


def kind_of(command: int, params: tuple[float, ...]) -> str:
    """What a command does, in the words the status and the operator use: ``ARM``, ``DISARM``,
    ``FORCE_DISARM``, ``MODE GUIDED_NOGPS``, ``INTERLOCK_HIGH``, ``SET_MESSAGE_INTERVAL RPM``..."""
    if command == ARM_DISARM:
        if params[0] > 0.5:
            return ARM
        return FORCE_DISARM if int(params[1]) == FORCE_DISARM_MAGIC else DISARM
    if command == SET_MODE:
        return mode_kind(MODE_NAMES.get(int(params[1]), str(int(params[1]))))
    if command == AUX_FUNCTION and int(params[0]) == MOTOR_INTERLOCK_AUX:
        # MIDDLE (1) turns the interlock on too (ArduCopter/RC_Channel_Copter.cpp, MOTOR_INTERLOCK)
        return INTERLOCK_HIGH if int(params[1]) in (1, AUX_SWITCH_HIGH) else INTERLOCK_LOW
    if command in (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE):
        return stream_kind(_message_name(params[0])) if command == SET_MESSAGE_INTERVAL \
            else f"REQUEST_MESSAGE {_message_name(params[0])}"
    entry = mavlink.enums["MAV_CMD"].get(command)
    name = entry.name.removeprefix("MAV_CMD_") if entry is not None else f"COMMAND {command}"
    return f"{name} {int(params[0])}" if command == AUX_FUNCTION else name


def supersede_key(command: int, params: tuple[float, ...]) -> tuple:
    return (command, params[0]) if command in KEYED_BY_PARAM1 else (command,)


@dataclass(frozen=True, slots=True)
class Copy:
    """One COMMAND_LONG to send: ``confirmation`` is the try number (0 for the first copy)."""
    command: int
    confirmation: int
    params: tuple[float, ...]


@dataclass(slots=True)
class Instance:
    """One command instance: (command id, params, first sent, tries) and what was heard of it."""
    command: int
    params: tuple[float, ...]
    kind: str
    t_first_s: float = 0.0
    t_last_s: float = 0.0            # last copy sent
    t_heard_s: float = 0.0           # last IN_PROGRESS heard
    tries: int = 0                   # copies sent
    answers: int = 0                 # final (non-IN_PROGRESS) ACKs credited to it
    result: int | None = None        # the last result heard
    in_progress: bool = False
    settled: bool = False

    def outstanding(self) -> int:
        return self.tries - self.answers

    def copy(self) -> Copy:
        return Copy(self.command, self.tries - 1, self.params)


class CommandBook:
    """The one owner of command bookkeeping (module docstring). Times are ground-station seconds."""
    RETRY_S = 1.0
    MAX_TRIES = 5
    IN_PROGRESS_TIMEOUT_S = RETRY_S * MAX_TRIES

    def __init__(self, ours: tuple[int, int] = (GCS_SYSID, GCS_COMPID), autopilot: int = AUTOPILOT_COMPID):
        self.ours = ours
        self.autopilot = autopilot
        self.slots: dict[int, list[Instance]] = {}     # per command id: sent, not yet finished (oldest first)
        self.queued: dict[int, list[Instance]] = {}    # per command id: waiting their turn, in order
        self.results: list[CommandResult] = []         # every settled instance, in order
        self._fresh: list[CommandResult] = []          # settled since the last call returned them
        self.sent = 0          # instances sent
        self.copies = 0        # COMMAND_LONG copies sent (first copies and retries)
        self.duplicates = 0    # ACKs of already settled instances (retries' copies), absorbed
        self.stray = 0         # ACKs with no copy of their id outstanding
        self.foreign = 0       # ACKs addressed to another ground station, or from another component
        self.rtt_s: float | None = None

    # ---------------------------------------------------------------- in
    def request(self, command: int, params: tuple[float, ...], now_s: float,
                urgent: bool = False) -> tuple[list[Copy], list[CommandResult]]:
        """A command wanted now: the copies to send at once (none when it must wait its turn)."""
        params = tuple(float(v) for v in params) + (0.0,) * (7 - len(params))
        key = supersede_key(command, params)
        queue = self.queued.setdefault(command, [])
        queue[:] = [q for q in queue if supersede_key(q.command, q.params) != key]
        slot = self.slots.setdefault(command, [])
        open_ = [i for i in slot if not i.settled]
        if any(i.params == params for i in open_):
            return [], []                       # already in flight: its retries carry it
        new = Instance(command, params, kind_of(command, params))
        if urgent:
            for i in open_:                     # superseded: it still drains, so its ACKs stay its own
                self._settle(i, i.result, now_s, superseded=True)
            return [self._start(new, now_s)], self._take()
        queue.append(new)
        return self._pump(command, now_s), self._take()

    def ack(self, ack: CommandAck, now_s: float) -> tuple[list[Copy], list[CommandResult]]:
        """A COMMAND_ACK received now: the copies it lets go (the next instance of its id) and
        the results it settles."""
        if ack.target_system not in (0, self.ours[0]) or ack.target_component not in (0, self.ours[1]) \
                or ack.component != self.autopilot:
            self.foreign += 1
            return [], []
        self._prune(ack.command, now_s)
        inst = next((i for i in self.slots.get(ack.command, ()) if i.outstanding() > 0), None)
        if inst is None:
            self.stray += 1
            return [], []
        if ack.result == IN_PROGRESS:
            if not inst.settled:
                inst.in_progress, inst.t_heard_s = True, now_s
            return [], []
        inst.answers += 1
        if inst.settled:
            self.duplicates += 1
        else:
            self.rtt_s = max(0.0, now_s - inst.t_last_s)
            inst.result = ack.result
            inst.in_progress = False
            if ack.result != TEMPORARILY_REJECTED or inst.tries >= self.MAX_TRIES:
                self._settle(inst, ack.result, now_s)
        return self._pump(ack.command, now_s), self._take()

    def due(self, now_s: float) -> tuple[list[Copy], list[CommandResult]]:
        """Retries due now, instances given up on, and the next instances their ids let go."""
        copies = []
        for command, slot in self.slots.items():
            for i in slot:
                if i.settled:
                    continue
                if i.in_progress:
                    if now_s - i.t_heard_s >= self.IN_PROGRESS_TIMEOUT_S:
                        self._settle(i, None, now_s)
                elif now_s - i.t_last_s >= self.RETRY_S:
                    if i.tries >= self.MAX_TRIES:
                        self._settle(i, i.result, now_s)     # the last result heard, or unanswered
                    else:
                        i.tries += 1
                        i.t_last_s = now_s
                        self.copies += 1
                        copies.append(i.copy())
        for command in list(self.slots):
            copies += self._pump(command, now_s)
        return copies, self._take()

    # ---------------------------------------------------------------- state
    def in_flight(self, command: int) -> Instance | None:
        """The open (sent, not settled) instance of a command id, if any."""
        return next((i for i in self.slots.get(command, ()) if not i.settled), None)

    def failures(self) -> list[CommandResult]:
        return [r for r in self.results if not r.accepted and not r.superseded]

    def summary(self) -> dict:
        """The flight summary's ``commands`` entry."""
        settled = [r for r in self.results if not r.superseded]
        return {"sent": self.sent, "copies": self.copies,
                "acked": sum(1 for r in settled if r.result is not None),
                "accepted": sum(1 for r in settled if r.accepted),
                "failed": len(self.failures()),
                "superseded": sum(1 for r in self.results if r.superseded),
                "open": sum(1 for slot in self.slots.values() for i in slot if not i.settled)
                + sum(len(q) for q in self.queued.values()),
                "duplicate_acks": self.duplicates, "stray_acks": self.stray, "foreign_acks": self.foreign,
                "failures": [{"command": r.kind, "result": r.result_name, "tries": r.tries,
                              "t_sent_s": round(r.t_sent_s, 3)} for r in self.failures()]}

    # ---------------------------------------------------------------- internals
    def _start(self, inst: Instance, now_s: float) -> Copy:
        inst.t_first_s = inst.t_last_s = now_s
        inst.tries = 1
        self.slots.setdefault(inst.command, []).append(inst)
        self.sent += 1
        self.copies += 1
        return inst.copy()

    def _settle(self, inst: Instance, result: int | None, now_s: float, superseded: bool = False) -> None:
        inst.settled = True
        self.results.append(CommandResult(inst.kind, inst.command, inst.params, result, result_name(result),
                                          inst.tries, inst.t_first_s, now_s, superseded))
        self._fresh.append(self.results[-1])

    def _take(self) -> list[CommandResult]:
        out, self._fresh = self._fresh, []
        return out

    def _prune(self, command: int, now_s: float) -> None:
        """Drop settled instances that can hear no more ACKs (module docstring)."""
        slot = self.slots.get(command)
        if slot:
            slot[:] = [i for i in slot if not i.settled
                       or (i.outstanding() > 0 and now_s - i.t_last_s < self.RETRY_S)]

    def _pump(self, command: int, now_s: float) -> list[Copy]:
        """Start the id's next queued instance once its slot is free."""
        self._prune(command, now_s)
        queue = self.queued.get(command)
        if queue and not self.slots.get(command):
            return [self._start(queue.pop(0), now_s)]
        return []
