"""Every command matched to its own COMMAND_ACK (issue 9): one instance per command id in flight,
retries whose duplicate ACKs never settle the next instance, ACKs to other ground stations
ignored, every refusal and silence reported once as a ``CommandResult``, and the vehicle's
HEARTBEAT, never an ACK, as the armed state."""
from __future__ import annotations

from types import SimpleNamespace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from contract.ids import FORCE_DISARM_MAGIC, GUIDED_NOGPS, LAND
from gcs.estimation.approach_frame import ApproachFrame
from gcs.app.runner import Runner
from gcs.io import vehicle_events as ve
from gcs.io.commands import CommandBook, kind_of
from gcs.io.link import VehicleLink
from gcs.io.streams import STREAMS
from gcs.io.vehicle_events import CommandAck, CommandResult

ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
SMI = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
ACCEPTED, TEMP, DENIED, FAILED, IN_PROGRESS = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
                                               mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED,
                                               mavlink.MAV_RESULT_IN_PROGRESS)
ARM, DISARM, FORCE = (1.0,), (0.0,), (0.0, float(FORCE_DISARM_MAGIC))
R, N = CommandBook.RETRY_S, CommandBook.MAX_TRIES
VEHICLE = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def ack(cmd, result, target=(255, 190), component=1):
    return CommandAck(cmd, result, target[0], target[1], component)


def msg_id(name: str) -> int:
    return getattr(mavlink, f"MAVLINK_MSG_ID_{name}")


class Wire:
    """A VehicleLink whose sends are captured and whose receive reads the frames handed to it."""

    def __init__(self):
        self.link = VehicleLink("udpin:127.0.0.1:0")
        self.sent = []
        self.link._send = self.sent.append
        self.frames: list[bytes] = []
        self.link.conn.recv = lambda n: self.frames.pop(0) if self.frames else b""

    def commands(self):
        return [m for m in self.sent if m.get_type() == "COMMAND_LONG"]

    def receive(self, *msgs, now_s: float) -> list:
        self.frames += [m.pack(VEHICLE) for m in msgs]
        return self.link.poll(now_s)

    def close(self):
        self.link.close()


@pytest.fixture
def wire():
    w = Wire()
    yield w
    w.close()


def results(events) -> list[CommandResult]:
    return [e for e in events if isinstance(e, CommandResult)]


# ================================================================= one instance per id, its own ACK
def test_late_ack_of_arm_does_not_settle_the_disarm():
    """ARM and DISARM share MAV_CMD_COMPONENT_ARM_DISARM: the ARM's second copy is still
    unanswered when DISARM is wanted, so the DISARM waits; the ARM's late ACK is the ARM's."""
    b = CommandBook()
    assert b.request(ARM_DISARM, ARM, 0.0)[0][0].params[0] == 1.0
    copies, _ = b.due(R)                                   # no ACK yet: the second copy
    assert [c.confirmation for c in copies] == [1]
    _, res = b.ack(ack(ARM_DISARM, ACCEPTED), R + 0.05)    # the first copy's ACK settles the ARM
    assert [(r.kind, r.accepted, r.tries) for r in res] == [("ARM", True, 2)]
    copies, _ = b.request(ARM_DISARM, DISARM, R + 0.1)
    assert copies == []                                    # the ARM's second ACK may still come
    copies, res = b.ack(ack(ARM_DISARM, ACCEPTED), R + 0.15)   # it does: absorbed, not the DISARM's
    assert res == [] and b.duplicates == 1
    assert [(c.params[0], c.confirmation) for c in copies] == [(0.0, 0)]    # now the DISARM goes
    assert b.in_flight(ARM_DISARM).kind == "DISARM"
    _, res = b.ack(ack(ARM_DISARM, DENIED), R + 0.2)       # the DISARM's own answer
    assert [(r.kind, r.result_name) for r in res] == [("DISARM", "DENIED")]


def test_a_settled_instance_holds_its_id_at_most_one_retry_period():
    """The duplicate never comes (lost): the next instance goes once RETRY_S has passed since
    the last copy, the bound by which the retry rule judged that copy's ACK lost."""
    b = CommandBook()
    b.request(SET_MODE, (1, GUIDED_NOGPS), 0.0)
    b.due(R)
    b.ack(ack(SET_MODE, ACCEPTED), R + 0.05)
    assert b.request(SET_MODE, (1, LAND), R + 0.1)[0] == []
    assert b.due(2 * R - 0.01)[0] == []
    copies, _ = b.due(2 * R)
    assert [(c.params[1], c.confirmation) for c in copies] == [(LAND, 0)]


