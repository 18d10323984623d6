"""gcs plot and gcs replay on a recorded lockstep slope60 flight."""
from __future__ import annotations

import subprocess
import sys

import pytest

from procs import IDEAL, MISSIONS, ROOT, run_gcs

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    d = tmp_path_factory.mktemp("slope60")
    code, s, log = run_gcs(d, MISSIONS / "slope60.yaml", "--lockstep", *IDEAL)
    assert code == 0 and s["outcome"] == "bonded", log
    return d / "log", s


def test_plot_writes_the_papers_three_figures(flight, tmp_path):
    log_dir, _ = flight
    out = subprocess.run([sys.executable, "-m", "gcs", "plot", str(log_dir), "--out", str(tmp_path)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for name in ("trajectory.png", "attitude.png", "position.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name


def test_plot_side_view_draws_a_segment_every_60_ms_up_to_the_bond(flight):
    import numpy as np

    from gcs.view.plot import SEGMENT_EVERY_S, _window, load_ticks
    log_dir, s = flight
    d = load_ticks(log_dir)
    t0, t1, starts = _window(d)
    names = [n for _, n in starts]
    assert "APPROACH" in names and "BONDED" in names
    assert t1 - t0 > 1.0
    n_segments = int((t1 - t0) / SEGMENT_EVERY_S)
    assert 20 < n_segments < 200
    pitch_at_end = float(d["pitch_rad"][d["t_s"] <= t1][-1])
    assert abs(np.degrees(pitch_at_end) - 60.0) < 5.0         # the last segments lie along the pad


def test_replay_plays_the_flight_back_in_order(flight):
    log_dir, s = flight
    out = subprocess.run([sys.executable, "-m", "gcs", "replay", str(log_dir), "--speed", "50",
                          "--no-dashboard"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    order = [text.find(f"] {p} ") for p in ("TAKEOFF", "HOVER", "APPROACH")]
    assert all(i >= 0 for i in order) and order == sorted(order)
    assert "outcome bonded" in text.splitlines()[-1]


def test_replay_of_a_missing_log_is_bad_input(tmp_path):
    out = subprocess.run([sys.executable, "-m", "gcs", "replay", str(tmp_path / "nope"), "--no-dashboard"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "nope" in out.stderr
