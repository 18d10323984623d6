"""The lockstep channel (contract/lockstep.py), both ends' sockets, and the ground station's
lockstep pacer, without the two processes: the datagram format, garbage dropped and counted,
one tick per frame, a repeated frame answered again without a tick, the start frame answered
without a tick, stragglers waited for and then written off."""
from __future__ import annotations

import struct
import time
import zlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from contract.lockstep import (SIZE, STRAGGLER_WAIT_S, Answer, Decoder, Frame, Stragglers, decode, encode,
                               outstanding, t_us_from_s)
from gcs.app.pacer import FreeRunning, Lockstep, Tick
from gcs.io.lockstep import LockstepPort
from sitl.io.lockstep import LockstepClient

u32 = st.integers(0, 2**32 - 1)


# ------------------------------------------------------------------ the datagram format
@given(t_us=st.integers(0, 2**63), mav=u32, mocap=u32, sysid=st.integers(0, 255))
def test_frame_round_trips(t_us, mav, mocap, sysid):
    data = encode(Frame(t_us, mav, mocap, sysid))
    assert len(data) == SIZE == 28
    assert decode(data) == Frame(t_us, mav, mocap, sysid)


@given(t_us=st.integers(0, 2**63), sysid=st.integers(0, 255), mav=u32)
def test_answer_round_trips(t_us, sysid, mav):
    assert decode(encode(Answer(t_us, sysid, mav))) == Answer(t_us, sysid, mav)


def test_counts_are_sent_modulo_2_32():
    assert decode(encode(Frame(10_000, 2**32 + 5, 2**33 + 7))) == Frame(10_000, 5, 7)


def test_layout_is_the_documented_one():
    data = encode(Frame(10_000, 3, 4, 1))
    assert data[:4] == b"LKST" and data[4] == 1 and data[5] == 1 and data[6] == 1 and data[7] == 0
    assert struct.unpack("<QII", data[8:24]) == (10_000, 3, 4)
    assert struct.unpack("<I", data[24:]) == (zlib.crc32(data[:24]),)
    assert encode(Answer(10_000, 255, 9))[5] == 2


def _recrc(body: bytes) -> bytes:
    return body + struct.pack("<I", zlib.crc32(body))


@pytest.mark.parametrize("mangle", [
    lambda d: d[:-1],                                   # short
    lambda d: d + b"\x00",                              # long
    lambda d: d[:-1] + bytes([d[-1] ^ 1]),              # bad checksum
    lambda d: d[:10] + bytes([d[10] ^ 1]) + d[11:],     # a flipped bit in the body
    lambda d: _recrc(b"LKSU" + d[4:24]),                # wrong magic, valid checksum
    lambda d: _recrc(d[:4] + b"\x02" + d[5:24]),        # unknown version
    lambda d: _recrc(d[:5] + b"\x07" + d[6:24]),        # unknown kind
    lambda d: b"",
])
def test_malformed_datagrams_do_not_decode(mangle):
    assert decode(mangle(encode(Frame(10_000, 3, 4)))) is None


def test_an_answer_with_a_mocap_count_is_malformed():
    body = encode(Frame(10_000, 3, 4))[:24]
    assert decode(_recrc(body[:5] + b"\x02" + body[6:])) is None


@given(st.binary(max_size=64))
def test_garbage_never_raises_and_is_counted(data):
    dec = Decoder(Frame)
    msg = dec.take(data, ("127.0.0.1", 1))
    assert msg is None or isinstance(msg, Frame)
    assert dec.bad == (msg is None)


def test_decoder_pins_its_peer_and_counts_others():
    dec = Decoder(Frame)
    good = encode(Frame(10_000, 1, 2))
    assert dec.take(good, ("127.0.0.1", 1000)) == Frame(10_000, 1, 2)
    assert dec.take(good, ("127.0.0.1", 1001)) is None and dec.foreign == 1
    assert dec.take(encode(Answer(10_000, 255, 1)), ("127.0.0.1", 1000)) is None and dec.bad == 1


def test_outstanding_is_modular_and_never_negative():
    assert outstanding(10, 7) == 3
    assert outstanding(7, 10) == 0                    # the receiver is ahead (forged traffic)
    assert outstanding(2, 2**32 - 3) == 5             # the running count wrapped
    assert outstanding(0, 0) == 0


