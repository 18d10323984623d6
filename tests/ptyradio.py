"""A serial radio pair made of two pseudo-terminals: what one end's program writes, the other's
reads, at a serial line's rate if asked (tests/test_links.py; by hand, for a flight over it).

    python tests/ptyradio.py --baud 57600
    # prints the two devices, e.g. /dev/pts/5 /dev/pts/6, and relays until Ctrl-C:
    sitl run --mavlink /dev/pts/6:57600 ...   and   gcs run --connect /dev/pts/5:57600 ...

A pseudo-terminal ignores its baud rate, so a line's rate is emulated here: each direction
takes bytes off the sending end no faster than ``baud / 10`` a second (8N1), as a UART would.
What the sender writes meanwhile waits in its kernel's buffer, and once that is full its
writes fail (``contract.links`` then drops whole frames): the two costs of a slow line, latency
and loss, as on the bench. ``garbage(direction, data) -> data`` may rewrite what passes (line
noise).
"""
from __future__ import annotations

import os
import select
import threading
import time
import tty

BURST_BYTES = 64          # a UART's FIFO, about: what one pass may move at once


class PtyRadio:
    def __init__(self, baud: int | None = None, garbage=None):
        self.baud = baud
        self.garbage = garbage
        self._ends = []
        for _ in range(2):
            master, slave = os.openpty()
            tty.setraw(slave)          # no echo, no line editing, before either program opens it
            os.set_blocking(master, False)
            self._ends.append((master, slave, os.ttyname(slave)))
        self.a, self.b = self._ends[0][2], self._ends[1][2]
        self.moved = [0, 0]               # bytes a->b, b->a
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._relay, daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        src = [self._ends[0][0], self._ends[1][0]]
        rate = None if self.baud is None else self.baud / 10.0
        budget, last = [0.0, 0.0], time.monotonic()
        while not self._stop.is_set():
            if rate is None:
                try:
                    ready, _, _ = select.select(src, [], [], 0.05)
                except (OSError, ValueError):
                    return
            else:
                time.sleep(0.002)      # a UART moves bytes whether or not anyone looks
                ready = src
            now = time.monotonic()
            for d in (0, 1):
                if rate is not None:
                    budget[d] = min(BURST_BYTES, budget[d] + rate * (now - last))
                if src[d] not in ready or (rate is not None and budget[d] < 1.0):
                    continue
                try:
                    data = os.read(src[d], 4096 if rate is None else int(budget[d]))
                except OSError:        # EAGAIN: nothing to send; EIO: nobody has that end open
                    continue
                if rate is not None:
                    budget[d] -= len(data)
                if self.garbage is not None:
                    data = self.garbage(d, data)
                self._write(src[1 - d], data)
                self.moved[d] += len(data)
            last = now

    @staticmethod
    def _write(fd: int, data: bytes) -> None:
        while data:
            try:
                data = data[os.write(fd, data):]
            except BlockingIOError:
                time.sleep(0.001)
            except OSError:
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        for master, slave, _ in self._ends:
            os.close(master)
            os.close(slave)


if __name__ == "__main__":
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baud", type=int, default=None, help="emulated line rate (default: as fast as the pty)")
    args = ap.parse_args()
    radio = PtyRadio(args.baud)
    print(radio.a, radio.b, flush=True)
    try:
        while True:
            time.sleep(5)
            print(f"moved a->b {radio.moved[0]} B, b->a {radio.moved[1]} B", flush=True)
    except KeyboardInterrupt:
        radio.close()
