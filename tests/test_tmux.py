"""The live dashboard in a real terminal (tmux): at the default 80x24 and at 120x40 the phases
change on screen with the key help and the health lines, `a` aborts, and when the flight ends
its report stays on screen."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time

import pytest

from procs import IDEAL, MISSIONS, ROOT

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux not installed (.ci/run installs it)")]


def _tmux(session: str, *args: str) -> str:
    return subprocess.run(["tmux", "-L", session, *args], capture_output=True, text=True).stdout


@pytest.mark.parametrize("width, height", [(80, 24), (120, 40)])
def test_dashboard_shows_phases_and_a_aborts(tmp_path, width, height):
    session = f"gcs-test-{width}-{int(time.time() * 1000) % 10**8}"
    summary = tmp_path / "summary.json"
    cmd = (f"cd {ROOT} && env -u COLUMNS -u LINES {sys.executable} -m gcs run --mission {MISSIONS / 'slope60.yaml'} --lockstep {' '.join(IDEAL)} "
           f"--summary-json {summary} --log-dir {tmp_path / 'log'}; sleep 30")
    # a private server (-L) so the size is ours, whatever else runs tmux on this machine
    subprocess.run(["tmux", "-L", session, "-f", "/dev/null", "new-session", "-d", "-s", session,
                    "-x", str(width), "-y", str(height), cmd], check=True)
    try:
        seen, deadline = [], time.monotonic() + 120
        while time.monotonic() < deadline and "HOVER" not in seen:
            screen = _tmux(session, "capture-pane", "-t", session, "-p")
            for phase in ("PREFLIGHT", "ARM", "SPOOL_UP", "TAKEOFF", "HOVER"):
                if f"│ {phase} " in screen and phase not in seen:
                    seen.append(phase)
            time.sleep(0.05)
        assert "HOVER" in seen and len(seen) >= 3, seen        # the header's phase changed on screen
        assert "a: abort now" in screen and "q: abort, then quit once safe" in screen and "abort: none" in screen
        assert re.search(r"link +ok", screen) and re.search(r"mocap +ok", screen), screen
        assert "margin" in screen and "…" not in screen.replace("… ", ""), screen   # nothing cut
        size = _tmux(session, "display", "-p", "-t", session, "#{pane_width}x#{pane_height}").strip()
        assert size == f"{width}x{height}", size
        subprocess.run(["tmux", "-L", session, "send-keys", "-t", session, "a"], check=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not summary.exists():
            time.sleep(0.2)
        s = json.loads(summary.read_text())
        assert s["abort_reason"] == "operator"
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and "logs: " not in screen:
            time.sleep(0.2)
            screen = _tmux(session, "capture-pane", "-t", session, "-p")
        # the dashboard has closed; its report stays on screen
        assert "outcome: aborted (reason operator)" in screen and "failsafes: none" in screen, screen
        assert f"logs: {tmp_path / 'log'}" in " ".join(screen.split()), screen     # wrapped at words
        names = [p["name"] for p in s["phases"]]
        assert "APPROACH" not in names and names[-3:] == ["LAND", "DISARM", "DONE"]
        assert s["outcome"] == "aborted"
    finally:
        subprocess.run(["tmux", "-L", session, "kill-server"], capture_output=True)
