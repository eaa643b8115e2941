"""Cost of OpenCL builtins and load layouts on the default brdfgen device (docs/platform.md).

    .venv/bin/python scripts/pocl_builtins.py [-n LOG2_ELEMENTS] [--repeat R] [--device SPEC]

Each kernel maps 2^n float32 inputs to outputs through one operation; the time is the
profiled kernel time, best of R runs after a warm-up, printed per element and as a ratio
to the multiply kernel measured in the same run (absolute times on a shared machine are
noise, the ratios are what the kernels' design relies on). A platform measurement, not
physics: it builds its own tiny kernels next to brdfgen's runtime context.
"""

from __future__ import annotations

import argparse

import numpy as np
import pyopencl as cl

from brdfgen.cl.runtime import get_runtime

#: name -> expression of x (a float in (0.5, 1.5)) computed per element.
OPERATIONS = {
    "x*x": "x * x",
    "1/(x+1)": "1.0f / (x + 1.0f)",
    "sqrt": "sqrt(x)",
    "__builtin_sqrtf": "__builtin_sqrtf(x)",
    "rsqrt": "rsqrt(x)",
    "fabs": "fabs(x - 1.0f)",
    "fmin": "fmin(x, 1.0f)",
    "fma()": "fma(x, 1.5f, 0.25f)",
    "x*a+b": "x * 1.5f + 0.25f",
    "exp": "exp(x)",
    "log": "log(x)",
    "sin": "sin(x)",
    "cos": "cos(x)",
    "native_sin": "native_sin(x)",
    "acos": "acos(x - 0.5f)",
    "atan2": "atan2(x, 1.25f)",
    "pow(x,8)": "pow(x, 8.0f)",
    "x^8 by products": "(x * x) * (x * x) * ((x * x) * (x * x))",
}

LAYOUTS = """
__kernel void soa(__global const float *x, __global const float *y, __global const float *z,
                  __global float *out) {
    int i = get_global_id(0);
    out[i] = x[i] * x[i] + y[i] * y[i] + z[i] * z[i];
}
__kernel void aos(__global const float4 *w, __global float *out) {
    int i = get_global_id(0);
    float4 v = w[i];
    out[i] = v.x * v.x + v.y * v.y + v.z * v.z;
}
"""


def _source() -> str:
    body = []
    for i, expr in enumerate(OPERATIONS.values()):
        body.append(f"__kernel void op{i}(__global const float *in, __global float *out)"
                    f" {{ int i = get_global_id(0); float x = in[i]; out[i] = {expr}; }}")
    return "\n".join(body) + LAYOUTS


def _best(queue, kernel, n, args, repeat) -> float:
    kernel(queue, (n,), None, *args).wait()           # warm-up: first launch compiles
    best = np.inf
    for _ in range(repeat):
        ev = kernel(queue, (n,), None, *args)
        ev.wait()
        best = min(best, (ev.profile.end - ev.profile.start) * 1e-9)
    return best


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-n", type=int, default=24, help="log2 of the element count (default 24)")
    p.add_argument("--repeat", type=int, default=5, help="timed runs per kernel (default 5)")
    p.add_argument("--device", default=None, help="OpenCL device (brdfgen devices)")
    a = p.parse_args(argv)
    rt = get_runtime(a.device)
    ctx = rt.context
    queue = cl.CommandQueue(ctx, properties=cl.command_queue_properties.PROFILING_ENABLE)
    prg = cl.Program(ctx, _source()).build()
    n = 1 << a.n
    mf = cl.mem_flags
    x = np.random.default_rng(0).uniform(0.5, 1.5, n).astype(np.float32)
    d_in = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=x)
    d_out = cl.Buffer(ctx, mf.WRITE_ONLY, x.nbytes)
    print(f"device: {rt.device.name.strip()} ({rt.device.platform.name.strip()}); "
          f"{n} float32 elements, best of {a.repeat}")
    times = {}
    for i, name in enumerate(OPERATIONS):
        times[name] = _best(queue, cl.Kernel(prg, f"op{i}"), n, (d_in, d_out), a.repeat)
    base = times["x*x"]
    print(f"{'operation':<18} {'ns/element':>10} {'vs x*x':>8}")
    for name, t in times.items():
        print(f"{name:<18} {t / n * 1e9:10.3f} {t / base:8.1f}")
    w = np.zeros((n, 4), np.float32)
    w[:, :3] = np.random.default_rng(1).standard_normal((n, 3))
    d_w = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=w)
    cols = [cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(w[:, j]))
            for j in range(3)]
    t_soa = _best(queue, cl.Kernel(prg, "soa"), n, (*cols, d_out), a.repeat)
    t_aos = _best(queue, cl.Kernel(prg, "aos"), n, (d_w, d_out), a.repeat)
    print(f"loads: three float arrays (SoA) {t_soa / n * 1e9:.3f} ns/element, one float4 array "
          f"(AoS) {t_aos / n * 1e9:.3f} ns/element: AoS/SoA = {t_aos / t_soa:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
