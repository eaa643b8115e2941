"""A dependency-free progress bar with ETA, on stderr, for work longer than a few seconds.

Silent for the first ``delay`` seconds (short bakes print nothing); then, on a terminal, one
line redrawn in place at most ``interval`` times per second; elsewhere (CI logs, pipes) a
new line every ``log_every`` of the work so logs stay short.  The ETA extrapolates the rate
of the work done in this run (resumed work is counted as done but not in the rate).
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress", "format_duration", "format_count"]


def format_duration(seconds: float) -> str:
    """1.2 s, 47 s, 3 min 05 s, 1 h 02 min."""
    if seconds < 10:
        return f"{seconds:.1f} s"
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


def format_count(n: float) -> str:
    """12.3M, 4.1k, 950."""
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if n >= scale:
            return f"{n / scale:.1f}{suffix}"
    return f"{int(n)}"


class Progress:
    """progress = Progress(total, label); progress.update(done); progress.close().

    total, done: units of work (e.g. table cells).  enabled=False silences it.
    """

    def __init__(self, total: int, label: str, unit: str = "cells", enabled: bool = True,
                 stream=None, delay: float = 2.0, interval: float = 0.25,
                 log_every: float = 0.1, clock=time.monotonic):
        self.total = max(int(total), 1)
        self.label = label
        self.unit = unit
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.delay, self.interval, self.log_every = delay, interval, log_every
        self.clock = clock
        self.t0 = clock()
        self.start_done = None
        self.done = 0
        self.shown = False
        self.last_draw = -1e9
        self.last_logged = -1.0
        self.final_shown = False
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def line(self, now: float) -> str:
        frac = min(self.done / self.total, 1.0)
        width = 24
        bar = "#" * int(frac * width) + "." * (width - int(frac * width))
        elapsed = now - self.t0
        new = self.done - (self.start_done or 0)
        if 0 < new and self.done < self.total:
            eta = f", ETA {format_duration(elapsed / new * (self.total - self.done))}"
        else:
            eta = ""
        return (f"{self.label} [{bar}] {100 * frac:5.1f}% {format_count(self.done)}/"
                f"{format_count(self.total)} {self.unit}, {format_duration(elapsed)}{eta}")

    def update(self, done: int) -> None:
        if self.start_done is None:
            self.start_done = done   # the first report: work already done (resumed)
        self.done = done
        if not self.enabled:
            return
        now = self.clock()
        if now - self.t0 < self.delay:
            return
        if self.tty:
            if now - self.last_draw >= self.interval:
                self.stream.write("\r" + self.line(now) + "\x1b[K")
                self.stream.flush()
                self.last_draw = now
                self.shown = True
        else:
            step = int(self.done / self.total / self.log_every)
            if step > self.last_logged:
                self.stream.write(self.line(now) + "\n")
                self.stream.flush()
                self.last_logged = step
                self.shown = True
                self.final_shown = self.done >= self.total

    def close(self) -> None:
        """Final line (only if anything was shown): the total time."""
        if not (self.enabled and self.shown) or self.final_shown:
            return
        now = self.clock()
        self.done = self.total if self.done >= self.total else self.done
        end = "\x1b[K\n" if self.tty else "\n"
        self.stream.write(("\r" if self.tty else "") + self.line(now) + end)
        self.stream.flush()
