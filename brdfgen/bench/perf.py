"""``brdfgen bench perf``: the baker against the machine's own limits (issue 9).

For each workload: time, throughput, peak memory, and ratios measured side by side in this
run against (a) the float64 NumPy twin on a subset of the same cells, extrapolated, (b) the
previous implementation (the layered recursion re-run for every cell, i.e. no lobe cache),
(c) the device's limits measured here: an FMA-bound kernel (GFLOP/s) and a planar
write-bandwidth kernel (GB/s), plus the disk's sequential write speed.

Workloads: the 90×180×90×180 anisotropic 3-interface table (``--quick``: 45×90×45×90),
the isotropic MERL table, the scene pipeline around that table (``brdfgen bake`` against
the table alone, peak RSS, 250 against 1000 small outputs — 50 / 200 quick — and a no-op
bake: :mod:`brdfgen.bench.bake`), each default LUT (when brdfgen.lut is installed), the
Monte Carlo reference at a fixed sample count.  ``-o DIR`` also writes scaling plots (time
against table size over 4 sizes spanning > 100×, and against the number of interfaces 1–4)
and ``perf.md``.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from . import best_of

WORKLOAD = "perf"
FULL = (90, 180, 90, 180)
QUICK = (45, 90, 45, 90)

#: Arithmetic per cell, counted from the kernels (flop; sqrt and divisions count 1).
#: Row evaluation (table_rows.h): per lobe, exact top included, the φd loop of
#: row_add_lobe -- d (2), wi/wo in the lobe frame (20), s_i, s_o with their sqrt (12),
#: G2 (5), RGB accumulate (6) -- ≈ 45, plus row_finish ≈ 11; per-row work (D(h), Fresnel)
#: is shared by the row's n3 cells and left out.
ROW_FLOP_PER_LOBE = 45
ROW_FLOP_PER_CELL_BASE = 11
#: Per-cell evaluation (bake_table with the lobe cache): cell → directions 30, exact top
#: lobe (half vector 9, 2 frame rotations 12, D 12, G2 with 2 sqrt 24, 3 dielectric
#: Fresnel 3×22) ≈ 123, and per statistical lobe (record interpolation 14, ψ
#: renormalisation 5, rotations 12, half vector 9, D 12, G2 24, RGB accumulate 6) ≈ 82,
#: plus table_value 4.
FLOP_PER_CELL_BASE = 30 + 123 + 4
FLOP_PER_LOBE = 82


def flop_per_cell(n_interfaces: int, evaluation: str = "rows") -> int:
    if evaluation == "rows":
        return ROW_FLOP_PER_CELL_BASE + ROW_FLOP_PER_LOBE * n_interfaces
    return FLOP_PER_CELL_BASE + FLOP_PER_LOBE * max(n_interfaces - 1, 0)


def _rss_peak_reset():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def _rss_peak_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def device_limits(rt, precision="float32") -> dict:
    """The device's limits measured now: GFLOP/s of the scalar FMA-chain kernel (what code
    the compiler does not vectorise reaches) and of its 64-byte-vector twin (the SIMD
    peak), G square roots + divisions per second (vectorised like the row kernel), and GB/s
    of three planar write streams (bench_limits.cl)."""
    import pyopencl as cl
    dtype = np.dtype(precision)
    n, iters = 1 << 16, 2048
    out = cl.Buffer(rt.context, cl.mem_flags.WRITE_ONLY, n * dtype.itemsize)
    res = {}
    for name, lanes in (("fma_throughput", 1),
                        ("fma_throughput_simd", 64 // dtype.itemsize)):
        k = rt.kernel("bench_limits.cl", name, precision)

        def fma():
            k(rt.queue, (n,), None, np.int32(iters), dtype.type(0.999), dtype.type(1e-3), out)
            rt.queue.finish()
        fma()
        res["scalar_gflops" if lanes == 1 else "simd_gflops"] = \
            16.0 * lanes * iters * n / best_of(fma, 3) / 1e9
    m = 1 << 24
    big = cl.Buffer(rt.context, cl.mem_flags.WRITE_ONLY, m * dtype.itemsize)
    ks = rt.kernel("bench_limits.cl", "sqrt_div_throughput", precision)

    def sqrt_div():
        ks(rt.queue, (m,), None, dtype.type(1.0), big)
        rt.queue.finish()
    sqrt_div()
    res["sqrt_div_gops"] = 24.0 * m / best_of(sqrt_div, 3) / 1e9
    bufs = [cl.Buffer(rt.context, cl.mem_flags.WRITE_ONLY, m * dtype.itemsize) for _ in range(3)]
    kw = rt.kernel("bench_limits.cl", "write_bandwidth", precision)

    def write():
        kw(rt.queue, (m,), None, dtype.type(1.0), *bufs)
        rt.queue.finish()
    write()
    res["write_gbs"] = 3 * m * dtype.itemsize / best_of(write, 3) / 1e9
    return res


def disk_write_speed(folder: Path, nbytes=1 << 29) -> float:
    """GB/s of one sequential write + fsync of nbytes into folder."""
    block = np.zeros(1 << 24, np.uint8).tobytes()
    p = folder / ".brdfgen-disk-probe"
    t0 = time.perf_counter()
    with open(p, "wb") as f:
        for _ in range(nbytes // len(block)):
            f.write(block)
        f.flush()
        os.fsync(f.fileno())
    dt = time.perf_counter() - t0
    p.unlink()
    return nbytes / dt / 1e9


def kernel_only_rate(material, spec, rt, lobe_cache_nodes, cells=1 << 23, fast_math=False,
                     precision="float32", evaluation="auto", options=None):
    """Cells/s of the table kernel on the device alone (no host copies, no disk), and the
    values of the first cells.  evaluation: brdfgen.tables.kernel ("auto", "rows",
    "cells"); options: the model options (None: the defaults)."""
    import pyopencl as cl
    from ..options import ModelOptions
    from ..tables.bake import enqueue_chunk
    from ..tables.kernel import TableKernel
    dtype = np.dtype(precision)
    tk = TableKernel(rt, material, spec, ModelOptions.coerce(options), precision, None,
                     lobe_cache_nodes,
                     evaluation, fast_math=fast_math)
    n = tk.chunk_cells(min(cells, spec.n_cells))
    outs = [cl.Buffer(rt.context, cl.mem_flags.WRITE_ONLY, tk.capacity(n) * dtype.itemsize)
            for _ in range(3)]

    def run():
        tk.enqueue(0, n, outs)
        rt.queue.finish()
    run()
    t = best_of(run, 3)
    host = [np.empty(n, dtype) for _ in range(3)]
    cl.wait_for_events(enqueue_chunk(tk, 0, n, outs, host, dtype))
    return n / t, np.stack(host, -1)


def numpy_rate(material, spec, cells=1 << 14, options=None):
    """Cells/s of the float64 NumPy twin on random cells of the spec, and those values
    (options: the model options, None: the defaults)."""
    from ..evaluate import evaluate
    from ..reference.table_param import table_cell_directions, table_value
    rng = np.random.default_rng(9)
    idx = np.sort(rng.choice(spec.n_cells, min(cells, spec.n_cells), replace=False))
    wi, wo = table_cell_directions(idx, spec.param_code, *spec.logical_sizes(), spec.trig())
    evaluate(material, wi[:64], wo[:64], backend="numpy", options=options)   # LUTs, warm
    out = {}

    def twin():
        out["f"] = evaluate(material, wi, wo, backend="numpy", options=options)
    dt = best_of(twin, 2)
    return len(idx) / dt, idx, table_value(out["f"], wi, wo)


def _rel_err(got, ref):
    ok = ref[:, 0] >= 0
    return float(np.max(np.abs(got[ok] - ref[ok]) / np.maximum(np.abs(ref[ok]), 1e-2)))


def table_workload(material, resolution, rt, tmp: Path, limits, disk_gbs, lines, fmt="merl4d",
                   options=None, label="defaults"):
    """Bake one table end to end under ``options`` (None: the defaults; ``label`` names
    them in the report) and put it against the twin, the previous evaluations and the
    limits; appends report lines, returns a dict of the numbers."""
    from ..model import TABLE_LOBE_CACHE_NODES
    from ..options import ModelOptions
    from ..tables import bake_table, table_spec
    from ..tables.kernel import table_evaluation
    options = ModelOptions.coerce(options)
    spec = table_spec(material, resolution, options=options, format=fmt)
    n_if = len(material.interfaces)
    evaluation = table_evaluation(material, spec, options, TABLE_LOBE_CACHE_NODES)
    _rss_peak_reset()
    t0 = time.perf_counter()
    r = bake_table(material, spec, tmp / f"t.{fmt}", fmt, options, precision="float32",
                   progress=False, resume=False)
    t_bake = time.perf_counter() - t0
    peak = _rss_peak_mib()
    os.unlink(tmp / f"t.{fmt}")
    t_cells = None
    if evaluation == "rows":
        # the previous implementation end to end: every cell through material_brdf
        t0 = time.perf_counter()
        bake_table(material, spec, tmp / f"c.{fmt}", fmt, options, precision="float32",
                   progress=False, resume=False, evaluation="cells")
        t_cells = time.perf_counter() - t0
        os.unlink(tmp / f"c.{fmt}")
    np_rate, idx, ref = numpy_rate(material, spec, options=options)
    rates, vals = {}, None
    for name, ev, nodes, cells in (("rows", "rows", TABLE_LOBE_CACHE_NODES, 1 << 24),
                                   ("cells, lobe cache", "cells", TABLE_LOBE_CACHE_NODES,
                                    1 << 22),
                                   ("cells, recursion per cell", "cells", 0, 1 << 20)):
        if ev == "rows" and evaluation != "rows":
            continue
        if options.lobes == "refracted" and nodes == 0:
            continue     # the refracted lobes always read their direction cache
        rates[name], v = kernel_only_rate(material, spec, rt, nodes, cells=cells,
                                          evaluation=ev, options=options)
        vals = v if vals is None else vals
    rate_k = next(iter(rates.values()))
    sub = idx[idx < len(vals)]
    err = _rel_err(vals[sub].astype(np.float64), ref[: len(sub)]) if len(sub) else float("nan")
    cells = spec.n_cells
    bytes_out = cells * 3 * 4
    flop = flop_per_cell(n_if, evaluation)
    limit = limits["simd_gflops"] if evaluation == "rows" else limits["scalar_gflops"]
    d = dict(name=f"{material.name} {spec.describe()}, {label}", cells=cells, seconds=t_bake,
             rate=cells / t_bake, kernel_rate=rate_k, rates=rates, numpy_rate=np_rate,
             peak_mib=peak, gb=bytes_out / 1e9, err=err, evaluation=evaluation,
             compute_frac=rate_k * flop / (limit * 1e9),
             sqrt_div_frac=rate_k * 3 * n_if / (limits["sqrt_div_gops"] * 1e9),
             bw_frac=rate_k * 12 / (limits["write_gbs"] * 1e9),
             disk_frac=(bytes_out / t_bake) / (disk_gbs * 1e9), flop=flop,
             kernel_seconds=cells / rate_k)
    lines.append(f"### {d['name']} ({n_if} interfaces, {cells} cells, {d['gb']:.2f} GB float32)")
    lines.append(f"- end-to-end bake to {fmt} ({evaluation} evaluation, {r.chunks} chunks): "
                 f"{t_bake:.1f} s = {d['rate']:.3g} cells/s, peak RSS {peak:.0f} MiB; the "
                 f"kernel alone would take {d['kernel_seconds']:.2f} s of it")
    if t_cells is not None:
        d["seconds_cells"] = t_cells
        lines.append(f"- the same bake with the per-cell evaluation (previous implementation): "
                     f"{t_cells:.1f} s → the row evaluation is {t_cells / t_bake:.1f}× faster "
                     f"end to end")
    lines.append("")
    lines.append("| kernel alone | cells/s | vs NumPy twin | vs the row kernel |")
    lines.append("|---|---|---|---|")
    for name, rate in rates.items():
        lines.append(f"| {name} | {rate:.3g} | {rate / np_rate:.0f}× | "
                     f"{rate / rate_k:.3f}× |")
    lines.append(f"| NumPy twin (float64, {len(idx)} random cells, extrapolated) | "
                 f"{np_rate:.3g} | 1× | |")
    lines.append("")
    lines.append(f"- end to end: {d['rate'] / np_rate:.0f}× the NumPy twin"
                 + (f" (per-cell evaluation: {cells / t_cells / np_rate:.0f}×)" if t_cells
                    else "") + "; max rel. err of "
                 f"the float32 kernel vs the twin {err:.1e} (floored at 1e-2 1/sr)")
    lines.append(f"- limits: ~{flop} flop/cell → kernel at {100 * d['compute_frac']:.0f} % of "
                 f"the {'SIMD' if evaluation == 'rows' else 'scalar'} FMA peak "
                 f"({limit:.0f} GFLOP/s)"
                 + (f", and its {3 * n_if} square roots + divisions per cell (3 per lobe) at "
                    f"{100 * d['sqrt_div_frac']:.0f} % of the measured "
                    f"{limits['sqrt_div_gops']:.1f} G/s" if evaluation == "rows" else "")
                 + f"; output at {100 * d['bw_frac']:.0f} % of the write "
                 f"bandwidth ({limits['write_gbs']:.1f} GB/s); end-to-end output rate "
                 f"{bytes_out / t_bake / 1e9:.2f} GB/s = {100 * d['disk_frac']:.0f} % of the "
                 f"disk ({disk_gbs:.2f} GB/s)")
    return d


def _stack(n_interfaces):
    from ..material import Material
    layers = []
    for i in range(n_interfaces - 1):
        layers.append({"type": "dielectric", "ior": 1.5 + 0.2 * i, "alpha": [0.05 + 0.05 * i, 0.02],
                       "rotation_deg": 20.0 * i})
        layers.append({"type": "medium", "thickness": 0.2, "sigma_a": [0.1, 0.2, 0.3]})
    layers.append({"type": "conductor", "ior": "Au", "alpha": [0.35, 0.1], "rotation_deg": 60})
    return Material.from_dict({"layers": layers}, name=f"stack{n_interfaces}")


def scaling(rt, out_dir: Path | None, lines):
    """Kernel-only time against table size (4 sizes, > 100× apart) and interfaces 1–4."""
    from ..model import TABLE_LOBE_CACHE_NODES
    from ..tables import table_spec
    m3 = _stack(3)
    sizes, times = [], []
    for res in ((16, 32, 16, 32), (32, 64, 32, 64), (45, 90, 45, 90), (64, 128, 64, 128)):
        spec = table_spec(m3, res)
        rate, _ = kernel_only_rate(m3, spec, rt, TABLE_LOBE_CACHE_NODES, cells=spec.n_cells)
        sizes.append(spec.n_cells)
        times.append(spec.n_cells / rate)
    ifs, itimes = [1, 2, 3, 4], []
    for n in ifs:
        m = _stack(n)
        spec = table_spec(m, (64, 128, 64, 128))
        rate, _ = kernel_only_rate(m, spec, rt, TABLE_LOBE_CACHE_NODES, cells=spec.n_cells)
        itimes.append(spec.n_cells / rate)
    lines.append("### Scaling (kernel alone, float32)")
    lines.append("| table cells | seconds | ns/cell |")
    lines.append("|---|---|---|")
    for c, t in zip(sizes, times):
        lines.append(f"| {c} | {t:.3f} | {1e9 * t / c:.1f} |")
    lines.append("")
    lines.append("| interfaces | seconds (64×128×64×128) | vs 1 interface |")
    lines.append("|---|---|---|")
    for n, t in zip(ifs, itimes):
        lines.append(f"| {n} | {t:.3f} | {t / itimes[0]:.2f}× |")
    if out_dir is not None:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        ax[0].loglog(sizes, times, "o-", label="measured")
        ax[0].loglog(sizes, [times[-1] * s / sizes[-1] for s in sizes], "--", label="linear")
        ax[0].set_xlabel("table cells")
        ax[0].set_ylabel("kernel time [s]")
        ax[0].legend()
        ax[0].set_title("3 interfaces")
        ax[1].plot(ifs, itimes, "o-", label="measured")
        b, a = np.polyfit(ifs, itimes, 1)
        ax[1].plot(ifs, [a + b * n for n in ifs], "--",
                   label=f"{1e3 * a:.0f} ms + {1e3 * b:.0f} ms × interfaces")
        ax[1].set_ylim(bottom=0)
        ax[1].legend()
        ax[1].set_xlabel("interfaces")
        ax[1].set_ylabel("kernel time [s], 64x128x64x128")
        ax[1].set_xticks(ifs)
        fig.tight_layout()
        fig.savefig(out_dir / "scaling.png", dpi=110)
        plt.close(fig)
    return sizes, times, ifs, itimes


def fast_math_check(material, spec, rt, lines):
    """-cl-fast-relaxed-math: speed and error against the default build on the same cells."""
    from ..model import TABLE_LOBE_CACHE_NODES
    r0, v0 = kernel_only_rate(material, spec, rt, TABLE_LOBE_CACHE_NODES, cells=1 << 21)
    r1, v1 = kernel_only_rate(material, spec, rt, TABLE_LOBE_CACHE_NODES, cells=1 << 21,
                              fast_math=True)
    ok = v0[:, 0] >= 0
    err = float(np.max(np.abs(v1[ok] - v0[ok]) / np.maximum(np.abs(v0[ok]), 1e-2)))
    # Not adopted whatever it measures: -cl-finite-math-only (part of it) lets the compiler
    # drop the non-finite guards of row_finish / table_value, which docs/design.md §7 requires
    # (no table holds NaN or Inf).
    lines.append(f"- `-cl-fast-relaxed-math`: {r1 / r0:.2f}× the default build's speed, max "
                 f"rel. deviation {err:.1e}; not used (it drops the non-finite guards)")


def run(args) -> int:
    from ..cl.runtime import get_runtime
    from ..material import Material
    from ..options import PAPER_DEFAULTS, ModelOptions
    rt = get_runtime(args.device)
    quick = getattr(args, "n", 0) < FULL[0] * FULL[1] * FULL[2] * FULL[3]
    out_dir = Path(args.output) if args.output else None
    if out_dir:
        out_dir.mkdir(parents=True, exist_ok=True)
    lines = [f"# brdfgen bench perf — device {rt.name}", ""]
    limits = device_limits(rt)
    lines.append(f"Measured limits (float32): FMA {limits['simd_gflops']:.0f} GFLOP/s with "
                 f"64-byte vectors, {limits['scalar_gflops']:.1f} GFLOP/s scalar; square roots "
                 f"+ divisions {limits['sqrt_div_gops']:.1f} G/s vectorised; planar "
                 f"writes {limits['write_gbs']:.1f} GB/s.")
    scene = Path(__file__).resolve().parents[2] / "examples" / "scene.toml"
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        tmp = Path(tmp)
        disk = disk_write_speed(tmp)
        lines.append(f"Disk sequential write (+fsync): {disk:.2f} GB/s.")
        lines.append("")
        m3 = Material.from_toml(scene, "double_coated_brushed_gold")
        res = QUICK if quick else FULL
        # the old defaults (the paper's statistical lobes, the row kernel) beside the new
        table = {}
        for label, opts in (("old defaults (PAPER_DEFAULTS)", PAPER_DEFAULTS),
                            ("defaults", ModelOptions())):
            table[label] = table_workload(m3, res, rt, tmp, limits, disk, lines, options=opts,
                                          label=label)
        old, new = table.values()
        lines.append(f"- standard table: the defaults' end-to-end bake takes "
                     f"{new['seconds'] / old['seconds']:.2f}× the old defaults' "
                     f"({new['seconds']:.1f} s vs {old['seconds']:.1f} s, this run)")
        lines.append("")
        fast_math_check(m3, __import__("brdfgen.tables", fromlist=["table_spec"]).table_spec(
            m3, QUICK), rt, lines)
        iso = Material.from_toml(scene, "rough_gold")
        table_workload(iso, None, rt, tmp, limits, disk, lines, fmt="merl")
        lines.append("")
        # the scene pipeline around the table (brdfgen/bench/bake.py)
        from .bake import pipeline_rows
        pipeline_rows(lines, tmp, res, (50, 200) if quick else (250, 1000),
                      repeat=max(1, min(getattr(args, "repeat", 3), 3)))
    lines.append("")
    lut_lines(lines)
    mc_lines(rt, lines)
    lines.append("")
    scaling(rt, out_dir, lines)
    text = "\n".join(lines)
    print(text)
    if out_dir:
        (out_dir / "perf.md").write_text(text + "\n")
    return 0


def lut_lines(lines):
    """Each default LUT: bake time, cells/s, peak memory; and, for the LUTs whose cells are
    one quadrature each, the device's per-cell rate against the float64 twin
    (lut_cell_integral) on the same random cells."""
    try:
        from .. import lut
        from ..lut.bake import KIND_CODES, resolve, run_cells
    except ImportError:
        lines.append("LUTs: brdfgen.lut not installed")
        return
    from ..reference.lut_integrands import lut_cell_integral
    from ..reference.lut_quadrature import lut_rule
    lines.append("### Default LUTs")
    lines.append("| LUT | cells | samples | bake | cells/s | peak RSS | per cell vs NumPy twin |")
    lines.append("|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(3)
    for name in sorted(lut.LUTS):
        spec = resolve(name)
        _rss_peak_reset()
        t0 = time.perf_counter()
        ds = lut.bake_lut(name)
        t = time.perf_counter() - t0
        peak = _rss_peak_mib()
        cells = int(np.prod(ds.data.shape[:-1]))
        ratio = "—"
        if spec.kind in KIND_CODES and spec.kind != "fgd" and not spec.kind.endswith("_avg"):
            code = KIND_CODES[spec.kind]
            m = 2048
            mu, alpha = rng.uniform(0.02, 1.0, m), rng.uniform(0.02, 1.0, m)
            # TIR: η = η_below/η_above < 1 (an exit), else there is nothing to integrate
            eta = rng.uniform(0.4, 0.95, m) if spec.kind == "tir" else rng.uniform(1.1, 2.5, m)
            kappa = np.zeros(m)
            run_cells(code, mu[:64], alpha[:64], eta[:64], kappa[:64], spec.samples)
            t0 = time.perf_counter()
            run_cells(code, mu, alpha, eta, kappa, spec.samples)
            dev = m / (time.perf_counter() - t0)
            k = 16
            rule = lut_rule(spec.samples)
            twin = k / best_of(lambda: lut_cell_integral(code, mu[:k], alpha[:k], eta[:k],
                                                         kappa[:k], *rule), 2)
            ratio = f"{dev / twin:.0f}× ({dev:.3g} vs {twin:.3g} cells/s)"
        lines.append(f"| {name} | {'×'.join(str(x) for x in ds.data.shape[:-1])} "
                     f"({cells}) | {spec.samples} | {t:.2f} s | {cells / t:.3g} | "
                     f"{peak:.0f} MiB | {ratio} |")
    lines.append("")


def mc_lines(rt, lines):
    """The Monte Carlo reference at a fixed sample count against its NumPy twin."""
    from ..material import Material
    from ..montecarlo import mc_evaluate
    from . import random_hemisphere
    from .layered import STACK
    m = Material.from_dict(STACK)
    rng = np.random.default_rng(1)
    wi, wo = random_hemisphere(rng, 1024), random_hemisphere(rng, 1024)
    samples = 1024
    mc_evaluate(m, wi[:8], wo[:8], samples=16)
    _rss_peak_reset()
    t0 = time.perf_counter()
    mc_evaluate(m, wi, wo, samples=samples)
    t = time.perf_counter() - t0
    peak = _rss_peak_mib()
    t0 = time.perf_counter()
    mc_evaluate(m, wi[:4], wo[:4], samples=256, backend="numpy")
    t_np = (time.perf_counter() - t0) * (1024 * samples) / (4 * 256)
    lines.append(f"### Monte Carlo reference: 1024 pairs × {samples} samples (3 interfaces)")
    lines.append(f"- OpenCL float32 {t:.2f} s = {1024 * samples / t:.3g} samples/s; NumPy twin "
                 f"(4 pairs × 256, extrapolated) {t_np:.0f} s → {t_np / t:.0f}×; peak RSS "
                 f"{peak:.0f} MiB")
