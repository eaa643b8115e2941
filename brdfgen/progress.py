"""Progress bars for brdfgen's long work (table and LUT bakes, environment previews, Monte
Carlo references, figure grids, the accuracy benchmark), on tqdm.

tqdm is the field's standard progress meter for Python: one small pure-Python package
with no dependencies, rate and ETA estimation, in-place redraws, and ``disable=None`` --
silent when the stream is not a terminal, so CI logs and pipes stay clean.  (rich, also
installed through pyvista, draws nicer bars, but it is a whole console/markup layer and
still prints its final bar into a pipe.)

:class:`Progress` keeps the interface of the bar brdfgen had before (``update(done)``
with the absolute amount done, ``close()``), so callers need not change; it is also a
``callback(done, total)`` for the bakers and a context manager.
"""

from __future__ import annotations

import sys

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
    """12.3M, 4.1k, 950 (for messages; the bars format their own counts)."""
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if n >= scale:
            return f"{n / scale:.1f}{suffix}"
    return f"{int(n)}"


class Progress:
    """bar = Progress(total, label); bar.update(done); bar.close().

    total, done: units of work (e.g. table cells; ``unit`` names them).  Nothing is shown
    for the first ``delay`` seconds (short work prints nothing), nor when ``enabled`` is
    False, nor when ``stream`` (default stderr) is not a terminal.  On a terminal the bar
    redraws at most every ``interval`` seconds and shows the rate and the ETA; work
    reported done by the first :meth:`update` (a resumed bake) counts as done but not in
    the rate.  ``log_every`` and ``clock`` are accepted for callers of the earlier bar,
    which printed a line every ``log_every`` of the work off a terminal; tqdm keeps its own
    clock, and off a terminal a bar now stays silent.
    """

    def __init__(self, total: int | None, label: str, unit: str = "cells",
                 enabled: bool = True, stream=None, delay: float = 2.0,
                 interval: float = 0.25, log_every: float = 0.1, clock=None):
        from tqdm import tqdm
        self.label = label
        self.unit = unit
        self.enabled = bool(enabled)
        self.total = max(int(total), 1) if total is not None else None
        self.done = 0
        self._started = False
        # SI prefixes (12.3M cells) for the big counts of cells; small counts as they are
        self._bar = tqdm(total=self.total, desc=label, unit=unit, unit_scale=unit == "cells",
                         file=stream if stream is not None else sys.stderr,
                         disable=None if self.enabled else True, delay=delay,
                         mininterval=interval, leave=True, dynamic_ncols=True)

    @property
    def shown(self) -> bool:
        """Whether the bar writes anything (enabled, and the stream is a terminal)."""
        return not self._bar.disable

    def set_total(self, total: int) -> None:
        self.total = max(int(total), 1)
        self._bar.total = self.total

    def update(self, done: int) -> None:
        """Report the absolute amount of work done so far."""
        done = int(done)
        if not self._started:
            self._started = True
            if done > 0:
                # resumed work: done already, but not part of this run's rate
                self._bar.initial = self._bar.n = self._bar.last_print_n = done
                self.done = done
                return
        if done > self.done:
            self._bar.update(done - self.done)
        self.done = max(self.done, done)

    def add_total(self, n: int) -> None:
        """More work became known (e.g. a second panel of a preview)."""
        self.set_total((self.total or 0) + int(n))

    def advance(self, n: int = 1) -> None:
        """Report n more units done."""
        self._started = True
        self.update(self.done + int(n))

    def __call__(self, done: int, total: int | None = None) -> None:
        """The ``progress(done, total)`` callback of the bakers."""
        if total is not None and total != self.total:
            self.set_total(total)
        self._started = True        # a callback's first report is work of this run
        self.update(done)

    def log(self, fn, *args, **kwargs):
        """Call fn (e.g. print) with the bar cleared and redraw it afterwards."""
        with self._bar.external_write_mode():
            return fn(*args, **kwargs)

    def close(self) -> None:
        """End the bar (its last line, with the total time, stays if anything was shown)."""
        self._bar.close()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
