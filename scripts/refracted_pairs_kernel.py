#!/usr/bin/env python3
"""The refracted lobes' tiled pair kernels (kernels/eval_brdf.cl
eval_refracted_pairs_tiled_*, what ``brdfgen.evaluate`` runs for the defaults), timed side by
side for several kernel trees in one process (docs/performance.md "Per-pair evaluation").

Usage (from the repository root)::

    POCL_MAX_PTHREAD_COUNT=1 PYTHONPATH=$PWD .venv/bin/python \\
        scripts/refracted_pairs_kernel.py [--log2n 15] [--rounds 100] [--planar] [TREE ...]

TREE: a checkout (or any folder holding ``kernels/``) whose kernels are built and timed;
default: this checkout.  The material (``double_coated_brushed_gold``), its tables and the
pairs come from this checkout's Python side.  Timed: what one chunk of ``brdfgen.evaluate``
runs on the device, the caller's float64 (n, 3) rows already on the device in, RGB rows
out -- for a tree whose tiled kernel reads the rows itself (eval_refracted_pairs_tiled_f64)
that kernel alone, for an earlier tree its load_pairs_f64 (planar wi, wo, h and the unit
flags) then its planar eval_refracted_pairs_tiled.  ``--planar``: the earlier trees'
planar tiled kernel alone, the pairs already planar float32 on the device (how this script
timed before the kernels read the rows; trees with only the row-reading kernel are then
skipped).  A tree whose kernel takes no ``cap_binds`` argument (before it existed) is
called without it, and one whose kernel takes no ``tile`` records (kernels/refracted_rows.h
"The tile records": before they existed) without them.  The variants run interleaved,
round after round, and each one's fastest round is kept, so a load spike on a shared
machine hits all of them; POCL_MAX_PTHREAD_COUNT=1 keeps PoCL on one thread (steadier on a
loaded machine; ns per pair are then one core's).  Prints ns per pair and each tree's
largest difference from the first, relative to the largest value.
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
from brdfgen.conventions import UNIT_TOLERANCE
from brdfgen.lut import model_luts
from brdfgen.model import material_args, optical_stack
from brdfgen.options import ModelOptions
from brdfgen.refracted import refracted_cap_binds, refracted_tables

ROOT = Path(__file__).resolve().parents[1]


def _variant(rt, tree: Path, planar_only: bool):
    """(pair kernel, load_pairs_f64 kernel or None, its tile size, whether the pair kernel
    takes cap_binds, whether it takes the tile records) of ``tree``'s eval_brdf.cl; None
    for a tree without what ``planar_only`` asks for."""
    import pyopencl as cl
    prg, src = rt.build_checkout(tree, "eval_brdf.cl")
    tile = int(re.search(r"#define REFR_ROW_TILE (\d+)",
                         (tree / "kernels" / "refracted_rows.h").read_text()).group(1))
    rows = "EVAL_REFRACTED_PAIRS_TILED(eval_refracted_pairs_tiled_f64" in src
    has_planar = "__kernel void eval_refracted_pairs_tiled(" in src
    if planar_only and not has_planar:
        return None
    if rows and not planar_only:
        return cl.Kernel(prg, "eval_refracted_pairs_tiled_f64"), None, tile, True, True
    head = src[src.index("eval_refracted_pairs_tiled("):]
    head = head[:head.index(")")]
    load = None if planar_only else \
        cl.Kernel(rt.build_checkout(tree, "eval_pairs.cl")[0], "load_pairs_f64")
    return (cl.Kernel(prg, "eval_refracted_pairs_tiled"), load, tile, "cap_binds" in head,
            " *restrict tile," in head)


def main() -> int:
    import pyopencl as cl
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log2n", type=int, default=15, help="log2 of the pairs per launch")
    ap.add_argument("--rounds", type=int, default=100)
    ap.add_argument("--planar", action="store_true",
                    help="the planar tiled kernel alone (earlier trees only)")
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
    g = -(-n // 256) * 256                              # launch.WORK_GROUP = 256
    rng = np.random.default_rng(14)
    wi, wo = random_hemisphere(rng, n), random_hemisphere(rng, n)
    h = wi + wo
    h /= np.linalg.norm(h, axis=1)[:, None]
    mf = cl.mem_flags
    rows = [cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=w) for w in (wi, wo)]
    lo, hi = np.float64((1 - UNIT_TOLERANCE) ** 2), np.float64((1 + UNIT_TOLERANCE) ** 2)
    bad = cl.Buffer(ctx, mf.READ_WRITE, g)
    if args.planar:
        planar = [cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR,
                            hostbuf=np.ascontiguousarray(a[:, j], np.float32))
                  for a in (wi, wo, h) for j in range(3)]
    else:
        planar = [cl.Buffer(ctx, mf.READ_WRITE, g * 4) for _ in range(9)]
    out = cl.Buffer(ctx, mf.WRITE_ONLY, 3 * n * 4)
    kernels = {t: _variant(rt, t, args.planar) for t in args.trees}
    for t in [t for t, v in kernels.items() if v is None]:
        print(f"{str(t):40s} skipped: no planar eval_refracted_pairs_tiled")
        del kernels[t]
    times = {t: [] for t in kernels}
    values = {}
    for r in range(args.rounds):
        for t, (k, load, tile, has_flag, has_records) in kernels.items():
            items = -(-(-(-n // tile)) // 8) * 8          # launch.TILED_WORK_GROUP = 8
            extra = ((margs_all.tile_records,) if has_records else ()) + \
                ((binds,) if has_flag else ())
            reads_rows = load is None and not args.planar
            pairs = (rows[0], np.int32(3), rows[1], np.int32(3), lo, hi, bad) \
                if reads_rows else planar
            t0 = time.perf_counter()
            if load is not None:
                load(q, (g,), None, rows[0], np.int32(3), rows[1], np.int32(3), lo, hi,
                     *planar, bad, np.int32(n))
            k(q, (items,), (8,), *pairs, *margs, *extra, out, np.int32(n))
            q.finish()
            times[t].append(time.perf_counter() - t0)
            if r == 0:
                values[t] = np.empty((n, 3), np.float32)
                cl.enqueue_copy(q, values[t], out)
    ref = values[next(iter(kernels))]
    for t in kernels:
        best = min(times[t])
        diff = np.max(np.abs(values[t] - ref)) / np.max(np.abs(ref))
        print(f"{str(t):40s} {best * 1e9 / n:6.1f} ns/pair  max |diff| / max {diff:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
