#!/usr/bin/env python3
"""Work-group sizes of the statistical lobes' table kernels, timed side by side in one
process: ``bake_table_rows`` (one work item a row; a Rusinkiewicz table with
PAPER_DEFAULTS, the statistical lobes driven by |wi·h|) and ``bake_table`` (one work item a
cell; the same stack with the view-driven recursion, which has no rows), each with the
driver's choice of local size against explicit ones.

Usage (from the repository root)::

    PYTHONPATH=$PWD .venv/bin/python scripts/table_kernels_group.py \\
        [--row-cells 2000000] [--cell-cells 262144] [--rounds 10] [--groups 8 16 32 64]

The table is ``double_coated_brushed_gold`` (examples/scene.toml) at 45×90×45×90, the
launches 8 chunks spread evenly over it, as brdfgen/tables/kernel.py TableKernel.enqueue
issues them.  The variants run interleaved, round after round (A B C … A B C …); each
one's fastest and median round are printed as ns per cell and as the ratio of the
driver's time to it (> 1: faster than the driver), with whether its values are
bit-identical to the driver's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from brdfgen import Material
from brdfgen.cl.runtime import get_runtime
from brdfgen.lut import model_luts
from brdfgen.model import TABLE_LOBE_CACHE_NODES
from brdfgen.options import PAPER_DEFAULTS, ModelOptions
from brdfgen.tables import table_spec
from brdfgen.tables.kernel import TableKernel

ROOT = Path(__file__).resolve().parents[1]


def _case(rt, material, options, evaluation, cells):
    """(TableKernel, chunk starts, chunk cells, output buffers) of one kernel."""
    import pyopencl as cl
    spec = table_spec(material, (45, 90, 45, 90), options=options, format="merl4d")
    tk = TableKernel(rt, material, spec, options, "float32", model_luts(options, material),
                     lobe_cache_nodes=TABLE_LOBE_CACHE_NODES, evaluation=evaluation)
    each = tk.chunk_cells(max(cells // 8, 1))
    starts = [int(s) - int(s) % tk.row for s in np.linspace(0, spec.n_cells - each, 8)]
    bufs = [cl.Buffer(rt.context, cl.mem_flags.READ_WRITE, 4 * tk.capacity(each))
            for _ in range(3)]
    return tk, starts, each, bufs


def _values(rt, tk, each, bufs):
    import pyopencl as cl
    out = np.empty((3, tk.capacity(each)), np.float32)
    for c in range(3):
        cl.enqueue_copy(rt.queue, out[c], bufs[c])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--row-cells", type=int, default=2_000_000,
                    help="cells per round, row kernel")
    ap.add_argument("--cell-cells", type=int, default=262_144,
                    help="cells per round, per-cell kernel")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--groups", type=int, nargs="+", default=[8, 16, 32, 64])
    args = ap.parse_args()
    rt = get_runtime()
    material = Material.from_toml(ROOT / "examples" / "scene.toml",
                                  "double_coated_brushed_gold")
    cases = {"bake_table_rows": _case(rt, material, PAPER_DEFAULTS, "rows", args.row_cells),
             "bake_table": _case(rt, material, ModelOptions(**{**PAPER_DEFAULTS.to_dict(), "cosine": "view"}), "cells",
                                 args.cell_cells)}
    variants = [None] + list(args.groups)
    print(f"device: {rt.name}; {args.rounds} interleaved rounds")
    for name, (tk, starts, each, bufs) in cases.items():
        times = {g: [] for g in variants}
        values = {}
        for r in range(args.rounds + 1):
            for g in variants:
                tk.group = g
                t0 = time.perf_counter()
                for s in starts:
                    tk.enqueue(s, each, bufs)
                rt.queue.finish()
                if r == 0:              # warm-up (compiles each local size); values kept
                    values[g] = _values(rt, tk, each, bufs)
                else:
                    times[g].append(time.perf_counter() - t0)
        n = len(starts) * each
        base = np.median(times[None])
        print(f"{name} ({n} cells a round)")
        for g in variants:
            best, med = min(times[g]), np.median(times[g])
            same = values[g].tobytes() == values[None].tobytes()
            print(f"  local {'driver' if g is None else g:>6}: {best * 1e9 / n:7.2f} ns/cell "
                  f"best, {med * 1e9 / n:7.2f} median, driver/this {base / med:5.3f} "
                  f"(median), bit-identical {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
