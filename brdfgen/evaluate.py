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
from .precision import check_precision_range

__all__ = ["evaluate", "check_directions", "check_direction_pairs"]

BACKENDS = ("opencl", "numpy")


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
    a = direction_array(w, name).astype(np.float64, copy=False)
    if not np.all(np.isfinite(a)):
        raise InputError(name, "contains NaN or infinity")
    with np.errstate(over="ignore"):      # |w| = inf for huge components: refused below
        norm = np.sqrt(np.sum(a * a, axis=-1))
    bad = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if np.any(bad):
        raise InputError(name, f"must be unit vectors (|w| = 1 ± {UNIT_TOLERANCE}); "
                         f"found |w| = {norm[bad].flat[0]:.6g}")
    return a


#: NumPy back-end: direction pairs per chunk, so the twin's float64 temporaries stay at a
#: few hundred MiB whatever N is (it allocated ~0.5 KB a pair at once before).
NUMPY_CHUNK = 1 << 16


def direction_array(w, name: str) -> np.ndarray:
    """``w`` as an array (..., 3) of float32 or float64 (other numbers become float64);
    the shape is checked here, the values where they are read (kernels/eval_pairs.cl, or
    :func:`check_directions` for the NumPy back-end)."""
    a = w if isinstance(w, np.ndarray) and w.dtype in (np.float32, np.float64) else None
    if a is None:
        try:
            a = np.asarray(w, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(name, "must be an array of shape (..., 3) of numbers") from None
    if a.ndim == 0 or a.shape[-1] != 3:
        raise InputError(name, f"must have shape (..., 3), got {a.shape}")
    return a


def _pair_rows(a: np.ndarray, shape: tuple) -> np.ndarray:
    """Rows (N, 3) of a broadcast to shape + (3,), C-contiguous; (1, 3) when a is one
    direction for every pair (the kernels broadcast it themselves: no copy)."""
    if a.size == 3 and int(np.prod(shape)) != 1:
        return np.ascontiguousarray(a.reshape(1, 3))
    return np.ascontiguousarray(np.broadcast_to(a, shape + (3,)).reshape(-1, 3))


def _raise_not_unit(arrays: dict):
    """The callback for a row the kernels flagged as not a unit vector: re-checks that row
    with :func:`check_directions`, whose InputError names the array and the value.  The
    kernels test |w|² in the input's precision, so the two verdicts can differ only within
    rounding at the tolerance's edge; check_directions' (the documented rule) wins."""
    def fail(name, index):
        check_directions(arrays[name][index], name)
    return fail


def evaluate(material, wi, wo, backend: str = "opencl", precision: str = "float64",
             device: str | None = None, options=None) -> np.ndarray:
    """f(wi, wo) of ``material`` in 1/sr, shape (..., 3) (RGB), without the cosine.

    wi, wo: unit vectors (..., 3) in the surface frame (z = normal), broadcast together;
    float32 and float64 arrays are read in place.  backend: "opencl" or "numpy" (float64
    reference; ``precision`` then only sets the output dtype).  precision: "float32" or
    "float64".  device: OpenCL device spec (see :mod:`brdfgen.cl.runtime`).  options:
    :class:`brdfgen.options.ModelOptions` or a dict of its fields (layered stacks only).
    Pairs with either direction at or below the horizon give 0.  Memory beyond the inputs
    and the result is bounded (both back-ends work in chunks).
    """
    from .options import ModelOptions
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    if backend not in BACKENDS:
        raise InputError("backend", f"{backend!r} is not one of {', '.join(BACKENDS)}")
    dtype = precision_dtype(precision)
    wi, wo = direction_array(wi, "wi"), direction_array(wo, "wo")
    try:
        shape = np.broadcast_shapes(wi.shape[:-1], wo.shape[:-1])
    except ValueError:
        raise InputError("wo", f"shape {wo.shape} does not broadcast with wi {wi.shape}") \
            from None
    rows = {"wi": _pair_rows(wi, shape), "wo": _pair_rows(wo, shape)}
    if backend == "numpy":
        out = _numpy_chunks(material, rows["wi"], rows["wo"], options, dtype)
    else:
        from .cl.runtime import get_runtime
        check_precision_range(material, precision)
        rt = get_runtime(device)
        rt.check_precision(precision)
        bounds = ((1.0 - UNIT_TOLERANCE) ** 2, (1.0 + UNIT_TOLERANCE) ** 2)
        if options.runs_recursion(material):
            from .layered import evaluate_layered_pairs
            out = evaluate_layered_pairs(material, rows["wi"], rows["wo"], precision, device,
                                         options, bounds, _raise_not_unit(rows))
        else:
            out = _single_interface_opencl(material, rows["wi"], rows["wo"], precision,
                                           device, bounds, _raise_not_unit(rows))
    return out.reshape(shape + (3,))


def _numpy_chunks(material, wi, wo, options, dtype) -> np.ndarray:
    """The float64 twin over chunks of NUMPY_CHUNK pairs, each validated as it is read."""
    n = max(wi.shape[0], wo.shape[0])
    out = np.empty((n, 3), dtype)
    for start in range(0, n, NUMPY_CHUNK):
        stop = min(start + NUMPY_CHUNK, n)
        a = check_directions(wi if wi.shape[0] == 1 else wi[start:stop], "wi")
        b = check_directions(wo if wo.shape[0] == 1 else wo[start:stop], "wo")
        a, b = np.broadcast_arrays(a, b)
        if options.runs_recursion(material):
            from .layered import evaluate_layered
            out[start:stop] = evaluate_layered(material, a, b, backend="numpy",
                                               options=options)
        else:
            out[start:stop] = _single_interface_numpy(material, a, b)
    return out


def _single_interface_numpy(material: Material, wi, wo) -> np.ndarray:
    from .reference.microfacet_interface import interface_reflection_rgb
    p = material.pack()[0]
    return interface_reflection_rgb(wi, wo, p[LAYER_ALPHA_X], p[LAYER_ALPHA_Y],
                                    p[LAYER_COS_PHI], p[LAYER_SIN_PHI],
                                    p[LAYER_ETA:LAYER_ETA + 3], p[LAYER_K:LAYER_K + 3])


def _single_interface_opencl(material: Material, wi, wo, precision, device, bounds,
                             on_not_unit) -> np.ndarray:
    from .cl.launch import run_pairs_kernel
    from .reference.microfacet_interface import fresnel_case
    dtype = precision_dtype(precision)
    p = material.pack()[0]
    args = [dtype.type(x) for x in (p[LAYER_ALPHA_X], p[LAYER_ALPHA_Y], p[LAYER_COS_PHI],
                                    p[LAYER_SIN_PHI], *p[LAYER_ETA:LAYER_ETA + 3],
                                    *p[LAYER_K:LAYER_K + 3])]
    kernel = PAIR_KERNELS[fresnel_case(p[LAYER_ETA:LAYER_ETA + 3], p[LAYER_K:LAYER_K + 3])]
    return run_pairs_kernel("eval_pairs.cl", kernel, args, wi, wo, precision, device,
                            unit_bounds=bounds, on_not_unit=on_not_unit)


#: kernels/eval_pairs.cl's single-interface kernel per Fresnel case (FRESNEL_CASE_*).
PAIR_KERNELS = {0: "eval_interface_pairs_dielectric", 1: "eval_interface_pairs_conductor",
                2: "eval_interface_pairs_dielectric_rgb"}
