"""Every broken mission of the corpus, through the real command line: exit status 2, one
clear message naming the file, the key and the reason, nothing armed, no process started."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from procs import ROOT

BAD = Path(__file__).resolve().parent / "missions_bad"


def _index():
    rows = []
    for line in (BAD / "index.tsv").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, key, reason = line.split("\t")
            rows.append((name, key, reason))
    return rows


def _sitl_running(mission_name: str) -> bool:
    """Is a vehicle process flying this mission file? (other tests may run their own)"""
    stem = Path(mission_name).stem        # the embedded SITL's files live in a gcs-<stem>-* folder
    out = subprocess.run(["pgrep", "-f", f"m sitl run.*gcs-{stem}-"], capture_output=True, text=True).stdout
    return bool(out.split())


@pytest.mark.parametrize("name,key,reason", _index())
def test_broken_mission_is_refused_before_anything_starts(tmp_path, name, key, reason):
    log_dir = tmp_path / "log"
    proc = subprocess.run([sys.executable, "-m", "gcs", "run", "--mission", str(BAD / name), "--lockstep",
                           "--no-dashboard", "--summary-json", str(tmp_path / "s.json"), "--log-dir", str(log_dir)],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr                      # one message, no traceback
    assert name in lines[0] and key in lines[0] and reason in lines[0], lines[0]
    assert proc.stdout == ""                                 # nothing flew, nothing armed
    assert not (tmp_path / "s.json").exists() and not log_dir.exists()
    assert not _sitl_running(name)                           # no vehicle process was started


def test_bad_inject_spec_is_bad_input(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "gcs", "run", "--mission", str(ROOT / "missions" / "hover.yaml"),
                           "--inject", "mocap_dropout@soon", "--no-dashboard"], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and "--inject" in proc.stderr and "KIND@[liftoff+]START" in proc.stderr


def test_unreadable_signing_key_is_bad_input(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "gcs", "run", "--mission", str(ROOT / "missions" / "hover.yaml"),
                           "--signing-key", str(tmp_path / "missing.key"), "--no-dashboard"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "missing.key" in proc.stderr
