"""``brdfgen bench layered``: evaluations per second of a 3-interface anisotropic stack,
OpenCL float32/float64 against the float64 NumPy twin, side by side (issue 4)."""

from __future__ import annotations

import numpy as np

from . import best_of, random_hemisphere

WORKLOAD = "layered"

STACK = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.05, 0.02], "rotation_deg": 20},
    {"type": "medium", "thickness": 0.3, "sigma_a": [0.1, 0.3, 0.6]},
    {"type": "dielectric", "ior": 1.8, "alpha": [0.2, 0.08], "rotation_deg": -35},
    {"type": "medium", "thickness": 0.2, "sigma_a": [0.4, 0.2, 0.1]},
    {"type": "conductor", "ior": "Au", "alpha": [0.35, 0.1], "rotation_deg": 60},
]}


def measure(n, device=None, repeat=3, options=None):
    import pyopencl as cl
    from ..cl.runtime import get_runtime
    from ..layered import evaluate_layered
    from ..material import Material
    from ..model import material_args
    from ..options import ModelOptions

    options = options or ModelOptions()
    m = Material.from_dict(STACK, name="bench_3_interfaces")
    rng = np.random.default_rng(4)
    wi, wo = random_hemisphere(rng, n), random_hemisphere(rng, n)
    rt = get_runtime(device)
    n_np = min(n, 1 << 16)
    t_np = best_of(lambda: evaluate_layered(m, wi[:n_np], wo[:n_np], backend="numpy",
                                            options=options), 1) * n / n_np
    ref = evaluate_layered(m, wi[:n_np], wo[:n_np], backend="numpy", options=options)
    rows = [("numpy float64 (twin)", t_np, 0.0)]
    for precision in ("float32", "float64"):
        if precision == "float64" and not rt.has_fp64:
            continue
        dtype = np.dtype(precision)
        mf = cl.mem_flags
        ins = [cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                         hostbuf=np.ascontiguousarray(a[:, j], dtype))
               for a in (wi, wo) for j in range(3)]
        # eval_material does not read the half vectors: any buffers of the size do
        ins += [cl.Buffer(rt.context, mf.READ_ONLY, n * dtype.itemsize) for _ in range(3)]
        out = cl.Buffer(rt.context, mf.WRITE_ONLY, 3 * n * dtype.itemsize)
        args = material_args(m, options, rt, precision).kernel_args()
        k = rt.kernel("eval_brdf.cl", "eval_material", precision)

        def run():
            k(rt.queue, (n,), None, *ins, *args, out, np.int32(n))
            rt.queue.finish()
        run()
        t = best_of(run, repeat)
        got = evaluate_layered(m, wi[:n_np], wo[:n_np], precision=precision, options=options,
                               device=device)
        err = float(np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-2)))
        rows.append((f"opencl {precision} kernel", t, err))
    return rows, t_np, rt.name


def run(args) -> int:
    n = args.n
    rows, t_np, name = measure(n, args.device, args.repeat)
    print(f"layered model, 3 anisotropic interfaces + 2 media, {n} direction pairs, "
          f"default options, device: {name}")
    print(f"{'variant':28s} {'time [s]':>10s} {'evals/s':>12s} {'vs numpy':>9s} {'max rel err':>12s}")
    for label, t, err in rows:
        print(f"{label:28s} {t:10.4f} {n / t:12.4g} {t_np / t:8.1f}x {err:12.2e}")
    print("(numpy timed on a 2^16 subset and scaled; relative error vs the twin, floored at "
          "1e-2 1/sr)")
    return 0
