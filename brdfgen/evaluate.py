"""Evaluate a material's BRDF at direction pairs: the public ``brdfgen.evaluate``.

Back-ends: ``"opencl"`` (the kernels in ``kernels/``, float32 or float64:
:func:`brdfgen.model.device_brdf`) and ``"numpy"`` (the float64 reference twins in
:mod:`brdfgen.reference`).  Both follow docs/design.md §1: f(wi, wo) in 1/sr, no cosine,
directions in the surface frame.
"""

from __future__ import annotations

import numpy as np

from .cl.runtime import precision_dtype
from .directions import check_direction_pairs
from .errors import InputError
from .layered import evaluate_layered
from .material import Material
from .model import device_brdf
from .options import ModelOptions
from .reference.lobe_cache import top_interface_brdf

__all__ = ["evaluate"]

BACKENDS = ("opencl", "numpy")


def evaluate(material, wi, wo, backend: str = "opencl", precision: str = "float64",
             device: str | None = None, options=None) -> np.ndarray:
    """f(wi, wo) of ``material`` in 1/sr, shape (..., 3) (RGB), without the cosine.

    wi, wo: unit vectors (..., 3) in the surface frame (z = normal), broadcast together.
    backend: "opencl" or "numpy" (float64 reference; ``precision`` then only sets the
    output dtype).  precision: "float32" or "float64".  device: OpenCL device spec (see
    :mod:`brdfgen.cl.runtime`).  options: :class:`brdfgen.options.ModelOptions` or a dict
    of its fields (layered stacks only).  Pairs with either direction at or below the
    horizon give 0.
    """
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    if backend not in BACKENDS:
        raise InputError("backend", f"{backend!r} is not one of {', '.join(BACKENDS)}")
    dtype = precision_dtype(precision)
    wi, wo, shape = check_direction_pairs(wi, wo)
    if options.runs_recursion(material):
        out = evaluate_layered(material, wi, wo, backend=backend, precision=precision,
                               device=device, options=options)
    elif backend == "numpy":
        out = top_interface_brdf(wi, wo, material.pack())
    else:
        out = device_brdf(material, wi, wo, options, precision, device)
    return out.astype(dtype, copy=False).reshape(shape + (3,))
