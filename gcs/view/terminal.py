"""The operator's terminal: the live rich dashboard and the keys (a: abort now, q: abort, then
quit once safe). The only module that touches the tty. Rendering runs in a separate
process fed the latest snapshot through a one-slot queue (a stale snapshot is dropped, never
waited for), so neither rendering nor a slow terminal can hold the control loop's GIL or
delay a tick (docs/performance.md has the measured tick times with and without it)."""
from __future__ import annotations

import os
import select
import sys
import termios
import tty

from rich.console import Console
from rich.live import Live

from gcs.view.dashboard import Snapshot, render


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


def _render_process(queue, refresh_hz: float) -> None:
    """Child process: own the screen, draw the newest snapshot, exit on None."""
    import queue as queue_mod
    latest = _Latest()
    with Live(latest, console=Console(), screen=True, auto_refresh=True, refresh_per_second=refresh_hz,
              redirect_stdout=False, redirect_stderr=False):
        while True:
            try:
                snap = queue.get(timeout=1.0)
            except queue_mod.Empty:
                continue
            if snap is None:
                return
            latest.snapshot = snap


class LiveDashboard:
    REFRESH_HZ = 12

    def __init__(self):
        import multiprocessing as mp
        ctx = mp.get_context("spawn")
        self._queue = ctx.Queue(maxsize=1)
        self._proc = ctx.Process(target=_render_process, args=(self._queue, self.REFRESH_HZ), daemon=True)
        self._proc.start()

    def show(self, snapshot: Snapshot) -> None:
        """Hand over the newest snapshot; never blocks (a full slot means one is still waiting)."""
        import queue as queue_mod
        try:
            self._queue.put_nowait(snapshot)
        except queue_mod.Full:
            try:
                self._queue.get_nowait()
                self._queue.put_nowait(snapshot)
            except (queue_mod.Empty, queue_mod.Full):
                pass

    def close(self) -> None:
        import queue as queue_mod
        try:
            while True:
                self._queue.get_nowait()
        except queue_mod.Empty:
            pass
        try:
            self._queue.put(None, timeout=1.0)
        except queue_mod.Full:
            pass
        self._proc.join(timeout=3.0)
        if self._proc.is_alive():
            self._proc.terminate()


def interactive() -> bool:
    return sys.stdout.isatty() and sys.stdin.isatty()
