"""Run the real command-line programs as separate processes (integration tests)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
# The world the fault, log, plot, signing and dashboard flights fly: the default one (the truer
# helicopter, noise-free mocap, seed 0), since the flare lands it (issue 11). worlds/ideal.yaml
# is the first round's helicopter, which the identified vehicle file no longer describes.
IDEAL: tuple[str, ...] = ()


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
