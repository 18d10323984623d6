"""Real time, measured and degrading gracefully (issue 11, "Real time under load"), without
processes: the free-running pacer's deadline, the summary's ``realtime`` section, and the
runner's once-per-burst log of missed deadlines. The flights under load are in
tests/test_realtime_load.py."""
from __future__ import annotations

import pytest

from gcs.app import report
from gcs.app.pacer import DEADLINE_TOL_S, FreeRunning, Tick, is_late
from gcs.app.report import TickTiming
from gcs.app.runner import MISS_BURST_S, Runner

from conftest import MISSIONS
from test_lockstep import FakeClock, FakeLink


# ---------------------------------------------------------------- the pacer's deadline
def test_a_tick_later_than_period_plus_tolerance_is_late():
    p = FreeRunning.PERIOD_S
    assert not is_late(None, p) and not is_late(p, p) and not is_late(p + DEADLINE_TOL_S, p)
    assert is_late(p + DEADLINE_TOL_S + 1e-4, p)
    assert FreeRunning.DEADLINE_S == pytest.approx(p + DEADLINE_TOL_S)


def test_after_a_stall_one_tick_for_now_on_the_newest_pose_and_none_made_up():
    """The machine stalls the ground station 120 ms while 12 poses queue up: the next poll reads
    them all (the read is handed the current time), and there is one tick, at the current time,
    late; not one tick per period missed, and not a tick for a queued pose's time."""
    clock, link = FakeClock(), FakeLink()
    queued, reads = [], []

    def read(now):
        reads.append((now, list(queued)))
        got = bool(queued)
        queued.clear()
        return got

    pacer = FreeRunning(clock, link, [5, 4], read)
    assert pacer.poll() == Tick(0.0, 0.01)
    clock.t = 0.010
    queued.append(0.010)
    t1 = pacer.poll()
    assert t1 is not None and not t1.late
    queued.extend(0.010 + 0.010 * k for k in range(1, 13))   # poses 20 .. 130 ms, unread: the stall
    clock.t = 0.130
    t2 = pacer.poll()
    assert t2 == Tick(0.130, 0.05, pytest.approx(0.120), True)  # dt clamped for the laws, the gap kept
    assert reads[-1] == (0.130, [0.010 + 0.010 * k for k in range(1, 13)])   # every queued pose, read now
    assert pacer.poll() is None                                 # nothing queued: no catch-up ticks
    clock.t = 0.140
    queued.append(0.140)
    t3 = pacer.poll()
    assert t3 is not None and not t3.late and t3.gap_s == pytest.approx(0.010)


def test_the_wait_never_runs_past_the_period():
    clock, link = FakeClock(), FakeLink()
    pacer = FreeRunning(clock, link, [5, 4], lambda now: False)
    assert pacer.waits_on() == ([5, 4], FreeRunning.WAIT_S)
    pacer.poll()                                   # first tick at t = 0
    clock.t = 0.015
    assert pacer.waits_on()[1] == pytest.approx(0.005)    # 5 ms left of the 20 ms period, not 10 ms
    clock.t = 0.019
    assert pacer.waits_on()[1] == pytest.approx(0.001)
    clock.t = 0.030
    assert pacer.waits_on()[1] == 0.0
    assert pacer.poll().late is True                # 30 ms > 20 + 5 ms


# ---------------------------------------------------------------- the summary's realtime section
def _timings():
    """A flight of 10 ms ticks: HOVER 100 ticks, then FLARE with one 40 ms stall and a 30 ms tick,
    and one FLARE tick that sent nothing."""
    ts = [TickTiming("HOVER", None, False, True, 0.001)]
    ts += [TickTiming("HOVER", 0.010, False, True, 0.001) for _ in range(99)]
    ts += [TickTiming("FLARE", 0.010, False, True, 0.004) for _ in range(8)]
    ts += [TickTiming("FLARE", 0.040, True, True, 0.030), TickTiming("FLARE", 0.030, True, True, 0.004),
           TickTiming("FLARE", 0.010, False, False, 0.004)]
    return ts


