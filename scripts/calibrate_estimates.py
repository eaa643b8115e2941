"""Measure the rate constants behind brdfgen's bake-time estimates and compare.

    .venv/bin/python scripts/calibrate_estimates.py [--out-dir DIR] [--repeat N]

Prints, for each measured quantity, the rate this machine shows and the constant in the
code (brdfgen.tables.spec.TABLE_RATES, brdfgen.lut.spec.LUT_RATES), then each bake's
measured time beside its estimate (TableSpec.estimate / LUTSpec.estimate) and the ratio.
Tables are timed twice: baked into /dev/shm (memory; the compute part) and into
--out-dir (default: a temporary folder on the current file system; the write rate).  Each
timing is the best of --repeat runs after one warm-up run (kernel builds are cached).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from brdfgen import Material, ModelOptions
from brdfgen.options import PAPER_DEFAULTS
from brdfgen.lut.bake import bake_spec, resolve
from brdfgen.lut.catalog import LUTS
from brdfgen.lut.spec import LUT_RATES
from brdfgen.tables import bake_table, table_spec
from brdfgen.tables.spec import TABLE_RATES

THREE = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.05, 0.02]},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0]},
    {"type": "dielectric", "ior": 1.4, "alpha": [0.2, 0.1], "rotation_deg": 30},
    {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 45}]},
    name="three")


def best(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def write_rate(folder: Path, nbytes: int = 512 << 20, chunk: int = 64 << 20) -> float:
    """Bytes per second of chunked pwrite + fdatasync, as the table baker writes."""
    path = folder / "write-rate.bin"
    block = np.random.default_rng(0).integers(0, 255, chunk, np.uint8).tobytes()
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        t0 = time.perf_counter()
        for off in range(0, nbytes, chunk):
            os.pwrite(fd, block, off)
            os.fdatasync(fd)
        seconds = time.perf_counter() - t0
    finally:
        os.close(fd)
        path.unlink()
    return nbytes / seconds


def tables(out_dir: Path, repeat: int) -> list:
    """Per evaluation path: two sizes baked into memory (/dev/shm) give the seconds per
    cell and interface (slope) and the fixed cost (intercept); the larger one baked into
    out_dir is compared with the estimate."""
    rows = []
    view = ModelOptions.coerce({"lobes": "statistical", "s_mode": "angular", "cosine": "view"})
    # the statistical row kernel is PAPER_DEFAULTS' path; the defaults (refracted lobes)
    # have their own row kernel (kernels/refracted_rows.h)
    cases = [("rows", THREE, PAPER_DEFAULTS, (16, 32, 16, 32), (48, 96, 48, 96), None),
             ("refracted_rows", THREE, None, (8, 16, 8, 16), (24, 48, 24, 48), None),
             ("cells", THREE, view, (8, 16, 8, 16), (24, 48, 24, 48), None),
             ("recursion", THREE, view, (4, 8, 4, 8), (8, 16, 8, 16), 0)]
    shm = Path(tempfile.mkdtemp(prefix="brdfgen-cal-", dir="/dev/shm"))
    try:
        for evaluation, material, options, small, large, nodes in cases:
            kwargs = dict(options=options, progress=False, resume=False)
            if nodes is not None:
                kwargs["lobe_cache_nodes"] = nodes
            n_if = len(material.interfaces)
            timed = []
            for res in (small, large):
                spec = table_spec(material, res, options=options)
                timed.append((spec.n_cells, best(lambda: bake_table(
                    material, spec, shm / "t.brdf4d", "merl4d", **kwargs), repeat)))
            (c0, t0), (c1, t1) = timed
            slope = (t1 - t0) / ((c1 - c0) * n_if)
            fixed = t0 - slope * c0 * n_if
            disk = best(lambda: bake_table(material, spec, out_dir / "t.brdf4d", "merl4d",
                                           **kwargs), repeat)
            est = spec.estimate("float32", evaluation, n_if).seconds
            f64 = best(lambda: bake_table(material, spec, shm / "t.brdf4d", "merl4d",
                                          precision="float64", **kwargs), repeat)
            rows.append((evaluation, material.name, c1, n_if, t1, disk, slope, fixed, est,
                         f64 / t1))
    finally:
        for p in shm.iterdir():
            p.unlink()
        shm.rmdir()
    return rows


def luts(repeat: int) -> list:
    rows = []
    for name in LUTS:
        spec = resolve(name)
        seconds = best(lambda: bake_spec(spec), repeat)
        rows.append((name, spec.kind, spec.cells, spec.samples, spec.quadrature_nodes(),
                     seconds, spec.estimate().seconds))
    tiny = resolve("dfg", [2, 2], 2)
    rows.append(("dfg (2x2, 2 samples)", "dfg", tiny.cells, 2, tiny.quadrature_nodes(),
                 best(lambda: bake_spec(tiny), repeat), tiny.estimate().seconds))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out-dir", type=Path, default=None)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    out_dir = args.out_dir or Path(tempfile.mkdtemp(prefix="brdfgen-cal-", dir="."))
    out_dir.mkdir(parents=True, exist_ok=True)
    w = write_rate(out_dir)
    print(f"write rate (64 MiB pwrite + fdatasync): {w:.3g} B/s; "
          f"TABLE_RATES: {TABLE_RATES['write_bytes_per_second']:.3g}")
    print("\ntables (merl4d, float32, 3 interfaces): evaluation, cells of the larger, s in "
          "memory, s on disk, fitted s/cell/interface and fixed s (TABLE_RATES), estimate, "
          "disk/estimate, float64/float32 in memory (TABLE_RATES float64_factor "
          f"{TABLE_RATES['float64_factor']:g}, bytes doubled besides)")
    for ev, name, cells, n_if, mem, disk, slope, fixed, est, f64 in tables(out_dir,
                                                                            args.repeat):
        print(f"  {ev:9s} {cells:9d} {mem:7.3f} {disk:7.3f}  {slope:.3g} "
              f"({TABLE_RATES['seconds_per_cell_interface'][ev]:.3g})  {fixed:.3f} "
              f"({TABLE_RATES['fixed_seconds']:.3f})  {est:7.3f}  {disk / est:.2f}  "
              f"{f64:.2f}")
    print("\nLUTs (default specs): name, kind, cells, samples, nodes, s, s/node, estimate, "
          "measured/estimate")
    for name, kind, cells, samples, nodes, sec, est in luts(args.repeat):
        rates = LUT_RATES["seconds_per_node"]
        rate = rates.get(kind, rates.get(kind.removesuffix("_avg"), float("nan")))
        print(f"  {name:26s} {kind:16s} {cells:8d} {samples:2d} {nodes:.3g} {sec:7.3f} "
              f"{sec / nodes:.3g} ({rate:.3g})  {est:7.3f}  {sec / est:.2f}")
    print(f"LUT_RATES: {LUT_RATES}")
    if args.out_dir is None:
        for p in out_dir.iterdir():
            p.unlink()
        out_dir.rmdir()
    return 0


if __name__ == "__main__":
    sys.exit(main())
