"""The refracted lobes' row path (kernels/refracted_rows.h) against the per-cell path on the
standard three-interface stack: agreement and the kernels' time per cell.

    .venv/bin/python scripts/refracted_rows_check.py [--rows N] [--resolution 45 90 45 90]

Bakes N random rows of the table (the defaults, ModelOptions()) through both evaluations
in float32 and float64 and prints the largest relative differences where the float64
per-cell value exceeds 1e-6 of its maximum; then times each kernel alone beside
PAPER_DEFAULTS' row kernel: 2·10⁶ cells in 8 launches of whole rows spread evenly over the
table (θh from 0 to 90°: the share of cells below the surface, which the refracted row
kernel leaves out, grows with θh), after a warm-up launch.
Run from the checkout (examples/scene.toml is read relative to the current folder).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from brdfgen import Material  # noqa: E402
from brdfgen.cl.runtime import get_runtime  # noqa: E402
from brdfgen.options import PAPER_DEFAULTS, ModelOptions  # noqa: E402
from brdfgen.tables import table_spec  # noqa: E402
from brdfgen.tables.kernel import TableKernel  # noqa: E402


def bake_rows(rt, material, spec, options, precision, evaluation, starts, n3):
    """(len(starts), 3, n3) values of the rows starting at the flat cells ``starts``."""
    import pyopencl as cl
    dtype = np.dtype(precision)
    tk = TableKernel(rt, material, spec, options, precision, lobe_cache_nodes=4096,
                     evaluation=evaluation)
    bufs = [cl.Buffer(rt.context, cl.mem_flags.READ_WRITE, dtype.itemsize * tk.capacity(n3))
            for _ in range(3)]
    out = np.empty((len(starts), 3, n3))
    host = np.empty(tk.capacity(n3), dtype)
    for i, s in enumerate(starts):
        off = tk.enqueue(int(s), n3, bufs)
        for c, b in enumerate(bufs):
            cl.enqueue_copy(rt.queue, host, b)
            out[i, c] = host[off:off + n3]
    return out


def kernel_seconds_per_cell(rt, material, spec, options, evaluation, n, launches=8):
    """Seconds per cell of the kernel alone: n cells in ``launches`` launches of whole
    rows starting evenly over the table."""
    import pyopencl as cl
    tk = TableKernel(rt, material, spec, options, "float32", lobe_cache_nodes=4096,
                     evaluation=evaluation)
    row = int(spec.logical_sizes()[3])
    each = max(n // launches // row, 1) * row
    starts = [int(s) // row * row for s in np.linspace(0, spec.n_cells - each, launches)]
    bufs = [cl.Buffer(rt.context, cl.mem_flags.READ_WRITE, 4 * tk.capacity(each))
            for _ in range(3)]
    tk.enqueue(starts[0], each, bufs)
    rt.queue.finish()
    t = time.perf_counter()
    for s in starts:
        tk.enqueue(s, each, bufs)
    rt.queue.finish()
    return (time.perf_counter() - t) / (each * len(starts))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=4000)
    ap.add_argument("--resolution", type=int, nargs=4, default=[45, 90, 45, 90])
    args = ap.parse_args(argv)
    rt = get_runtime()
    material = Material.from_toml("examples/scene.toml", "double_coated_brushed_gold")
    options = ModelOptions()
    spec = table_spec(material, tuple(args.resolution), options=options, format="merl4d")
    n3 = int(spec.logical_sizes()[3])
    rng = np.random.default_rng(1)
    starts = np.sort(rng.choice(spec.n_cells // n3, min(args.rows, spec.n_cells // n3),
                                replace=False)) * n3
    r32, c32, r64, c64 = (bake_rows(rt, material, spec, options, p, e, starts, n3)
                          for p, e in (("float32", "rows"), ("float32", "cells"),
                                       ("float64", "rows"), ("float64", "cells")))
    ok = c64 >= 0
    big = ok & (c64 > 1e-6 * c64[ok].max())
    assert np.array_equal(r32 < 0, c32 < 0) and np.array_equal(r64 < 0, c64 < 0)

    def rel(a, b):
        return np.max(np.abs(a - b)[big] / np.abs(b)[big])

    print(f"{len(starts)} rows of {spec.describe()}: {ok.sum()} cells with a value, "
          f"{big.sum()} above 1e-6 of the maximum; max relative difference")
    print(f"  float64 rows  vs float64 cells  {rel(r64, c64):.2e}")
    print(f"  float32 rows  vs float64 cells  {rel(r32, c64):.2e}")
    print(f"  float32 cells vs float64 cells  {rel(c32, c64):.2e}")
    print(f"  float32 rows  vs float32 cells  {rel(r32, c32):.2e}")
    n = min(spec.n_cells, 2_000_000)
    print(f"kernel alone, float32, {n} cells: ns per cell")
    for name, o, e in (("PAPER_DEFAULTS rows", PAPER_DEFAULTS, "auto"),
                       ("defaults refracted rows", options, "rows"),
                       ("defaults per cell", options, "cells")):
        o_spec = table_spec(material, tuple(args.resolution), options=o, format="merl4d")
        print(f"  {name:24s} {1e9 * kernel_seconds_per_cell(rt, material, o_spec, o, e, n):8.1f}")


if __name__ == "__main__":
    main()
