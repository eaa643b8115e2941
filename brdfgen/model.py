"""Device arguments of a material for kernels that call ``material_brdf`` (material.h).

``material_kernel_args(material, options, runtime, precision)`` returns the buffers and
scalars that a kernel declared with ``MATERIAL_PARAMS`` expects, in order, ready to be
spliced into a kernel call.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .material import MAX_INTERFACES, Material
from .options import ModelOptions
from .precision import check_precision_range, device_layers
from .reference.layered import LOBE_RECORD

#: Default lobe-cache size for tables (uniform in μ0; the interpolation error this gives is
#: reported by the accuracy benchmark and bounded in tests/test_lobe_cache.py).
TABLE_LOBE_CACHE_NODES = 4096

__all__ = ["material_kernel_args"]


def material_kernel_args(material: Material, options: ModelOptions | None, runtime,
                         precision: str, luts: dict | None = None,
                         lobe_cache_nodes: int = 0) -> list:
    """[layers, n_layers, lut_fgd, lut_tir, option bits, lobe cache, cache nodes].

    luts: name -> packed float64 array (brdfgen.lut device packing) for the LUTs the
    options need; None loads the model's own (brdfgen.layered.model_luts).  A 1-element
    dummy buffer stands in for unused ones; a needed LUT that is missing is an error.
    lobe_cache_nodes: 0 evaluates the layered recursion per pair (exact); n ≥ 2 tabulates
    the lobes once on n nodes of μ0 and interpolates (layered.h "Lobe cache") — what tables
    use.  Ignored for single interfaces with the exact top lobe.
    """
    import pyopencl as cl

    options = options or ModelOptions()
    dtype = runtime.check_precision(precision)
    mf = cl.mem_flags
    ctx = runtime.context

    def buf(a):
        a = np.ascontiguousarray(a, dtype=dtype).ravel()
        return cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

    needed = options.luts_for(material)
    if luts is None:
        from .layered import model_luts
        luts = model_luts(options, material)
    for name in needed:
        if name not in luts:
            raise InputError("luts", f"options {options.to_dict()} need the {name!r} LUT")
    dummy = np.zeros(1)
    # float32: refuse what it cannot hold, rewrite what it can exactly (brdfgen.precision)
    check_precision_range(material, precision)
    args = [buf(device_layers(material, precision)), np.int32(len(material.layers)),
            buf(luts.get("fgd", dummy)), buf(luts.get("tir", dummy)), np.int32(options.bits())]
    if lobe_cache_nodes and options.runs_recursion(material):
        if lobe_cache_nodes < 2:
            raise InputError("lobe_cache_nodes", f"must be 0 or >= 2, got {lobe_cache_nodes}")
        cache = cl.Buffer(ctx, mf.READ_WRITE,
                          lobe_cache_nodes * MAX_INTERFACES * LOBE_RECORD * dtype.itemsize)
        kernel = runtime.kernel("eval_brdf.cl", "layered_lobe_table", precision)
        kernel(runtime.queue, (lobe_cache_nodes,), None, *args, np.int32(lobe_cache_nodes), cache)
        return args + [cache, np.int32(lobe_cache_nodes)]
    return args + [buf(dummy), np.int32(0)]
