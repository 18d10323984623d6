"""The flight log's writer (gcs/io/recorder.py): the tick queues its row, the loop's drain
writes it after the tick, and the files reach the OS at least every FLUSH_S of flight."""
import csv
import math

import numpy as np

from gcs.io.recorder import TICK_COLUMNS, Recorder


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_a_row_is_written_by_the_drain_not_by_the_tick(tmp_path):
    rec = Recorder(tmp_path, epoch_us=0)
    rec.tick({"t_s": 0.01, "phase": "HOVER", "x_m": 1.0 / 3.0}, 0.01)
    assert rec._rows                                  # queued on the tick: no text made yet
    rec.drain()                                       # the first drain flushes (none before)
    rows = _rows(tmp_path / "ticks.csv")
    assert rows[0] == list(TICK_COLUMNS) and len(rows) == 2
    row = dict(zip(TICK_COLUMNS, rows[1]))
    assert row["t_s"] == "0.01" and row["phase"] == "HOVER" and row["x_m"] == "0.333333"
    assert row["y_m"] == "" and row["event"] == ""     # a column the row does not name is empty
    rec.close()


def test_values_are_formatted_as_the_log_promises(tmp_path):
    """Floats (NumPy's too) to six significant digits, ints and strings as they are, an event
    with a comma quoted by the csv module."""
    rec = Recorder(tmp_path, epoch_us=0)
    rec.tick({"t_s": 12.345678901, "x_m": np.float64(-2.0e-7), "y_m": math.nan, "z_m": -math.inf,
              "collective_saturated": 1, "mocap_t_s": "1700000000.123456", "event": "flare: x = 1.2 m, in 0.5 s"}, 12.3)
    rec.close()
    row = dict(zip(TICK_COLUMNS, _rows(tmp_path / "ticks.csv")[1]))
    assert (row["t_s"], row["x_m"], row["y_m"], row["z_m"]) == ("12.3457", "-2e-07", "nan", "-inf")
    assert row["collective_saturated"] == "1" and row["mocap_t_s"] == "1700000000.123456"
    assert row["event"] == "flare: x = 1.2 m, in 0.5 s"


def test_the_files_reach_the_os_every_flush_interval(tmp_path):
    rec = Recorder(tmp_path, epoch_us=0)
    for i in range(1, 31):                            # 0.3 s of ticks, drained one by one
        rec.tick({"t_s": i * 0.01}, i * 0.01)
        rec.drain()
    assert len(_rows(tmp_path / "ticks.csv")) == 2    # flushed at the first tick, not since
    for i in range(31, 61):                           # past 0.5 s since that flush
        rec.tick({"t_s": i * 0.01}, i * 0.01)
        rec.drain()
    assert len(_rows(tmp_path / "ticks.csv")) == 52   # the header, rows 1 to 51 (flushed at 0.51 s)
    rec.tick({"t_s": 0.61}, 0.61)                    # queued, never drained: close writes it
    rec.close()
    assert len(_rows(tmp_path / "ticks.csv")) == 62