def test_realtime_section_overall_and_per_phase():
    rt = report.realtime(_timings(), 0.025, bursts=1)
    assert rt["deadline_ms"] == 25.0 and rt["miss_bursts"] == 1
    assert rt["ticks"] == 111 and rt["setpoints"] == 110 and rt["deadline_misses"] == 2
    assert rt["worst_gap_ms"] == 40.0
    # setpoints after the first tick over the time the ticks cover: (99 + 10) / (0.99 + 0.16)
    assert rt["setpoint_rate_hz"] == pytest.approx(109 / 1.15, abs=0.01)
    hover, flare = rt["phases"]["HOVER"], rt["phases"]["FLARE"]
    assert list(rt["phases"]) == ["HOVER", "FLARE"]
    assert hover["setpoint_rate_hz"] == pytest.approx(100.0) and hover["deadline_misses"] == 0
    assert flare["setpoint_rate_hz"] == pytest.approx(10 / 0.16, abs=0.01) and flare["deadline_misses"] == 2
    assert flare["worst_gap_ms"] == 40.0 and flare["tick_p50_ms"] == pytest.approx(4.0)
    assert hover["tick_p99_ms"] == pytest.approx(1.0)


def test_realtime_section_times_the_log_write_apart():
    """The log row's write after each tick (the runner's log_wall_s): its own figures, not the tick's."""
    rt = report.realtime(_timings(), None, 0, [0.00002] * 99 + [0.0005])
    assert rt["log_write_p50_ms"] == pytest.approx(0.02) and 0.02 < rt["log_write_p99_ms"] < 0.5
    assert rt["tick_p50_ms"] == pytest.approx(1.0)


def test_realtime_of_no_ticks_and_in_lockstep():
    rt = report.realtime([], None, 0)
    assert rt["ticks"] == 0 and rt["setpoint_rate_hz"] is None and rt["tick_p99_ms"] is None and rt["phases"] == {}
    assert rt["log_write_p50_ms"] is None and rt["log_write_p99_ms"] is None
    assert "lockstep" in report.realtime_line(rt)


def test_console_line_says_rate_flare_rate_and_misses():
    line = report.realtime_line(report.realtime(_timings(), 0.025, bursts=1))
    assert line.startswith("real time: setpoints 95 Hz (FLARE 62 Hz)")
    assert "deadline misses 2 in 1 burst (worst gap 40 ms)" in line and "p99" in line


# ---------------------------------------------------------------- the runner: counted, logged once per burst
class _Fd:
    def fileno(self):
        return 0


@pytest.fixture
def runner():
    from gcs.app.config import build_config
    from gcs.mission.missionfile import load_mission
    return Runner(build_config(load_mission(MISSIONS / "slope60.yaml")), _Fd(), _Fd(), FakeClock())


def test_a_burst_of_misses_is_logged_once_and_every_miss_counted(runner):
    lines = [runner._deadline_missed(t, 0.04) for t in (10.0, 10.03, 10.5, 11.4)]   # one burst: < 1 s apart
    assert lines[0] is not None and lines[1:] == [None, None, None]
    assert "deadline missed in PREFLIGHT, tick 40 ms after the last (deadline 25 ms)" in lines[0]
    assert "computed for now" in lines[0]
    again = runner._deadline_missed(11.4 + MISS_BURST_S, 0.06)      # a second burst
    assert again is not None and "tick 60 ms" in again
    assert runner.miss_bursts == 2


# ---------------------------------------------------------------- gcs run's priority
def test_priority_is_asked_for_and_a_refusal_reported_not_raised():
    import os
    import subprocess
    import sys
    from gcs.app.cli import _raise_priority
    mine = os.getpriority(os.PRIO_PROCESS, 0)
    assert _raise_priority([os.getpid()], mine) == {"nice": mine, "processes": 1, "refused": None}
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    p = _raise_priority([gone.pid], mine)                 # a process that has exited: refused, said, not raised
    assert p["nice"] is None and p["processes"] == 0 and p["refused"]
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(5)"])
    try:
        p = _raise_priority([child.pid], mine + 1)        # lowering a priority needs no right
        assert p == {"nice": mine + 1, "processes": 1, "refused": None}
        assert os.getpriority(os.PRIO_PROCESS, child.pid) == mine + 1
    finally:
        child.kill()
        child.wait()


# ---------------------------------------------------------------- the garbage collector
def test_the_start_up_objects_are_kept_out_of_the_collectors_scans_while_flying():
    """A full collection over the start-up's objects (NumPy, SciPy, numba, pymavlink: 150 000 of
    them) stalled a real-time flare by 90 ms. While the loop runs they are frozen: a collection
    sees only what the flight allocated, and after the loop they are the collector's again."""
    import gc
    from gcs.app.runner import startup_frozen
    before = [[i] for i in range(100)]
    with startup_frozen():
        during = [[i] for i in range(100)]
        scanned = {id(o) for o in gc.get_objects()}
        assert id(before) not in scanned and id(during) in scanned
        assert gc.get_freeze_count() > len(before)
    assert id(before) in {id(o) for o in gc.get_objects()}
    assert gc.get_freeze_count() == 0
