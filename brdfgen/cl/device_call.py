"""Call inline device functions of a kernel header on NumPy arrays.

Used by the tests to compare every kernel function with its NumPy twin without writing a
test kernel per function (silx's trick: its OpenCL tests wrap one function in a kernel): a one-line body is wrapped in a
generated ``__kernel`` that reads structure-of-arrays inputs and writes the outputs.
"""

from __future__ import annotations

import numpy as np

from .runtime import Runtime

__all__ = ["call_device"]


def call_device(runtime: Runtime, headers, body: str, inputs: dict, outputs: dict,
                precision: str = "float64", rows: dict | None = None) -> dict:
    """Run ``body`` once per element on the device.

    inputs: name -> array of shape (n,) (a ``real``) or (n, 3) (a ``real3``); all share n.
    rows: name -> array (n, m): element i sees ``__global const real *name``, its row i
    (for functions that read packed arrays, e.g. a layer of layer_layout.h).
    outputs: name -> "real" | "real3" | "int" | "real[m]"; the body assigns them, e.g.
    ``{"d": "real"}`` with body ``"d = ggx_d(wm, ax, ay);"``; a "real[m]" output is a
    ``__global real *name`` to the element's m reals.
    Returns name -> array (n,), (n, 3) or (n, m) in the requested precision.
    """
    import pyopencl as cl
    import pyopencl.array as cla

    dtype = runtime.check_precision(precision)
    arrays = {k: np.asarray(v, dtype=dtype) for k, v in inputs.items()}
    row_arrays = {k: np.asarray(v, dtype=dtype) for k, v in (rows or {}).items()}
    n = {a.shape[0] for a in list(arrays.values()) + list(row_arrays.values())}
    if len(n) != 1:
        raise ValueError("all inputs must share their first dimension")
    n = n.pop()

    params, loads, stores, decls, bufs = [], [], [], [], []
    for name, a in arrays.items():
        if a.ndim == 2 and a.shape[1] == 3:
            comps = [f"{name}_{c}" for c in "xyz"]
            params += [f"__global const real *{c}" for c in comps]
            loads.append(f"real3 {name} = (real3)({comps[0]}[i], {comps[1]}[i], {comps[2]}[i]);")
            bufs += [np.ascontiguousarray(a[:, j]) for j in range(3)]
        else:
            params.append(f"__global const real *{name}_in")
            loads.append(f"real {name} = {name}_in[i];")
            bufs.append(np.ascontiguousarray(a.reshape(n)))
    for name, a in row_arrays.items():
        m = a.shape[1]
        params.append(f"__global const real *{name}_rows")
        loads.append(f"__global const real *{name} = {name}_rows + (size_t)i * {m};")
        bufs.append(np.ascontiguousarray(a.reshape(n * m)))
    out_bufs = {}
    for name, kind in outputs.items():
        if kind.startswith("real["):
            m = int(kind[5:-1])
            params.append(f"__global real *{name}_out")
            decls.append(f"__global real *{name} = {name}_out + (size_t)i * {m};")
            out_bufs[name] = ("rows", m)
        elif kind == "real3":
            comps = [f"{name}_out_{c}" for c in "xyz"]
            params += [f"__global real *{c}" for c in comps]
            decls.append(f"real3 {name} = (real3)(0, 0, 0);")
            stores += [f"{comps[j]}[i] = {name}.{'xyz'[j]};" for j in range(3)]
            out_bufs[name] = 3
        else:
            ctype = "int" if kind == "int" else "real"
            params.append(f"__global real *{name}_out")
            decls.append(f"{ctype} {name} = 0;")
            stores.append(f"{name}_out[i] = (real){name};")
            out_bufs[name] = 1
    includes = "\n".join(f'#include "{h}"' for h in (["brdfgen_real.h"] + list(headers)))
    src = (f"{includes}\n__kernel void brdfgen_call({', '.join(params)}, const int n)\n{{\n"
           f"    int i = get_global_id(0);\n    if (i >= n) return;\n    "
           + "\n    ".join(loads + decls) + f"\n    {{ {body} }}\n    "
           + "\n    ".join(stores) + "\n}\n")
    kernel = runtime.inline_kernel(src, "brdfgen_call", precision)
    q = runtime.queue
    dev_in = [cla.to_device(q, b) for b in bufs]
    dev_out = {name: [cla.empty(q, n * m[1], dtype)] if isinstance(m, tuple)
               else [cla.empty(q, n, dtype) for _ in range(m)] for name, m in out_bufs.items()}
    args = [b.data for b in dev_in]
    for name in outputs:
        args += [b.data for b in dev_out[name]]
    kernel(q, (max(n, 1),), None, *args, np.int32(n))
    result = {}
    for name, m in out_bufs.items():
        parts = [b.get() for b in dev_out[name]]
        if isinstance(m, tuple):
            result[name] = parts[0].reshape(n, m[1])
        else:
            result[name] = np.stack(parts, axis=-1) if m == 3 else parts[0]
    cl.enqueue_barrier(q)
    return result
