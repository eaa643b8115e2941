#!/usr/bin/env python3
"""The refracted lobes' row kernel alone (kernels/bake_table.cl bake_table_refracted_rows,
what ``brdfgen bake`` runs for the defaults on Rusinkiewicz tables), timed side by side for
several kernel trees in one process, as scripts/refracted_pairs_kernel.py does for the
pair kernel.

Usage (from the repository root)::

    POCL_MAX_PTHREAD_COUNT=1 PYTHONPATH=$PWD .venv/bin/python \\
        scripts/refracted_rows_kernel.py [--cells 1000000] [--rounds 10] [TREE ...]

TREE: a checkout (or any folder holding ``kernels/``) whose kernels are built and timed;
default: this checkout.  The table (``double_coated_brushed_gold``, 45×90×45×90, the
defaults), its arguments and the launches (8 runs of whole rows spread evenly over the
table, as scripts/refracted_rows_check.py times them) come from this checkout's Python
side; a tree whose kernel reads the direction cache itself (before the tile records,
kernels/refracted_rows.h) gets the cache in their place.  The variants run interleaved,
round after round, and each one's fastest round is kept.  Prints ns per cell and each
tree's largest difference from the first, relative to the largest value.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from brdfgen import Material
from brdfgen.cl.runtime import get_runtime
from brdfgen.lut import model_luts
from brdfgen.model import material_args
from brdfgen.options import ModelOptions
from brdfgen.tables import table_spec
from brdfgen.tables.kernel import REFRACTED_ROW_GROUP, TableKernel, refracted_row_items

ROOT = Path(__file__).resolve().parents[1]


def _kernel(rt, tree: Path):
    """(kernel, whether it takes the tile records) of ``tree``'s bake_table.cl."""
    import pyopencl as cl
    prg, src = rt.build_checkout(tree, "bake_table.cl")
    sig = src[src.index("bake_table_refracted_rows("):]
    sig = sig[:sig.index(")")]
    return cl.Kernel(prg, "bake_table_refracted_rows"), " *restrict tile," in sig


def main() -> int:
    import pyopencl as cl
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=1_000_000, help="cells per round")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("trees", nargs="*", type=Path, default=[ROOT])
    args = ap.parse_args()
    rt = get_runtime()
    material = Material.from_toml(ROOT / "examples" / "scene.toml",
                                  "double_coated_brushed_gold")
    options = ModelOptions()
    spec = table_spec(material, (45, 90, 45, 90), options=options, format="merl4d")
    tk = TableKernel(rt, material, spec, options, "float32", evaluation="rows")
    margs = material_args(material, options, rt, "float32", model_luts(options, material))
    # (…, top_fresnel, tile records, n_nodes, ms): brdfgen/tables/kernel.py
    assert isinstance(tk.fixed[9], cl.Buffer) and int(tk.fixed[10]) == margs.lobe_cache_nodes
    fixed_cache = list(tk.fixed)
    fixed_cache[9] = margs.lobe_cache
    row = int(spec.logical_sizes()[3])
    each = max(args.cells // 8 // row, 1) * row
    starts = [int(s) // row for s in np.linspace(0, spec.n_cells - each, 8)]
    n_rows = each // row
    bufs = [cl.Buffer(rt.context, cl.mem_flags.READ_WRITE, 4 * tk.capacity(each))
            for _ in range(3)]
    kernels = {t: _kernel(rt, t) for t in args.trees}
    times = {t: [] for t in args.trees}
    values = {}

    def launch(kernel, fixed, r0):
        items = refracted_row_items(r0, n_rows, *tk.sizes[1:3])
        items = -(-items // REFRACTED_ROW_GROUP) * REFRACTED_ROW_GROUP
        kernel(rt.queue, (items,), (REFRACTED_ROW_GROUP,), np.uint32(r0), np.uint32(n_rows),
               *fixed, *bufs)

    for r in range(args.rounds + 1):
        for t, (k, has_records) in kernels.items():
            fixed = tk.fixed if has_records else fixed_cache
            t0 = time.perf_counter()
            for s in starts:
                launch(k, fixed, s)
            rt.queue.finish()
            if r == 0:              # the warm-up round; its values are compared
                values[t] = np.stack([np.empty(n_rows * row, np.float32) for _ in range(3)])
                for c in range(3):
                    cl.enqueue_copy(rt.queue, values[t][c], bufs[c])
            else:
                times[t].append(time.perf_counter() - t0)
    ref = values[args.trees[0]]
    for t in args.trees:
        best = min(times[t])
        diff = np.max(np.abs(values[t] - ref)) / np.max(np.abs(ref))
        print(f"{str(t):40s} {best * 1e9 / (8 * each):6.1f} ns/cell  "
              f"max |diff| / max {diff:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
