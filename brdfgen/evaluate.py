"""Evaluate a material's BRDF at direction pairs: the public ``brdfgen.evaluate``.

Back-ends: ``"opencl"`` (the kernels in ``kernels/``, float32 or float64) and ``"numpy"``
(the float64 reference twins in :mod:`brdfgen.reference`).  Both follow DESIGN.md §1:
f(wi, wo) in 1/sr, no cosine, directions in the surface frame.
"""

from __future__ import annotations

import numpy as np

from .cl.runtime import precision_dtype
from .conventions import UNIT_TOLERANCE
from .errors import InputError
from .material import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_ETA, LAYER_K, \
    LAYER_SIN_PHI, Material

__all__ = ["evaluate", "check_directions", "check_direction_pairs"]

BACKENDS = ("opencl", "numpy")
#: Direction pairs per kernel launch: bounds device and host memory for huge inputs.
CHUNK = 1 << 21


def check_direction_pairs(wi, wo) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Validated unit vectors wi, wo broadcast together and flattened to (N, 3) each, and
    the broadcast shape (without the trailing 3) to reshape results to."""
    wi = check_directions(wi, "wi")
    wo = check_directions(wo, "wo")
    try:
        shape = np.broadcast_shapes(wi.shape[:-1], wo.shape[:-1])
    except ValueError:
        raise InputError("wo", f"shape {wo.shape} does not broadcast with wi {wi.shape}") \
            from None
    return (np.broadcast_to(wi, shape + (3,)).reshape(-1, 3),
            np.broadcast_to(wo, shape + (3,)).reshape(-1, 3), shape)


def check_directions(w, name: str) -> np.ndarray:
    """Validate an array (..., 3) of unit vectors; returns it as float64."""
    try:
        a = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(name, "must be an array of shape (..., 3) of numbers") from None
    if a.ndim == 0 or a.shape[-1] != 3:
        raise InputError(name, f"must have shape (..., 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(name, "contains NaN or infinity")
    norm = np.sqrt(np.sum(a * a, axis=-1))
    bad = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if np.any(bad):
        raise InputError(name, f"must be unit vectors (|w| = 1 ± {UNIT_TOLERANCE}); "
                         f"found |w| = {norm[bad].flat[0]:.6g}")
    return a


def evaluate(material, wi, wo, backend: str = "opencl", precision: str = "float64",
             device: str | None = None, options=None, model: str = "analytic",
             calibration=None) -> np.ndarray:
    """f(wi, wo) of ``material`` in 1/sr, shape (..., 3) (RGB), without the cosine.

    wi, wo: unit vectors (..., 3) in the surface frame (z = normal), broadcast together.
    backend: "opencl" or "numpy" (float64 reference; ``precision`` then only sets the
    output dtype).  precision: "float32" or "float64".  device: OpenCL device spec (see
    :mod:`brdfgen.cl.runtime`).  options: :class:`brdfgen.options.ModelOptions` or a dict
    of its fields (layered stacks only).  model: "analytic" (the layered model) or
    "calibrated" (the analytic model corrected by the Monte Carlo reference,
    docs/calibrated.md); calibration: for the calibrated model, a
    :class:`brdfgen.calibrated.Calibration` or its settings
    (:class:`~brdfgen.calibrated.CalibrationSettings` or a dict; None: the defaults) -- it
    is computed once per material and settings and cached on disk.  Pairs with either
    direction at or below the horizon give 0.
    """
    from .options import ModelOptions
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    if backend not in BACKENDS:
        raise InputError("backend", f"{backend!r} is not one of {', '.join(BACKENDS)}")
    dtype = precision_dtype(precision)
    from .calibrated import check_model
    check_model(model)
    if model == "calibrated":
        from .calibrated import evaluate_calibrated, resolve_calibration
        cal = resolve_calibration(material, calibration, options, device)
        wi, wo, shape = check_direction_pairs(wi, wo)
        out = evaluate_calibrated(material, wi, wo, cal, options, backend, precision, device)
        return out.astype(dtype, copy=False).reshape(shape + (3,))
    if calibration is not None:
        raise InputError("calibration", "only the calibrated model takes a calibration "
                         "(model='calibrated')")
    wi, wo, shape = check_direction_pairs(wi, wo)
    if options.runs_recursion(material):
        from .layered import evaluate_layered
        out = evaluate_layered(material, wi, wo, backend=backend, precision=precision,
                               device=device, options=options)
    elif backend == "numpy":
        out = _single_interface_numpy(material, wi, wo)
    else:
        out = _single_interface_opencl(material, wi, wo, precision, device)
    return out.astype(dtype, copy=False).reshape(shape + (3,))


def _single_interface_numpy(material: Material, wi, wo) -> np.ndarray:
    from .reference.microfacet_interface import interface_reflection_rgb
    p = material.pack()[0]
    return interface_reflection_rgb(wi, wo, p[LAYER_ALPHA_X], p[LAYER_ALPHA_Y],
                                    p[LAYER_COS_PHI], p[LAYER_SIN_PHI],
                                    p[LAYER_ETA:LAYER_ETA + 3], p[LAYER_K:LAYER_K + 3])


def _single_interface_opencl(material: Material, wi, wo, precision, device) -> np.ndarray:
    from .cl.launch import run_pairs_kernel
    from .cl.runtime import get_runtime
    from .model import material_kernel_args
    args = material_kernel_args(material, None, get_runtime(device), precision)
    return run_pairs_kernel("eval_brdf.cl", "eval_material", args, wi, wo, precision, device,
                            chunk=CHUNK)
