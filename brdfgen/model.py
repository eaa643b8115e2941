"""Device arguments of a material for kernels that call ``material_brdf`` (material.h).

``material_kernel_args(material, options, runtime, precision)`` returns the buffers and
scalars that a kernel declared with ``MATERIAL_PARAMS`` expects, in order, ready to be
spliced into a kernel call.
"""

from __future__ import annotations

import numpy as np

from .material import Material
from .options import ModelOptions

__all__ = ["material_kernel_args"]


def material_kernel_args(material: Material, options: ModelOptions | None, runtime,
                         precision: str, luts: dict | None = None) -> list:
    """[layers buffer, n_layers, lut_fgd buffer, lut_tir buffer, option bits].

    luts: name -> packed float64 array (brdfgen.lut device packing) for the LUTs the
    options need; a 1-element dummy buffer stands in for unused ones.
    """
    import pyopencl as cl

    options = options or ModelOptions()
    dtype = runtime.check_precision(precision)
    mf = cl.mem_flags
    ctx = runtime.context

    def buf(a):
        a = np.ascontiguousarray(a, dtype=dtype).ravel()
        return cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

    luts = luts or {}
    dummy = np.zeros(1)
    return [buf(material.pack()), np.int32(len(material.layers)),
            buf(luts.get("fgd", dummy)), buf(luts.get("tir", dummy)), np.int32(options.bits())]
