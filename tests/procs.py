"""Run the real command-line programs as separate processes (integration tests)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
# The first round's idealised helicopter (worlds/ideal.yaml): the flights that test something
# other than the landing itself (faults, logs, plots, signing, the dashboard) fly it until the
# robust-landing issue makes the flare land the truer default helicopter.
IDEAL = ("--world", str(ROOT / "worlds" / "ideal.yaml"))


def run_gcs(tmp_path: Path, mission: Path | str, *extra: str, timeout: float = 240.0) -> tuple[int, dict | None, str]:
    """``gcs run --mission M --no-dashboard --summary-json ... EXTRA`` as a real process."""
    summary = tmp_path / "summary.json"
    if summary.exists():
        summary.unlink()
    cmd = [sys.executable, "-m", "gcs", "run", "--mission", str(mission), "--no-dashboard",
           "--summary-json", str(summary), "--log-dir", str(tmp_path / "log"), *extra]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env)
    data = json.loads(summary.read_text()) if summary.exists() else None
    return proc.returncode, data, proc.stdout + proc.stderr
