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


def run_gcs(tmp_path: Path, mission: Path | str, *extra: str, timeout: float = 240.0,
            during=None) -> tuple[int, dict | None, str]:
    """``gcs run --mission M --no-dashboard --summary-json ... EXTRA`` as a real process.
    ``during(proc)``, if given, runs in a thread while the flight does (``proc``: its Popen)."""
    summary = tmp_path / "summary.json"
    if summary.exists():
        summary.unlink()
    cmd = [sys.executable, "-m", "gcs", "run", "--mission", str(mission), "--no-dashboard",
           "--summary-json", str(summary), "--log-dir", str(tmp_path / "log"), *extra]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    if during is None:
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env)
        out, code = proc.stdout + proc.stderr, proc.returncode
    else:
        import threading
        with subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              env=env) as proc:
            th = threading.Thread(target=during, args=(proc,), daemon=True)
            th.start()
            out, _ = proc.communicate(timeout=timeout)
            th.join(timeout=30)
            code = proc.returncode
    data = json.loads(summary.read_text()) if summary.exists() else None
    return code, data, out


def children(pid: int) -> list[int]:
    """The process ids of ``pid``'s children (Linux)."""
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []
