"""``brdfgen bench mc``: Monte Carlo reference throughput -- random-walk samples per second
of the OpenCL kernels (float32, float64) against the float64 NumPy twin on the same inputs
and the same random numbers, side by side, for a 3-layer stack (clear coat / absorbing
medium / anisotropic rotated gold)."""

from __future__ import annotations

import numpy as np

from . import best_of as _best_of

STACK = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.05], "rotation_deg": 20},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0]},
    {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 45}]}
PAIRS = 16


def bench_mc(n=1 << 18, device=None, repeat=3):
    """Rows of {estimator, variant, samples, seconds, dev} for mc_evaluate (NEE walk,
    PAIRS direction pairs) and mc_albedo (forward walk, one direction).  dev: the largest
    |estimate - twin's estimate| over the common samples in units of the twin's standard
    error (the twin draws the same random numbers, so ~0 for float64)."""
    from ..cl.runtime import get_runtime
    from ..conventions import spherical_to_direction
    from ..material import Material
    from ..montecarlo import mc_albedo, mc_evaluate

    material = Material.from_dict(STACK, name="bench_coated_gold")
    rng = np.random.default_rng(7)
    wi = spherical_to_direction(np.radians(rng.uniform(0, 75, PAIRS)),
                                rng.uniform(0, 2 * np.pi, PAIRS))
    wo = spherical_to_direction(np.radians(rng.uniform(0, 75, PAIRS)),
                                rng.uniform(0, 2 * np.pi, PAIRS))
    rt = get_runtime(device)
    precisions = ["float32"] + (["float64"] if rt.has_fp64 else [])
    per_pair = max(64, n // PAIRS)
    n_np = min(per_pair, 1 << 10)           # the twin is slow: a subset, scaled
    rows = []

    def eval_run(backend, precision, samples):
        return mc_evaluate(material, wi, wo, samples=samples, seed=1, backend=backend,
                           precision=precision, device=device)

    ref = eval_run("numpy", "float64", n_np)
    t = _best_of(lambda: eval_run("numpy", "float64", n_np), max(1, repeat // 2))
    rows.append(dict(estimator="mc_evaluate", variant="numpy float64 (twin)",
                     samples=PAIRS * n_np, seconds=t, dev=0.0))
    for precision in precisions:
        eval_run("opencl", precision, 64)   # build and first launch
        t = _best_of(lambda: eval_run("opencl", precision, per_pair), repeat)
        f, _ = eval_run("opencl", precision, n_np)
        dev = float(np.max(np.abs(f - ref[0]) / np.maximum(ref[1], 1e-12)))
        rows.append(dict(estimator="mc_evaluate", variant=f"opencl {precision}",
                         samples=PAIRS * per_pair, seconds=t, dev=dev))

    walks = max(1 << 12, n)
    walks_np = min(walks, 1 << 14)

    def albedo_run(backend, precision, samples):
        return mc_albedo(material, wi[0], samples=samples, seed=2, backend=backend,
                         precision=precision, device=device)

    aref = albedo_run("numpy", "float64", walks_np)
    t = _best_of(lambda: albedo_run("numpy", "float64", walks_np), max(1, repeat // 2))
    rows.append(dict(estimator="mc_albedo", variant="numpy float64 (twin)",
                     samples=walks_np, seconds=t, dev=0.0))
    for precision in precisions:
        albedo_run("opencl", precision, 1 << 12)
        t = _best_of(lambda: albedo_run("opencl", precision, walks), repeat)
        a = albedo_run("opencl", precision, walks_np)
        dev = float(np.max(np.abs(a["total"] - aref["total"])
                           / np.maximum(aref["total_se"], 1e-12)))
        rows.append(dict(estimator="mc_albedo", variant=f"opencl {precision}",
                         samples=walks, seconds=t, dev=dev))
    return rows, rt.name


def _print_mc(args) -> int:
    n = args.n
    rows, name = bench_mc(n, args.device, max(1, min(args.repeat, 3)))
    print(f"Monte Carlo reference, coat / absorbing medium / anisotropic gold, device: {name}")
    print(f"{'estimator':12s} {'variant':24s} {'samples':>9s} {'time [s]':>9s} "
          f"{'samples/s':>11s} {'vs numpy':>9s} {'|Δ|/SE':>8s}")
    base = {}
    for r in rows:
        rate = r["samples"] / r["seconds"]
        base.setdefault(r["estimator"], rate)
        print(f"{r['estimator']:12s} {r['variant']:24s} {r['samples']:9d} {r['seconds']:9.3f} "
              f"{rate:11.4g} {rate / base[r['estimator']]:8.1f}x {r['dev']:8.2g}")
    print(f"(mc_evaluate: {PAIRS} direction pairs, NEE + MIS walk; mc_albedo: forward walk "
          "from one direction.  The twin runs a subset; rates are per sample.  |Δ|/SE: "
          "largest deviation from the twin on the same samples, in the twin's standard "
          "errors.)")
    return 0


WORKLOAD = "mc"
run = _print_mc
