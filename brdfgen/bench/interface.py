"""``brdfgen bench interface``: single-interface BRDF evaluations per second, OpenCL
float32 and float64 against the float64 NumPy twin on the same inputs (issue 2)."""

from __future__ import annotations

import numpy as np

from . import best_of as _best_of
from . import random_hemisphere


def bench_interface(n=1 << 20, device=None, repeat=5):
    """Throughput table of single-interface evaluation; returns a list of result dicts."""
    import pyopencl as cl
    from ..cl.runtime import get_runtime
    from ..evaluate import evaluate
    from ..material import Material

    material = Material.from_dict({"layers": [
        {"type": "conductor", "ior": [0.18, 0.42, 1.37], "k": [3.42, 2.35, 1.77],
         "alpha": [0.3, 0.08], "rotation_deg": 30.0}]}, name="bench_conductor")
    rng = np.random.default_rng(7)
    wi, wo = random_hemisphere(rng, n), random_hemisphere(rng, n)
    rt = get_runtime(device)
    rows = []

    n_np = min(n, 1 << 18)  # the twin is slow; time a subset and scale
    t_np = _best_of(lambda: evaluate(material, wi[:n_np], wo[:n_np], backend="numpy"),
                    max(1, repeat // 2)) * (n / n_np)
    ref = evaluate(material, wi[:n_np], wo[:n_np], backend="numpy")
    rows.append(dict(variant="numpy float64 (twin)", seconds=t_np, err=0.0))

    for precision in ("float32", "float64"):
        if precision == "float64" and not rt.has_fp64:
            continue
        evaluate(material, wi[:1024], wo[:1024], precision=precision, device=device)  # build
        t_e2e = _best_of(lambda: evaluate(material, wi, wo, precision=precision,
                                          device=device), repeat)
        # kernel alone: inputs already on the device, outputs left there.
        dtype = np.dtype(precision)
        mf = cl.mem_flags
        h = wi + wo
        h /= np.linalg.norm(h, axis=1)[:, None]
        ins = [cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                         hostbuf=np.ascontiguousarray(a[:, j], dtype))
               for a in (wi, wo, h) for j in range(3)]
        p = material.pack()[0]
        scalars = [dtype.type(x) for x in (p[7], p[8], p[9], p[10], *p[1:7])]
        out = cl.Buffer(rt.context, mf.WRITE_ONLY, 3 * n * dtype.itemsize)
        k = rt.kernel("eval_pairs.cl", "eval_interface_pairs_conductor", precision)

        def run_kernel():
            k(rt.queue, (n,), None, *ins, *scalars, out, np.int32(n))
            rt.queue.finish()
        run_kernel()
        t_k = _best_of(run_kernel, repeat)
        got = evaluate(material, wi[:n_np], wo[:n_np], precision=precision, device=device)
        err = float(np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-3)))
        rows.append(dict(variant=f"opencl {precision} end-to-end", seconds=t_e2e, err=err))
        rows.append(dict(variant=f"opencl {precision} kernel only", seconds=t_k, err=err))
    return rows, t_np, rt.name


def _print_interface(args) -> int:
    n = args.n
    rows, t_np, name = bench_interface(n, args.device, args.repeat)
    print(f"single-interface BRDF (anisotropic conductor), {n} direction pairs, device: {name}")
    print(f"{'variant':32s} {'time [s]':>10s} {'evals/s':>12s} {'vs numpy':>9s} "
          f"{'max rel err':>12s}")
    for r in rows:
        print(f"{r['variant']:32s} {r['seconds']:10.4f} {n / r['seconds']:12.4g} "
              f"{t_np / r['seconds']:8.1f}x {r['err']:12.2e}")
    print("(numpy timed on a 2^18 subset and scaled; best of the runs; relative error "
          "against the float64 twin, floored at 1e-3 1/sr)")
    return 0


WORKLOAD = "interface"
run = _print_interface