def test_duplicate_acks_from_retries_are_absorbed():
    """Three copies went out (their ACKs delayed); ArduPilot executes and ACKs each: one result,
    two duplicates, and only then the next instance of the id."""
    b = CommandBook()
    b.request(SMI, (msg_id("RPM"), 200_000), 0.0)
    b.request(SMI, (msg_id("ATTITUDE"), 40_000), 0.0)        # waits its turn
    b.due(R)
    b.due(2 * R)
    events = [b.ack(ack(SMI, ACCEPTED), 2 * R + 0.1 * k) for k in range(1, 4)]
    assert [len(r) for _, r in events] == [1, 0, 0] and b.duplicates == 2
    assert [len(c) for c, _ in events] == [0, 0, 1]           # the next one only after the third ACK
    assert events[2][0][0].params[0] == msg_id("ATTITUDE")
    assert b.results[0].kind == "SET_MESSAGE_INTERVAL RPM" and b.results[0].tries == 3


def test_a_request_identical_to_the_one_in_flight_is_not_sent_again():
    b = CommandBook()
    assert len(b.request(ARM_DISARM, ARM, 0.0)[0]) == 1
    assert b.request(ARM_DISARM, ARM, 0.5)[0] == [] and b.queued[ARM_DISARM] == []
    assert [c.confirmation for c in b.due(R)[0]] == [1]       # the retry timer kept its first copy's time
    assert b.sent == 1 and b.copies == 2


def test_a_newer_request_supersedes_a_queued_one_of_the_same_id():
    """Mode GUIDED in flight, LAND then GUIDED again wanted: the latest wish wins."""
    b = CommandBook()
    b.request(SET_MODE, (1, GUIDED_NOGPS), 0.0)
    b.request(SET_MODE, (1, LAND), 0.1)
    assert [q.kind for q in b.queued[SET_MODE]] == ["MODE LAND"]
    b.request(SET_MODE, (1, GUIDED_NOGPS), 0.2)              # identical to the one in flight
    assert b.queued[SET_MODE] == []
    copies, _ = b.ack(ack(SET_MODE, ACCEPTED), 0.3)
    assert copies == [] and b.sent == 1


def test_force_disarm_does_not_wait_behind_an_unanswered_disarm():
    """A crash: the force-disarm goes at once; the plain DISARM's ACK, arriving first (ArduPilot
    answers one link's commands in order), is still credited to the DISARM."""
    b = CommandBook()
    b.request(ARM_DISARM, DISARM, 0.0)
    copies, res = b.request(ARM_DISARM, FORCE, 0.1, urgent=True)
    assert [c.params[:2] for c in copies] == [FORCE]
    assert [(r.kind, r.superseded, r.failed) for r in res] == [("DISARM", True, False)]
    _, res = b.ack(ack(ARM_DISARM, DENIED), 0.15)            # the DISARM's: absorbed
    assert res == [] and b.in_flight(ARM_DISARM).kind == "FORCE_DISARM"
    _, res = b.ack(ack(ARM_DISARM, ACCEPTED), 0.2)
    assert [(r.kind, r.accepted) for r in res] == [("FORCE_DISARM", True)]
    assert b.failures() == []


# ================================================================= addressing
@pytest.mark.parametrize("target,component", [((254, 190), 1), ((255, 191), 1), ((255, 190), 100)])
def test_an_ack_for_another_ground_station_is_ignored(target, component):
    b = CommandBook()
    b.request(ARM_DISARM, ARM, 0.0)
    assert b.ack(ack(ARM_DISARM, FAILED, target, component), 0.05) == ([], [])
    assert b.foreign == 1 and b.in_flight(ARM_DISARM) is not None
    _, res = b.ack(ack(ARM_DISARM, ACCEPTED, (0, 0)), 0.1)   # unaddressed (0, 0) counts as ours
    assert [r.accepted for r in res] == [True]


def test_the_link_filters_foreign_acks_from_the_wire(wire):
    wire.link.arm(True, 0.0)
    other = VEHICLE.command_ack_encode(ARM_DISARM, FAILED, 0, 0, 254, 190)
    ours = VEHICLE.command_ack_encode(ARM_DISARM, ACCEPTED, 0, 0, 255, 190)
    ev = wire.receive(other, now_s=0.05)
    assert ev == [CommandAck(ARM_DISARM, FAILED, 254, 190, 1)] and wire.link.commands.foreign == 1
    ev = wire.receive(ours, now_s=0.1)
    assert [type(e).__name__ for e in ev] == ["CommandAck", "CommandResult"] and ev[1].accepted


def test_an_ack_with_nothing_outstanding_is_stray():
    b = CommandBook()
    assert b.ack(ack(ARM_DISARM, ACCEPTED), 0.0) == ([], []) and b.stray == 1