def test_stragglers_written_off_are_taken_back_when_they_turn_up():
    s = Stragglers()
    assert s.missing(10, 8) == 2
    s.write_off(2)
    assert s.missing(10, 8) == 0 and s.missing(15, 13) == 0     # later frames do not wait for them
    assert s.missing(15, 14) == 0 and s.lost == 1                # one turned up after all
    assert s.missing(20, 18) == 1                                # so one new one is missing again


def test_frame_time_is_whole_microseconds():
    assert t_us_from_s(0.01) == 10_000 and t_us_from_s(16.000000000004) == 16_000_000


# ------------------------------------------------------------------ both ends over loopback
def _wait(cond, seconds=2.0):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        got = cond()
        if got:
            return got
        time.sleep(0.001)
    return cond()


def test_frame_and_answer_over_loopback_with_garbage_and_a_forger():
    import socket
    port = LockstepPort()
    client = LockstepClient("127.0.0.1", port.port)
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        port.answer(Answer(0, 255, 1))                  # no peer yet: goes nowhere
        assert port.answers == 0
        client.send(Frame(0, 1, 0))
        assert _wait(port.poll) == [Frame(0, 1, 0)]
        other.sendto(b"\x00" * 28, ("127.0.0.1", port.port))
        other.sendto(encode(Frame(10_000, 5, 5)), ("127.0.0.1", port.port))      # a forger
        _wait(lambda: port.bad and port.foreign)
        assert port.poll() == [] and (port.bad, port.foreign) == (1, 1)
        port.answer(Answer(0, 255, 1))
        assert client.poll(1.0) == [Answer(0, 255, 1)]
        other.sendto(encode(Answer(10_000, 255, 9)), ("127.0.0.1", client.port))  # forged answer
        other.sendto(b"LKST garbage", ("127.0.0.1", client.port))
        _wait(lambda: client.poll(0.0) == [] and client.bad + client.foreign == 2)
        assert (client.bad, client.foreign) == (1, 1)
    finally:
        port.close()
        client.close()
        other.close()


# ------------------------------------------------------------------ the ground station's pacer
class FakeClock:
    def __init__(self):
        self.t = 0.0
        self.w = 100.0

    def now(self):
        return self.t

    def observe(self, t):
        self.t = max(self.t, round(t * 1e6) / 1e6)

    def wall(self):
        return self.w


class FakeLink:
    sysid = 255

    def __init__(self):
        self.vehicle_seen = True
        self.tx_count = 0
        self.rx_from_vehicle = 0
        self.services = []

    def fileno(self):
        return 4

    def service(self, now):
        self.services.append(now)
        self.tx_count += 1


class FakePort:
    def __init__(self):
        self.inbox: list[Frame] = []
        self.sent: list[Answer] = []
        self.frames = self.answers = self.bad = self.foreign = 0

    def fileno(self):
        return 3

    def poll(self):
        out, self.inbox = self.inbox, []
        return out

    def answer(self, a):
        self.sent.append(a)


@pytest.fixture
def lock():
    clock, link, port = FakeClock(), FakeLink(), FakePort()
    received = {"mocap": 0}
    reads = []

    def read(now):
        reads.append(now)
        return False
    pacer = Lockstep(clock, link, port, [5, 4], read, lambda: (received["mocap"], link.rx_from_vehicle))
    return pacer, clock, link, port, received, reads


def test_the_start_frame_is_answered_without_a_tick(lock):
    pacer, clock, link, port, received, reads = lock
    link.vehicle_seen = False
    port.inbox = [Frame(0, 0, 0)]
    assert pacer.poll() is None and port.sent == []          # no vehicle yet: no answer
    link.vehicle_seen = True
    link.rx_from_vehicle = 1
    port.inbox = [Frame(0, 1, 0)]
    assert pacer.poll() is None                               # still no tick
    assert link.services == [0.0]                             # our heartbeat first ...
    assert port.sent == [Answer(0, 255, 1)]                   # ... then the answer, counting it


def test_one_tick_per_frame_and_the_answer_after_it(lock):
    pacer, clock, link, port, received, reads = lock
    port.inbox = [Frame(10_000, 0, 0)]
    assert pacer.waits_on() == ([3], Lockstep.WAIT_S)
    tick = pacer.poll()
    assert tick == Tick(0.01, 0.01) and clock.now() == 0.01 and reads == [0.01]
    assert port.sent == []                                    # not before the tick's output
    link.tx_count = 7                                         # the tick sent its setpoint etc.
    pacer.ticked(tick)
    assert port.sent == [Answer(10_000, 255, 7)]
    port.inbox = [Frame(20_000, 0, 0)]
    assert pacer.poll() == Tick(0.02, pytest.approx(0.01), pytest.approx(0.01))


