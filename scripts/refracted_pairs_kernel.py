#!/usr/bin/env python3
"""The refracted lobes' tiled pair kernel alone (kernels/eval_brdf.cl
eval_refracted_pairs_tiled, what ``brdfgen.evaluate`` runs for the defaults), timed side by
side for several kernel trees in one process (docs/performance.md "Per-pair evaluation").

Usage (from the repository root)::

    POCL_MAX_PTHREAD_COUNT=1 PYTHONPATH=$PWD .venv/bin/python \\
        scripts/refracted_pairs_kernel.py [--log2n 15] [--rounds 100] [TREE ...]

TREE: a checkout (or any folder holding ``kernels/``) whose kernels are built and timed;
default: this checkout.  The material (``double_coated_brushed_gold``), its tables and the
pairs come from this checkout's Python side, the pairs already planar float32 on the
device, as the pair kernel reads them; a tree whose kernel takes no ``cap_binds`` argument
(before it existed) is called without it, and one whose kernel takes no ``tile`` records
(kernels/refracted_rows.h "The tile records": before they existed) without them.  The
variants run interleaved, round after round, and each one's fastest round is kept, so a
load spike on a shared machine hits all of them; POCL_MAX_PTHREAD_COUNT=1 keeps PoCL on
one thread (steadier on a loaded machine; ns per pair are then one core's).  Prints ns
per pair and each tree's largest difference from the first, relative to the largest
value.
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import numpy as np

from brdfgen import Material
from brdfgen.bench import random_hemisphere
from brdfgen.cl.runtime import get_runtime
from brdfgen.lut import model_luts
from brdfgen.model import material_args, optical_stack
from brdfgen.options import ModelOptions
from brdfgen.refracted import refracted_cap_binds, refracted_tables

ROOT = Path(__file__).resolve().parents[1]


def _kernel(rt, tree: Path):
    """(kernel, its tile size, whether it takes cap_binds, whether it takes the tile
    records) of ``tree``'s eval_brdf.cl."""
    import pyopencl as cl
    prg, src = rt.build_checkout(tree, "eval_brdf.cl")
    tile = int(re.search(r"#define REFR_ROW_TILE (\d+)",
                         (tree / "kernels" / "refracted_rows.h").read_text()).group(1))
    tiled = src[src.index("eval_refracted_pairs_tiled("):]
    tiled = tiled[:tiled.index(")")]
    return (cl.Kernel(prg, "eval_refracted_pairs_tiled"), tile, "cap_binds" in tiled,
            " *restrict tile," in tiled)


def main() -> int:
    import pyopencl as cl
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log2n", type=int, default=15, help="log2 of the pairs per launch")
    ap.add_argument("--rounds", type=int, default=100)
    ap.add_argument("trees", nargs="*", type=Path, default=[ROOT])
    args = ap.parse_args()
    rt = get_runtime()
    ctx, q = rt.context, rt.queue
    material = optical_stack(Material.from_toml(ROOT / "examples" / "scene.toml",
                                                "double_coated_brushed_gold"))
    options = ModelOptions()
    luts = model_luts(options, material)
    margs_all = material_args(material, options, rt, "float32", luts)
    margs = margs_all.kernel_args()
    binds = np.int32(refracted_cap_binds(refracted_tables(material, options, luts)[1]))
    n = 1 << args.log2n
    rng = np.random.default_rng(14)
    wi, wo = random_hemisphere(rng, n), random_hemisphere(rng, n)
    h = wi + wo
    h /= np.linalg.norm(h, axis=1)[:, None]
    mf = cl.mem_flags
    planar = [cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR,
                        hostbuf=np.ascontiguousarray(a[:, j], np.float32))
              for a in (wi, wo, h) for j in range(3)]
    out = cl.Buffer(ctx, mf.WRITE_ONLY, 3 * n * 4)
    kernels = {t: _kernel(rt, t) for t in args.trees}
    times = {t: [] for t in args.trees}
    values = {}
    for r in range(args.rounds):
        for t, (k, tile, has_flag, has_records) in kernels.items():
            items = -(-(-(-n // tile)) // 8) * 8          # launch.TILED_WORK_GROUP = 8
            extra = ((margs_all.tile_records,) if has_records else ()) + \
                ((binds,) if has_flag else ())
            t0 = time.perf_counter()
            k(q, (items,), (8,), *planar, *margs, *extra, out, np.int32(n))
            q.finish()
            times[t].append(time.perf_counter() - t0)
            if r == 0:
                values[t] = np.empty((n, 3), np.float32)
                cl.enqueue_copy(q, values[t], out)
    ref = values[args.trees[0]]
    for t in args.trees:
        best = min(times[t])
        diff = np.max(np.abs(values[t] - ref)) / np.max(np.abs(ref))
        print(f"{str(t):40s} {best * 1e9 / n:6.1f} ns/pair  max |diff| / max {diff:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
