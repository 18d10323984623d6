"""Flight logs: a MAVLink telemetry log (.tlog) of every message both ways, a per-tick CSV of the
ground station's internals, the mission as flown and the summary.

CSV, not Parquet: it needs no extra dependency and opens in one line anywhere
(``numpy.genfromtxt(..., names=True, delimiter=",")`` or ``pandas.read_csv``). Both files are
flushed at least once per second of flight, so a killed process loses at most the last second.
"""
from __future__ import annotations

import csv
import struct
from pathlib import Path

TICK_COLUMNS = (
    "t_s", "phase", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
    "roll_rad", "pitch_rad", "yaw_rad", "p_rad_s", "q_rad_s", "r_rad_s",
    "roll_cmd_rad", "pitch_cmd_rad", "yaw_cmd_rad", "collective",
    "i_u_m_s", "i_v_m_s", "i_vz_m_s", "pad_x_m", "pad_y_m", "pad_z_m", "pad_pitch_rad",
    "corridor_margin_m", "mocap_age_s",
    # the estimate's pose capture time in the mocap source's clock (Estimate.t_s): a pose is
    # logged on the tick after it arrives, so the tick's t_s is up to a tick off the pose's
    # time; gcs identify differentiates the poses on their own times
    "mocap_t_s",
    # what the loops tracked (gcs.control.guidance.Reference; empty on an axis without one),
    # the collective at a limit, the distance to the pad's touchdown point (issue 14's figures)
    "x_cmd_m", "y_cmd_m", "z_cmd_m", "vx_cmd_m_s", "vy_cmd_m_s", "vz_cmd_m_s",
    "collective_saturated", "pad_distance_m", "abort_reason", "event",
)


class Recorder:
    FLUSH_S = 0.5

    def __init__(self, log_dir: str | Path, epoch_us: int):
        self.dir = Path(log_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self._tlog = open(self.dir / "telemetry.tlog", "wb")
        self._csv_file = open(self.dir / "ticks.csv", "w", newline="")
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(TICK_COLUMNS)
        self._epoch_us = epoch_us
        self._last_flush_s = -1e9
        self._last_t_s = -1e9
        self._rows: list[dict] = []
        self.messages_logged = 0

    def mavlink(self, msgbuf: bytes, t_s: float) -> None:
        """One MAVLink frame, tlog format: 8-byte big-endian microseconds, then the raw frame."""
        self._tlog.write(struct.pack(">Q", self._epoch_us + int(t_s * 1e6)) + bytes(msgbuf))
        self.messages_logged += 1

    def tick(self, row: dict, t_s: float) -> None:
        """Queue one ``ticks.csv`` row (``TICK_COLUMNS`` by name; a missing one is empty) of the
        tick at ``t_s``. :meth:`drain` writes it: the runner calls it after the tick, so the
        row's text and its write are the logger's work, not the control tick's."""
        self._rows.append(row)
        self._last_t_s = t_s

    def drain(self) -> None:
        """Write the queued rows (floats to six significant digits, anything else as ``str``;
        the csv module writes ``None`` empty), and flush both files once ``FLUSH_S`` of flight
        has passed since the last flush."""
        write, cols = self._csv.writerow, TICK_COLUMNS
        for row in self._rows:
            get = row.get
            write([("%.6g" % v) if isinstance(v := get(c), float) else v for c in cols])
        self._rows.clear()
        if self._last_t_s - self._last_flush_s >= self.FLUSH_S:
            self._last_flush_s = self._last_t_s
            self._flush_files()

    def flush(self) -> None:
        """Write the queued rows and flush both files to the OS."""
        if self._rows:
            self.drain()
        self._flush_files()

    def _flush_files(self) -> None:
        self._tlog.flush()
        self._csv_file.flush()

    def write_text(self, name: str, text: str) -> None:
        (self.dir / name).write_text(text)

    def close(self) -> None:
        self.flush()
        self._tlog.close()
        self._csv_file.close()
