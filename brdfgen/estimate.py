"""What a bake will cost, known before it starts: exact counts, estimated time.

Table specs (:meth:`brdfgen.tables.spec.TableSpec.estimate`) and LUT specs
(:meth:`brdfgen.lut.spec.LUTSpec.estimate`) return a :class:`BakeEstimate`: the cell
count and the data's bytes as exact integers (Python's, which do not wrap), and the bake
time estimated from rate constants measured on the reference machine (2-core PoCL CPU
device; ``scripts/calibrate_estimates.py`` measures them and prints measured against
estimated).  The time is a guide for plans and refusals, good to a factor of about two
on other machines of that class; the counts are exact and are what the limits check.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BakeEstimate", "format_bytes", "format_seconds"]


@dataclass(frozen=True)
class BakeEstimate:
    """cells: values per channel; bytes: the data's bytes in the output file (header and
    sidecar not included); work: the count the time is estimated from (cells for a
    table, quadrature nodes for a LUT); seconds: estimated wall time; basis: how."""

    cells: int
    bytes: int
    work: int
    seconds: float
    basis: str

    def describe(self) -> str:
        """E.g. ``"262,440,000 cells, 2.9 GiB, about 8.8 s"``."""
        return (f"{self.cells:,} cells, {format_bytes(self.bytes)}, about "
                f"{format_seconds(self.seconds)}")


def format_bytes(n: int) -> str:
    """Bytes in binary units: ``"512 B"``, ``"48.3 MiB"``, ``"2.9 GiB"``."""
    for scale, unit in ((1 << 50, "PiB"), (1 << 40, "TiB"), (1 << 30, "GiB"),
                        (1 << 20, "MiB"), (1 << 10, "KiB")):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} B"


def format_seconds(s: float) -> str:
    """A duration for people: ``"0.4 s"``, ``"12 s"``, ``"3.5 min"``, ``"2.1 h"``,
    ``"4.0 days"``."""
    if s < 10:
        return f"{s:.1f} s"
    if s < 90:
        return f"{s:.0f} s"
    if s < 90 * 60:
        return f"{s / 60:.1f} min"
    if s < 48 * 3600:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.1f} days"