# ================================================================= results
def test_denied_is_reported_once_and_not_retried(wire):
    wire.link.arm(False, 0.0)
    ev = wire.receive(VEHICLE.command_ack_encode(ARM_DISARM, DENIED), now_s=0.05)
    assert [(r.kind, r.result_name, r.tries, r.failed, r.unanswered) for r in results(ev)] == \
        [("DISARM", "DENIED", 1, True, False)]
    assert results(ev)[0].text == "vehicle refused DISARM: DENIED (after 1 try)"
    for k in range(1, N + 2):
        wire.link.service(k * R)
    assert len(wire.commands()) == 1                           # settled: no retry
    assert results(wire.receive(VEHICLE.command_ack_encode(ARM_DISARM, DENIED), now_s=N * R)) == []
    assert [r.kind for r in wire.link.commands.failures()] == ["DISARM"]


def test_unanswered_after_the_last_try_is_reported(wire):
    wire.link.arm(True, 0.0)
    for k in range(1, N):
        wire.link.service(k * R)
        assert results(wire.link.poll(k * R)) == []
    assert [m.confirmation for m in wire.commands()] == list(range(N))   # MAVLink: try number
    wire.link.service(N * R)
    ev = wire.link.poll(N * R)
    assert [(r.kind, r.unanswered, r.result, r.tries) for r in results(ev)] == [("ARM", True, None, N)]
    assert results(ev)[0].text == f"vehicle did not answer ARM ({N} tries)"
    assert wire.link.poll(N * R + 1) == []                     # reported once
    s = ve.fold_all(ve.VehicleStatus(), ev, N * R)
    assert s.last_rx_t_s is None                               # our own bookkeeping, not a vehicle message
    assert s.refused("ARM", 0.0) is results(ev)[0] and s.refused("ARM", 0.1) is None
    assert wire.link.commands.summary()["failures"] == [
        {"command": "ARM", "result": "unanswered", "tries": N, "t_sent_s": 0.0}]


def test_temporarily_rejected_is_retried_after_the_retry_period():
    b = CommandBook()
    b.request(ARM_DISARM, ARM, 0.0)
    assert b.ack(ack(ARM_DISARM, TEMP), 0.05) == ([], [])
    assert b.due(0.5 * R)[0] == []                             # not before the retry period
    assert [c.confirmation for c in b.due(R)[0]] == [1]
    _, res = b.ack(ack(ARM_DISARM, ACCEPTED), R + 0.05)
    assert [(r.result_name, r.tries) for r in res] == [("ACCEPTED", 2)]


def test_temporarily_rejected_on_every_try_settles_as_refused():
    b = CommandBook()
    b.request(ARM_DISARM, ARM, 0.0)
    res = []
    for k in range(N):
        if k:
            b.due(k * R)
        res += b.ack(ack(ARM_DISARM, TEMP), k * R + 0.05)[1]
    assert [(r.result_name, r.tries, r.unanswered) for r in res] == [("TEMPORARILY_REJECTED", N, False)]


def test_in_progress_keeps_waiting_without_retries():
    b = CommandBook()
    b.request(ARM_DISARM, ARM, 0.0)
    b.ack(ack(ARM_DISARM, IN_PROGRESS), 0.05)
    assert b.due(3 * R) == ([], [])                            # no copies while the vehicle works on it
    _, res = b.ack(ack(ARM_DISARM, ACCEPTED), 3 * R)
    assert [(r.accepted, r.tries) for r in res] == [(True, 1)]
    b.request(ARM_DISARM, DISARM, 4 * R)
    b.ack(ack(ARM_DISARM, IN_PROGRESS), 4 * R)
    _, res = b.due(4 * R + CommandBook.IN_PROGRESS_TIMEOUT_S)
    assert [r.unanswered for r in res] == [True]


# ================================================================= stream requests, in order
def test_link_requests_one_stream_at_a_time_and_credits_each_ack(wire):
    wire.link.request_streams(0.0)
    got = []
    for i, s in enumerate(STREAMS):
        m = wire.commands()[-1]
        assert (m.param1, m.param2) == (msg_id(s.name), round(1e6 / s.rate_hz))
        got += results(wire.receive(VEHICLE.command_ack_encode(SMI, ACCEPTED), now_s=0.01 * (i + 1)))
    assert len(wire.commands()) == len(STREAMS)
    assert [r.kind for r in got] == [f"SET_MESSAGE_INTERVAL {s.name}" for s in STREAMS]
    status = ve.fold_all(ve.VehicleStatus(), got, 1.0)
    assert all(status.commands[ve.stream_kind(s.name)].accepted for s in STREAMS)


