"""The analytic layered model behind ``brdfgen.evaluate`` and ``brdfgen.lobes``.

Kernel: ``kernels/layered.h`` (called through ``material_brdf`` in material.h); float64 twin:
:mod:`brdfgen.reference.layered`.  Options: :class:`brdfgen.options.ModelOptions`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .errors import InputError
from .material import Material
from .options import OPT_EXACT_TOP, OPT_HALF_VECTOR, ModelOptions

__all__ = ["evaluate_layered", "evaluate_layered_pairs", "lobes", "Lobe", "model_luts"]


@lru_cache(maxsize=None)
def _packed_model_lut(name: str) -> np.ndarray:
    # once per process: model_lut reads the on-disk cache (baking it the first time ever)
    from .lut import model_lut, pack_for_device
    packed = pack_for_device(model_lut(name))
    packed.setflags(write=False)
    return packed


def model_luts(options: ModelOptions, material: Material | None = None) -> dict:
    """Packed device/twin arrays of the LUTs the options need (name -> float64 array);
    with ``material``, only those evaluating it needs (ModelOptions.luts_for)."""
    names = options.needs_luts if material is None else options.luts_for(material)
    return {name: _packed_model_lut(name) for name in names}


def _dummy():
    return np.zeros(1)


def evaluate_layered(material: Material, wi, wo, backend="opencl", precision="float64",
                     device=None, options: ModelOptions | None = None) -> np.ndarray:
    """f(wi, wo) (N, 3) of any stack; wi, wo (N, 3) validated unit vectors."""
    options = options or ModelOptions()
    luts = model_luts(options)
    if backend == "numpy":
        from .reference.layered import layered_brdf
        return layered_brdf(wi, wo, material.pack(), len(material.layers),
                            luts.get("fgd", _dummy()), luts.get("tir", _dummy()), options.bits())
    from .cl.launch import run_pairs_kernel
    from .cl.runtime import get_runtime
    from .model import material_kernel_args
    args = material_kernel_args(material, options, get_runtime(device), precision, luts)
    return run_pairs_kernel("eval_brdf.cl", "eval_material", args, wi, wo, precision, device)


#: Batches of at least this many pairs are evaluated from the lobe cache (layered.h: the
#: lobes tabulated once over μ0 on TABLE_LOBE_CACHE_NODES nodes, ~4 ms, then per pair only
#: the lobes' D G2); smaller ones run the recursion in every pair.  The interpolation error
#: is the tables' (tests/test_lobe_cache.py bounds it; docs/performance.md).
LOBE_CACHE_MIN_PAIRS = 1 << 15


#: Lobe caches kept on the device for the materials evaluated last (a renderer evaluates
#: one material many times; the cache costs 4096 recursions, ~4-40 ms here, to rebuild).
LOBE_CACHES_KEPT = 8
_LOBE_CACHES: dict = {}


def evaluate_layered_pairs(material: Material, wi, wo, precision, device, options,
                           unit_bounds, on_not_unit) -> np.ndarray:
    """f(wi, wo) (N, 3) of a layered stack on the OpenCL device; wi, wo: (N, 3) or (1, 3)
    direction rows read in place and validated as they are read (brdfgen.cl.launch)."""
    from .cl.launch import run_pairs_kernel
    from .cl.runtime import get_runtime, precision_dtype
    from .material import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_ETA, LAYER_K, \
        LAYER_SIN_PHI
    from .model import TABLE_LOBE_CACHE_NODES, material_kernel_args
    from .precision import device_layers
    from .reference.microfacet_interface import fresnel_case
    rt = get_runtime(device)
    n = max(wi.shape[0], wo.shape[0])
    luts = model_luts(options, material)
    check = dict(unit_bounds=unit_bounds, on_not_unit=on_not_unit)
    if n < LOBE_CACHE_MIN_PAIRS:
        args = material_kernel_args(material, options, rt, precision, luts)[:5]
        return run_pairs_kernel("eval_brdf.cl", "eval_layered_pairs", args, wi, wo, precision,
                                device, **check)
    nodes = TABLE_LOBE_CACHE_NODES
    key = (id(rt), material.pack().tobytes(), options.bits(), precision, nodes)
    cache = _LOBE_CACHES.pop(key, None)
    if cache is None:
        cache = material_kernel_args(material, options, rt, precision, luts,
                                     lobe_cache_nodes=nodes)[-2]
    _LOBE_CACHES[key] = cache          # most recently used last
    while len(_LOBE_CACHES) > LOBE_CACHES_KEPT:
        _LOBE_CACHES.pop(next(iter(_LOBE_CACHES)))
    dtype = precision_dtype(precision)
    top = device_layers(material, precision)[0]
    bits = options.bits()
    exact_top = bool(bits & OPT_EXACT_TOP)
    args = [dtype.type(x) for x in (top[LAYER_ALPHA_X], top[LAYER_ALPHA_Y], top[LAYER_COS_PHI],
                                    top[LAYER_SIN_PHI], *top[LAYER_ETA:LAYER_ETA + 3],
                                    *top[LAYER_K:LAYER_K + 3])]
    args += [np.int32(bool(bits & OPT_HALF_VECTOR)), cache, np.int32(nodes)]
    defines = {"BRDFGEN_N_LOBES": len(material.interfaces),
               "BRDFGEN_FIRST_LOBE": int(exact_top),
               "BRDFGEN_FRESNEL_CASE": fresnel_case(top[LAYER_ETA:LAYER_ETA + 3],
                                                    top[LAYER_K:LAYER_K + 3])}
    return run_pairs_kernel("eval_brdf.cl", "eval_layered_cached_pairs", args, wi, wo,
                            precision, device, defines=defines, **check)


@dataclass
class Lobe:
    """One output lobe of the layered model: paths that reach ``interface`` and go no
    deeper.  energy: RGB albedo of the lobe; alpha_u, alpha_v: GGX roughness along its
    principal axes; orientation_deg: angle of the u axis from the surface tangent x
    (toward y), in [−90, 90); covariance: (a, b, c) of [[a, b], [b, c]] in h-space."""

    interface: int
    energy: np.ndarray
    alpha_u: float
    alpha_v: float
    orientation_deg: float
    covariance: np.ndarray


def lobes(material, w, options: ModelOptions | dict | None = None, backend: str = "numpy",
          lut_names=None) -> list:
    """The lobes of ``material`` for the direction that drives the recursion.

    w: a unit vector (3,) in the surface frame whose cosine μ0 = w·n starts the recursion:
    in the default "half" mode μ0 = |wi·h| (= cos θd), so pass any w with w·n = cos θd
    (for the specular configuration h = n, w = wo); in "view" mode pass the viewer
    direction wo.  Returns one :class:`Lobe` per interface,
    top first.  The numpy twin computes them (the kernel runs the same recursion inside
    every evaluation).
    """
    from .evaluate import check_directions
    from .reference.layered import layered_lobes, lobe_to_ggx
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    w = check_directions(w, "w").reshape(-1, 3)
    if w.shape[0] != 1:
        raise InputError("w", "give one direction (3,)")
    if not w[0, 2] > 0:
        raise InputError("w", "must point above the surface (w.z > 0)")
    if backend != "numpy":
        raise InputError("backend", "lobes are computed by the numpy twin; use 'numpy'")
    luts = model_luts(options)
    energy, cov = layered_lobes(material.pack(), w[:, 2], options.bits(),
                                luts.get("fgd", _dummy()), luts.get("tir", _dummy()))
    au, av, c, s = lobe_to_ggx(cov)
    out = []
    for k in range(energy.shape[1]):
        psi = np.degrees(np.arctan2(s[0, k], c[0, k]))
        psi = (psi + 90.0) % 180.0 - 90.0   # a lobe axis is a line: fold to [-90, 90)
        out.append(Lobe(k, energy[0, k].copy(), float(au[0, k]), float(av[0, k]), float(psi),
                        cov[0, k].copy()))
    return out
