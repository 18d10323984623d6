"""Garbage on every socket during a lockstep slope60 flight: at least 100,000 datagrams at each
of the ground station's MAVLink, mocap and lockstep ports and at the vehicle's port. Nothing
crashes, nothing is acted on, and the flight ends as it does without the fuzz."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading

import pytest

from fuzzer import fuzz
from procs import IDEAL, MISSIONS, ROOT, run_gcs

pytestmark = pytest.mark.integration
PER_TARGET = 100_000


def test_flight_survives_100k_datagrams_per_process(tmp_path):
    clean_dir = tmp_path / "clean"
    clean_dir.mkdir()
    code, clean, log = run_gcs(clean_dir, MISSIONS / "slope60.yaml", "--lockstep", *IDEAL, "--seed", "3")
    assert code == 0 and clean["outcome"] == "bonded", log

    cmd = [sys.executable, "-m", "gcs", "run", "--mission", str(MISSIONS / "slope60.yaml"), "--lockstep", *IDEAL,
           "--seed", "3", "--no-dashboard", "--summary-json", str(tmp_path / "summary.json"),
           "--log-dir", str(tmp_path / "log")]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    targets = None
    lines = []
    for line in proc.stdout:
        lines.append(line)
        m = re.search(r"\[gcs\] link 127\.0\.0\.1:(\d+) vehicle 127\.0\.0\.1:(\d+) mocap 127\.0\.0\.1:(\d+)"
                      r" lockstep 127\.0\.0\.1:(\d+)", line)
        if m:
            targets = [("127.0.0.1", int(p)) for p in m.groups()]
            break
    assert targets, "".join(lines)
    result = {}
    t = threading.Thread(target=lambda: result.update(fuzz(targets, PER_TARGET, seconds=6.0, seed=3)))
    t.start()
    rest = proc.communicate(timeout=400)[0]
    t.join()
    assert result["total"] >= 4 * PER_TARGET
    assert proc.returncode == 0, "".join(lines) + rest
    s = json.loads((tmp_path / "summary.json").read_text())
    truth = s["sitl_truth"]
    # it ended as it would have
    assert s["outcome"] == clean["outcome"] == "bonded"
    assert [p["name"] for p in s["phases"]] == [p["name"] for p in clean["phases"]]
    # A flood can overflow a socket buffer and cost a real datagram (a command is then retried),
    # so the flight is the same flight, not necessarily the same bits: same bond, same place.
    td, td0 = truth["touchdown"], clean["sitl_truth"]["touchdown"]
    assert abs(td["pos_pad_m"][0] - td0["pos_pad_m"][0]) < 0.05 and abs(td["pos_pad_m"][1] - td0["pos_pad_m"][1]) < 0.05
    assert abs(td["normal_speed_m_s"] - td0["normal_speed_m_s"]) < 0.1
    # and the garbage was seen, counted and not acted on
    assert truth["bad_packets"] > 10_000 and s["link"]["bad_packets"] > 10_000 and s["mocap"]["bad"] > 10_000
    assert truth["rejected_setpoints"] > 0
    assert s["link"]["foreign"] > 0
    # the lockstep channel: garbage counted, forged frames from another address ignored (one at
    # t = 1000 s would have moved the ground station's clock there; a lost command's retries
    # may make the flight a few seconds longer)
    assert s["lockstep"]["bad"] > 10_000 and s["lockstep"]["foreign"] > 0
    assert s["sim_time_s"] < 100.0
    assert truth["handler_errors"] == 0