def test_a_repeated_frame_gets_the_same_answer_and_no_tick(lock):
    pacer, clock, link, port, received, reads = lock
    port.inbox = [Frame(10_000, 0, 0)]
    pacer.ticked(pacer.poll())
    link.tx_count = 99                                        # whatever happened since
    port.inbox = [Frame(10_000, 0, 0)]
    assert pacer.poll() is None
    assert port.sent == [Answer(10_000, 255, 0)] * 2 and pacer.repeated_frames == 1
    port.inbox = [Frame(5_000, 0, 0)]                         # an old duplicate: ignored
    assert pacer.poll() is None and len(port.sent) == 2


def test_stragglers_are_waited_for_then_written_off(lock):
    pacer, clock, link, port, received, reads = lock
    port.inbox = [Frame(10_000, 3, 2)]                        # 3 MAVLink, 2 mocap sent before it
    assert pacer.poll() is None                               # none arrived yet
    fds, timeout = pacer.waits_on()
    assert fds == [5, 4] and 0 < timeout <= STRAGGLER_WAIT_S  # now waiting on mocap and link
    received["mocap"], link.rx_from_vehicle = 2, 3
    assert pacer.poll() == Tick(0.01, 0.01) and pacer.straggler_timeouts == 0
    pacer.ticked(Tick(0.01, 0.01))
    port.inbox = [Frame(20_000, 5, 4)]
    assert pacer.poll() is None
    clock.w += STRAGGLER_WAIT_S + 0.01                        # past the straggler wait
    assert pacer.poll() == Tick(0.02, pytest.approx(0.01), pytest.approx(0.01)) and pacer.straggler_timeouts == 1
    pacer.ticked(Tick(0.02, 0.01))
    port.inbox = [Frame(30_000, 6, 5)]                        # the lost ones are not waited for again
    received["mocap"], link.rx_from_vehicle = 3, 4
    assert pacer.poll() is not None and pacer.straggler_timeouts == 1


def test_a_backlog_of_frames_ticks_once_on_the_newest(lock):
    pacer, clock, link, port, received, reads = lock
    port.inbox = [Frame(10_000, 0, 0), Frame(20_000, 0, 0), Frame(30_000, 0, 0)]
    assert pacer.poll().t_s == 0.03 and pacer.skipped_frames == 2


def test_free_running_ticks_on_a_pose_or_every_20_ms():
    clock, link = FakeClock(), FakeLink()
    pose = {"new": False}
    pacer = FreeRunning(clock, link, [5, 4], lambda now: pose["new"])
    assert pacer.poll() == Tick(0.0, 0.01)                    # the first tick at once
    clock.t = 0.005
    assert pacer.poll() is None
    pose["new"] = True
    assert pacer.poll() == Tick(0.005, 0.005, 0.005)
    pose["new"] = False
    clock.t = 0.026
    assert pacer.poll() == Tick(0.026, pytest.approx(0.021), pytest.approx(0.021))
    assert link.services == [0.0, 0.005, 0.005, 0.026]       # the link is serviced every pass
    assert pacer.waits_on() == ([5, 4], 0.01)


# ------------------------------------------------------------------ the SITL's end
class Msg:
    def __init__(self, name, src=255):
        self.name, self.src = name, src

    def get_type(self):
        return self.name

    def get_srcSystem(self):
        return self.src


class FakeVehicleLink:
    """The SITL's VehicleLink as sitl.app.lockstep sees it: messages arrive in batches."""

    class mav:
        srcSystem = 1

    def __init__(self):
        self.sent = 0
        self.down = False
        self.batches: list[list[Msg]] = []
        self.received_from: dict[int, int] = {}

    def poll(self, timeout_s=0.0):
        if not self.batches:
            time.sleep(min(timeout_s, 0.005))
            return []
        msgs = self.batches.pop(0)
        for m in msgs:
            self.received_from[m.src] = self.received_from.get(m.src, 0) + 1
        return msgs


class FakeAutopilot:
    def __init__(self):
        self.gcs_sysid = 255
        self.handled: list[tuple[str, float]] = []
        self.handler_errors = 0

    def handle(self, m, t):
        self.handled.append((m.get_type(), t))


class FakePub:
    sent = 0


