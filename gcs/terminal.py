"""The operator's terminal: the live rich dashboard and the keys (a: abort now, q: abort, then
quit once safe). The only module that touches the tty. Rendering runs in rich.live's own
refresh thread from the latest snapshot, so a slow terminal never delays a control tick
(docs/performance.md has the measured tick times with and without the dashboard)."""
from __future__ import annotations

import os
import select
import sys
import termios
import tty

from rich.console import Console
from rich.live import Live

from gcs.dashboard import Snapshot, render


class Keyboard:
    """Non-blocking single keys from a real terminal (cbreak mode, restored on close)."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stdin
        self.fd = self.stream.fileno()
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        self.abort = False
        self.quit = False

    def fileno(self) -> int:
        return self.fd

    def poll(self) -> None:
        while select.select([self.fd], [], [], 0)[0]:
            ch = os.read(self.fd, 1).decode(errors="ignore").lower()
            if not ch:
                break
            if ch == "a":
                self.abort = True
            elif ch == "q":
                self.abort = self.quit = True

    def abort_requested(self) -> bool:
        self.poll()
        return self.abort

    def quit_requested(self) -> bool:
        return self.quit

    def close(self) -> None:
        termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)


class _Latest:
    """A renderable that always draws the newest snapshot (read by rich's refresh thread)."""

    def __init__(self):
        self.snapshot: Snapshot | None = None

    def __rich__(self):
        return render(self.snapshot) if self.snapshot is not None else ""


class LiveDashboard:
    REFRESH_HZ = 12

    def __init__(self):
        self._latest = _Latest()
        self._live = Live(self._latest, console=Console(), screen=True, auto_refresh=True,
                          refresh_per_second=self.REFRESH_HZ, redirect_stdout=False, redirect_stderr=False)
        self._live.start()

    def show(self, snapshot: Snapshot) -> None:
        self._latest.snapshot = snapshot

    def close(self) -> None:
        self._live.stop()


def interactive() -> bool:
    return sys.stdout.isatty() and sys.stdin.isatty()
