"""Evaluate a material's BRDF at direction pairs: the public ``brdfgen.evaluate``.

Back-ends: ``"opencl"`` (the kernels in ``kernels/``, float32 or float64:
:func:`brdfgen.model.device_brdf`) and ``"numpy"`` (the float64 reference twins in
:mod:`brdfgen.reference`).  Both follow docs/design.md §1: f(wi, wo) in 1/sr, no cosine,
directions in the surface frame.
"""

from __future__ import annotations

import numpy as np

from .cl.runtime import precision_dtype
from .conventions import UNIT_TOLERANCE
from .directions import check_directions, direction_array
from .errors import InputError
from .layered import evaluate_layered, evaluate_layered_pairs
from .material import Material
from .model import device_interface_brdf, optical_stack
from .options import ModelOptions
from .precision import check_precision_range
from .reference.lobe_cache import top_interface_brdf

__all__ = ["evaluate", "lobes"]

BACKENDS = ("opencl", "numpy")


#: NumPy back-end: direction pairs per chunk, so the twin's float64 temporaries stay at a
#: few tens of MiB whatever N is (it allocated ~0.5 KB a pair at once before).
NUMPY_CHUNK = 1 << 16


def _pair_rows(a: np.ndarray, shape: tuple) -> np.ndarray:
    """Rows (N, 3) of a broadcast to shape + (3,), C-contiguous (no copy when a already
    is); (1, 3) when a is one direction for every pair (the kernels broadcast it)."""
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
             device: str | None = None, options=None, model: str = "analytic",
             calibration=None) -> np.ndarray:
    """f(wi, wo) of ``material`` in 1/sr, shape (..., 3) (RGB), without the cosine.

    wi, wo: unit vectors (..., 3) in the surface frame (z = normal), broadcast together;
    float32 and float64 arrays are read in place.  backend: "opencl" or "numpy" (float64
    reference; ``precision`` then only sets the output dtype).  precision: "float32" or
    "float64".  device: OpenCL device spec (see :mod:`brdfgen.cl.runtime`).  options:
    :class:`brdfgen.options.ModelOptions` or a dict of its fields (layered stacks only;
    None: ModelOptions(), or for the calibrated model its base,
    brdfgen.calibrated.BASE_OPTIONS).  Pairs with either direction at or below the horizon give 0.  Memory beyond the inputs
    and the result is bounded (both back-ends work in chunks).  Layered stacks in batches
    of LOBE_CACHE_MIN_PAIRS or more are rendered from the lobe cache
    (:func:`brdfgen.layered.evaluate_layered_pairs`).  model: "analytic" (the layered
    model) or "calibrated" (the analytic model corrected by the Monte Carlo reference,
    docs/calibrated.md); calibration: for the calibrated model, a
    :class:`brdfgen.calibrated.Calibration` or its settings
    (:class:`~brdfgen.calibrated.CalibrationSettings` or a dict; None: the defaults) --
    computed once per material and settings, then read from the on-disk cache.
    """
    # the stack as the models see it: index-matched interfaces removed (docs/accuracy.md
    # "Energy and limits"), on both back-ends alike
    material = optical_stack(Material.coerce(material))
    from .calibrated import base_options, check_model
    check_model(model)
    # None: the model's own defaults (the calibrated model corrects its base options)
    options = base_options(options, model)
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
    from .calibrated import resolve_model
    cal = resolve_model(material, options, model, calibration, device)
    if backend == "numpy":
        out = _numpy_chunks(material, rows["wi"], rows["wo"], options, dtype, cal)
    else:
        check_precision_range(material, precision)
        bounds = ((1.0 - UNIT_TOLERANCE) ** 2, (1.0 + UNIT_TOLERANCE) ** 2)
        check = dict(unit_bounds=bounds, on_not_unit=_raise_not_unit(rows))
        if cal is not None:
            from .calibrated.model import calibrated_pairs
            out = calibrated_pairs(material, rows["wi"], rows["wo"], cal, options, precision,
                                   device, **check)
        elif options.runs_recursion(material):
            out = evaluate_layered_pairs(material, rows["wi"], rows["wo"], precision, device,
                                         options, **check)
        else:
            out = device_interface_brdf(material, rows["wi"], rows["wo"], precision, device,
                                        **check)
    return out.reshape(shape + (3,))


def _numpy_chunks(material, wi, wo, options, dtype, calibration=None) -> np.ndarray:
    """The float64 twin over chunks of NUMPY_CHUNK pairs, each validated as it is read;
    with ``calibration`` the calibrated model (the twin of kernels/calibration.h on top)."""
    packed = None if calibration is None else calibration.pack()
    n = max(wi.shape[0], wo.shape[0])
    out = np.empty((n, 3), dtype)
    for start in range(0, n, NUMPY_CHUNK):
        stop = min(start + NUMPY_CHUNK, n)
        a = check_directions(wi if wi.shape[0] == 1 else wi[start:stop], "wi")
        b = check_directions(wo if wo.shape[0] == 1 else wo[start:stop], "wo")
        a, b = np.broadcast_arrays(a, b)
        if options.runs_recursion(material):
            f = evaluate_layered(material, a, b, backend="numpy", options=options)
        else:
            f = top_interface_brdf(a, b, material.pack())
        if packed is not None:
            from .reference.calibration import calibrated_brdf
            f = calibrated_brdf(packed, f, top_interface_brdf(a, b, material.pack()), a, b)
        out[start:stop] = f
    return out


def lobes(material, w, options: ModelOptions | dict | None = None, backend: str = "numpy",
          lut_names=None, model: str = "analytic", calibration=None) -> list:
    """The lobes of ``material`` for the direction w that drives the recursion
    (:func:`brdfgen.layered.lobes`: one :class:`~brdfgen.layered.Lobe` per interface, top
    first; arguments as there).

    model="calibrated" (docs/calibrated.md): the same lobes with every energy replaced by
    what the calibration's Monte Carlo walks measured for light from w (the albedo of the
    paths whose deepest interface is the lobe's), interpolated between incident nodes; the
    shapes stay the analytic ones.  calibration: as for :func:`evaluate`.
    """
    from .calibrated import base_options, check_model, resolve_model
    from .layered import lobes as analytic_lobes
    material = Material.coerce(material)
    options = base_options(options, check_model(model))
    cal = resolve_model(material, options, model, calibration)
    out = analytic_lobes(material, w, options, backend, lut_names)
    if cal is None:
        return out
    from .calibrated.model import calibrated_lobes
    return calibrated_lobes(out, cal, np.asarray(w, np.float64).reshape(3))