def test_stream_queue_order_is_kept_and_a_rerequest_takes_the_newest_rate():
    b = CommandBook()
    names = ("ATTITUDE", "SYS_STATUS", "RPM", "SCALED_IMU")
    for n in names:
        b.request(SMI, (msg_id(n), 100_000), 0.0)
    b.request(SMI, (msg_id("SYS_STATUS"), 500_000), 0.01)     # asked again: to the end, newest interval
    sent = []
    for k in range(len(names)):
        copies, _ = b.ack(ack(SMI, ACCEPTED), 0.1 * (k + 1))
        sent += [(c.params[0], c.params[1]) for c in copies]
    assert sent == [(msg_id("RPM"), 100_000), (msg_id("SCALED_IMU"), 100_000), (msg_id("SYS_STATUS"), 500_000)]
    assert [r.kind.split()[-1] for r in b.results] == ["ATTITUDE", "RPM", "SCALED_IMU", "SYS_STATUS"]


def test_link_retries_the_stream_in_flight_then_moves_on(wire):
    two = STREAMS[:2]
    wire.link.request_streams(0.0, two)
    for k in range(1, N):
        wire.link.service(k * R)
    retries = wire.commands()
    assert len(retries) == N and {m.param1 for m in retries} == {msg_id(two[0].name)}
    assert [m.confirmation for m in retries] == list(range(N))
    wire.link.service(N * R)                                   # gives up on the first: the second goes
    assert [r.kind for r in results(wire.link.poll(N * R))] == [f"SET_MESSAGE_INTERVAL {two[0].name}"]
    assert wire.commands()[-1].param1 == msg_id(two[1].name)


# ================================================================= kinds
@pytest.mark.parametrize("cmd,params,kind", [
    (ARM_DISARM, ARM, "ARM"), (ARM_DISARM, DISARM, "DISARM"), (ARM_DISARM, FORCE, "FORCE_DISARM"),
    (SET_MODE, (1, GUIDED_NOGPS), "MODE GUIDED_NOGPS"), (SET_MODE, (1, LAND), "MODE LAND"),
    (mavlink.MAV_CMD_DO_AUX_FUNCTION, (32, 2), "INTERLOCK_HIGH"), (mavlink.MAV_CMD_DO_AUX_FUNCTION, (32, 0), "INTERLOCK_LOW"),
    (SMI, (msg_id("RPM"), 2e5), "SET_MESSAGE_INTERVAL RPM"),
])
def test_command_kinds(cmd, params, kind):
    assert kind_of(cmd, tuple(params) + (0.0,) * (7 - len(params))) == kind


# ================================================================= disarm confirmed by heartbeat
def test_an_accepted_disarm_is_not_the_disarmed_state():
    s = ve.fold(ve.VehicleStatus(), ve.Heartbeat(1, 1, GUIDED_NOGPS, True), 1.0)
    done = CommandResult("DISARM", ARM_DISARM, DISARM + (0.0,) * 6, ACCEPTED, "ACCEPTED", 1, 2.0, 2.05)
    s = ve.fold(s, done, 2.05)
    assert s.armed and s.disarm_unconfirmed and s.commands["DISARM"] is done
    s = ve.fold(s, ve.Heartbeat(1, 1, GUIDED_NOGPS, True), 2.5)     # the vehicle still says armed
    assert s.armed and s.disarm_unconfirmed
    s = ve.fold(s, ve.Heartbeat(1, 1, GUIDED_NOGPS, False), 3.0)
    assert not s.armed and not s.disarm_unconfirmed and s.disarm_accepted_t_s is None


# ================================================================= the runner says it
def test_the_runner_prints_each_failure_and_the_vehicles_text(wire):
    lines = []
    r = object.__new__(Runner)
    r.mocap, r.config = SimpleNamespace(poll=lambda now: []), SimpleNamespace(frame=ApproachFrame())
    r.link, r.vehicle, r.display, r.out, r._events = wire.link, ve.VehicleStatus(), None, lines.append, []
    wire.link.arm(True, 0.0)
    wire.frames += [VEHICLE.statustext_encode(2, b"PreArm: Motor Interlock Enabled").pack(VEHICLE),
                    VEHICLE.command_ack_encode(ARM_DISARM, FAILED).pack(VEHICLE)]
    r._read(0.05)
    assert lines == ["[vehicle] PreArm: Motor Interlock Enabled",
                     "[    0.05] vehicle refused ARM: FAILED (after 1 try)"]
    assert r.vehicle.refused("ARM", 0.0).result_name == "FAILED" and not r.vehicle.armed