@pytest.fixture
def sitl_end():
    from sitl.app.lockstep import Lockstep as SitlLockstep
    port = LockstepPort()
    client = LockstepClient("127.0.0.1", port.port)
    link, ap = FakeVehicleLink(), FakeAutopilot()
    logs = []
    lock = SitlLockstep(client, link, ap, FakePub(), logs.append)
    yield lock, port, link, ap, logs
    port.close()
    client.close()


def _answer_when_framed(port, answer, seconds=2.0):
    frames = _wait(port.poll, seconds)
    port.answer(answer)
    return frames


def test_sitl_hands_over_the_answered_messages_at_the_frame_time(sitl_end):
    import threading
    lock, port, link, ap, logs = sitl_end
    link.sent = 4
    link.batches = [[Msg("COMMAND_LONG")], [], [Msg("SET_ATTITUDE_TARGET")]]     # the second one straggles
    got = {}
    th = threading.Thread(target=lambda: got.update(f=_answer_when_framed(port, Answer(10_000, 255, 2))))
    th.start()
    assert lock.end_frame(0.01)
    th.join()
    assert got["f"] == [Frame(10_000, 4, 0, 1)]
    assert ap.handled == [("COMMAND_LONG", 0.01), ("SET_ATTITUDE_TARGET", 0.01)]
    assert lock.straggler_timeouts == 0 and lock.answered_t_us == 10_000


def test_sitl_writes_off_a_lost_message_after_the_straggler_wait(sitl_end, monkeypatch):
    import threading
    import sitl.app.lockstep as sl
    monkeypatch.setattr(sl, "STRAGGLER_WAIT_S", 0.2)
    lock, port, link, ap, logs = sitl_end
    th = threading.Thread(target=_answer_when_framed, args=(port, Answer(10_000, 255, 1)))
    th.start()
    t0 = time.monotonic()
    assert lock.end_frame(0.01)
    th.join()
    assert lock.straggler_timeouts == 1 and 0.2 <= time.monotonic() - t0 < 1.5


def test_embedded_sitl_waits_for_a_live_ground_station_past_the_standalone_limit(sitl_end, monkeypatch):
    """A SITL started by its ground station waits for its answer as long as that process lives,
    however long the machine stalls it (the standalone limit, here 0.2 s, does not apply); it
    runs free only once the ground station is gone."""
    import threading
    import sitl.app.lockstep as sl
    monkeypatch.setattr(sl, "LOCKSTEP_WAIT_S", 0.2)
    lock, port, link, ap, logs = sitl_end
    alive = [True]
    lock.peer_alive = lambda: alive[0]

    def late():
        _wait(port.poll)
        time.sleep(1.2)                        # past the standalone limit and two FRAME resends
        port.answer(Answer(10_000, 255, 0))
    th = threading.Thread(target=late)
    th.start()
    assert lock.end_frame(0.01)
    th.join()
    assert lock.frames_resent >= 2 and not logs
    alive[0] = False                           # the ground station has died
    t0 = time.monotonic()
    assert not lock.end_frame(0.02)
    assert time.monotonic() - t0 < 1.0 and "gone" in logs[-1]


def test_sitl_link_loss_counts_messages_but_does_not_act_on_them(sitl_end):
    import threading
    lock, port, link, ap, logs = sitl_end
    link.down = True
    link.batches = [[Msg("SET_ATTITUDE_TARGET")]]
    th = threading.Thread(target=_answer_when_framed, args=(port, Answer(10_000, 255, 1)))
    th.start()
    assert lock.end_frame(0.01)        # the lockstep channel is not part of the emulated loss
    th.join()
    assert ap.handled == [] and lock.straggler_timeouts == 0


def test_sitl_ignores_answers_for_other_frames_or_ground_stations(sitl_end, monkeypatch):
    import threading
    import sitl.app.lockstep as sl
    monkeypatch.setattr(sl, "LOCKSTEP_WAIT_S", 0.3)
    lock, port, link, ap, logs = sitl_end

    def wrong():
        _wait(port.poll)
        port.answer(Answer(0, 255, 0))          # an old frame
        port.answer(Answer(10_000, 77, 0))      # someone else's
    th = threading.Thread(target=wrong)
    th.start()
    assert not lock.end_frame(0.01)
    th.join()
    assert logs and "running free" in logs[-1]
    port.answer(Answer(10_000, 255, 0))
    time.sleep(0.05)
    assert lock.frame_free(0.02)                # an answer newer than any before: lockstep again
