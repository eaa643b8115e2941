"""The material model on the device: the arguments of kernels that call ``material_brdf``
(material.h), the lobe-cache tabulation, and :func:`device_brdf`, the one call that
evaluates a material's BRDF on the device at direction pairs.

Building the arguments (:func:`material_args`) uploads the packed layers and LUTs and
launches nothing; tabulating the lobe cache (:func:`tabulate_lobe_cache`) is its own,
visible step: one launch of ``layered_lobe_table`` (eval_brdf.cl).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .cl.launch import run_pairs_kernel
from .cl.runtime import get_runtime
from .errors import InputError
from .lut.model import model_luts
from .material import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_ETA, LAYER_K, \
    LAYER_SIN_PHI, MAX_INTERFACES, Interface, Material
from .options import OPT_REFRACTED, ModelOptions
from .precision import check_precision_range, device_layers
from .refracted import refracted_tables, refracted_tile_records
from .statistical_cap import material_statistical_cap
from .reference.lobe_cache import LOBE_RECORD
from .reference.refracted import REFR_MATCHED
from .reference.microfacet_interface import FRESNEL_CASE_CONDUCTOR, \
    FRESNEL_CASE_DIELECTRIC, FRESNEL_CASE_DIELECTRIC_RGB, fresnel_case

#: Default lobe-cache size for tables (uniform in μ0; the interpolation error this gives is
#: reported by the accuracy benchmark and bounded in tests/test_lobe_cache.py).
TABLE_LOBE_CACHE_NODES = 4096

__all__ = ["MaterialArgs", "material_args", "optical_stack", "optical_layers", "index_matched", "tabulate_lobe_cache", "device_brdf",
           "device_interface_brdf", "top_interface_args", "TABLE_LOBE_CACHE_NODES"]


#: largest refracted-lobe weight uploaded in float32 (material_args): b_i b_o = 1e24
#: times a sharp lobe's D G2 (≲ 1e10) stays below float32's 3.4e38
F32_WEIGHT_MAX = 1e12


def index_matched(material: Material, i: int) -> bool:
    """Whether layer i of ``material`` is an optically absent interface: a dielectric
    (k = 0) whose IOR matches that of the medium above it (1 for the top, else the
    channel mean of the dielectric interface above, as the kernels take it) to within
    REFR_MATCHED on every channel, not the last layer, with no medium directly above or
    below it (removing it must leave a valid stack: media sit between two interfaces)."""
    layers = material.layers
    layer = layers[i]
    if not isinstance(layer, Interface) or layer.is_conductor or i == len(layers) - 1:
        return False
    if any(layer.k) or not isinstance(layers[i + 1], Interface) or \
            (i > 0 and not isinstance(layers[i - 1], Interface)):
        return False
    n_above = 1.0 if i == 0 else float(np.mean(layers[i - 1].eta))
    return all(abs(e / n_above - 1.0) < REFR_MATCHED for e in layer.eta)


def optical_layers(material: Material) -> tuple:
    """Indices (into ``material.layers``) of the layers :func:`optical_stack` keeps, in
    order: the optically absent interfaces (:func:`index_matched`) removed one at a time
    from the top, since removing one changes the medium above the next."""
    kept = list(range(len(material.layers)))
    while True:
        stack = Material([material.layers[i] for i in kept]) if len(kept) < \
            len(material.layers) else material
        drop = next((i for i in range(len(kept)) if index_matched(stack, i)), None)
        if drop is None:
            return tuple(kept)
        del kept[drop]


def optical_stack(material: Material) -> Material:
    """``material`` without its optically absent interfaces (:func:`index_matched`): an
    index-matched interface neither reflects nor refracts, so the light meets the stack
    below it as if it were not there -- removed before any model sees the stack, every
    option set meets the index-matched limit exactly (issue 13; docs/accuracy.md "Energy
    and limits").  ``material`` itself (same object) where nothing is removed
    (:func:`optical_layers` says which layers stay)."""
    kept = optical_layers(material)
    if len(kept) == len(material.layers):
        return material
    return Material([material.layers[i] for i in kept], name=material.name,
                    description=material.description)


def _cl():
    # pyopencl is imported when a kernel is prepared, not with brdfgen: `import brdfgen`
    # and `brdfgen --version` must start without loading an OpenCL stack
    import pyopencl as cl
    return cl


@dataclass(frozen=True)
class MaterialArgs:
    """The device arguments of MATERIAL_PARAMS (material.h), by name.

    layers: the packed stack (layer_layout.h), n_layers its rows; lut_fgd, lut_tir: packed
    LUTs (1-element dummies when unused); options: the option bits (model_options.h);
    lobe_cache, lobe_cache_nodes: the tabulated lobes (a dummy and 0: the recursion runs
    per pair), or with the refracted lobes (OPT_REFRACTED) their direction cache
    (refracted.h, always present); lobe_weights: the refracted lobes' weight table, or the
    statistical lobes' energy cap table (statistical_cap.h; a dummy where the recursion
    does not run); tile_records: with the refracted lobes the direction cache and weight
    table laid out for the tile kernels (refracted_rows.h, brdfgen.refracted
    refracted_tile_records), else a dummy.  Buffers are pyopencl Buffers, scalars numpy
    int32."""

    layers: object
    n_layers: np.int32
    lut_fgd: object
    lut_tir: object
    options: np.int32
    lobe_cache: object
    lobe_cache_nodes: np.int32
    lobe_weights: object
    tile_records: object

    def kernel_args(self) -> tuple:
        """MATERIAL_PARAMS in order, to splice into a kernel call."""
        return (self.layers, self.n_layers, self.lut_fgd, self.lut_tir, self.options,
                self.lobe_cache, self.lobe_cache_nodes, self.lobe_weights)

    def recursion_args(self) -> tuple:
        """(layers, n_layers, lut_fgd, lut_tir, options): what the kernels that run the
        recursion alone take (layered_lobe_table, layered_lobe_records_at)."""
        return (self.layers, self.n_layers, self.lut_fgd, self.lut_tir, self.options)

    def capped_recursion_args(self) -> tuple:
        """recursion_args and the statistical lobes' energy cap table: what
        eval_layered_pairs takes."""
        return self.recursion_args() + (self.lobe_weights,)


def material_args(material: Material, options: ModelOptions | None, runtime, precision: str,
                  luts: dict | None = None) -> MaterialArgs:
    """The arguments of ``material`` under ``options`` for ``runtime``'s device, uploaded
    in ``precision``, without a lobe cache (the exact recursion per pair); the stack as the
    models see it, without optically absent interfaces (:func:`optical_stack`).

    luts: name -> packed float64 array (brdfgen.lut device packing) for the LUTs the
    options need; None loads the model's own (:func:`brdfgen.lut.model_luts`).  A
    1-element dummy buffer stands in for unused ones; a needed LUT that is missing is an
    error.
    """
    cl = _cl()
    options = options or ModelOptions()
    dtype = runtime.check_precision(precision)
    material = optical_stack(material)

    def buf(a):
        a = np.ascontiguousarray(a, dtype=dtype).ravel()
        return cl.Buffer(runtime.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                         hostbuf=a)

    if luts is None:
        luts = model_luts(options, material)
    for name in options.luts_for(material):
        if name not in luts:
            raise InputError("luts", f"options {options.to_dict()} need the {name!r} LUT")
    dummy = np.zeros(1)
    # float32: refuse what it cannot hold, rewrite what it can exactly (brdfgen.precision)
    check_precision_range(material, precision)
    cache, nodes, weights, tile = dummy, 0, dummy, dummy
    if options.lobes == "statistical" and options.runs_recursion(material):
        # the statistical lobes' energy cap table (kernels/statistical_cap.h)
        weights = material_statistical_cap(material, options, luts)
    if options.lobes == "refracted" and options.runs_recursion(material):
        cache, weights = refracted_tables(material, options, luts)
        nodes = cache.shape[0]
        if dtype == np.float32:
            # a balanced weight b is the target energy over the lobe's raw energy, so a
            # lobe absorbed to nothing (exp(-σ d / μ) below 1e-38) has b beyond float32's
            # range: inf × a transmittance that is 0 in float32 gave NaN.  Clipped so that
            # b_i b_o times D G2 stays finite; what is clipped carries < 1e-12 of its
            # target in float64 and is 0 in float32 anyway.
            weights = np.clip(weights, -F32_WEIGHT_MAX, F32_WEIGHT_MAX)
        tile = refracted_tile_records(cache, weights)
    return MaterialArgs(buf(device_layers(material, precision)), np.int32(len(material.layers)),
                        buf(luts.get("fgd", dummy)), buf(luts.get("tir", dummy)),
                        np.int32(options.bits()), buf(cache), np.int32(nodes), buf(weights),
                        buf(tile))


def tabulate_lobe_cache(args: MaterialArgs, runtime, precision: str,
                        nodes: int) -> MaterialArgs:
    """``args`` with the lobe cache: the lobes tabulated on ``nodes`` ≥ 2 nodes of μ0 by one
    launch of layered_lobe_table (layered.h "Lobe cache"), to be interpolated per pair --
    what tables use.  Only meaningful where the recursion runs
    (:meth:`ModelOptions.runs_recursion`)."""
    if nodes < 2:
        raise InputError("lobe_cache_nodes", f"must be 0 or >= 2, got {nodes}")
    if int(args.options) & OPT_REFRACTED:
        return args          # the refracted lobes' direction cache is always there
    cl = _cl()
    dtype = runtime.check_precision(precision)
    cache = cl.Buffer(runtime.context, cl.mem_flags.READ_WRITE,
                      nodes * MAX_INTERFACES * LOBE_RECORD * dtype.itemsize)
    kernel = runtime.kernel("eval_brdf.cl", "layered_lobe_table", precision)
    kernel(runtime.queue, (nodes,), None, *args.recursion_args(), np.int32(nodes), cache)
    return replace(args, lobe_cache=cache, lobe_cache_nodes=np.int32(nodes))


def device_brdf(material: Material, wi, wo, options: ModelOptions | None = None,
                precision: str = "float64", device: str | None = None, luts: dict | None = None,
                args: MaterialArgs | None = None) -> np.ndarray:
    """f(wi, wo) (N, 3) of ``material`` from the device (kernel eval_material, which calls
    material_brdf): wi, wo (N, 3) validated unit vectors in the surface frame, values in
    1/sr in the precision's dtype.  args: prepared arguments of this material and options
    (:func:`material_args`, possibly with a lobe cache) to reuse across calls; else they
    are built from ``options`` and ``luts``."""
    if args is None:
        args = material_args(material, options, get_runtime(device), precision, luts)
    return run_pairs_kernel("eval_brdf.cl", "eval_material", args.kernel_args(), wi, wo,
                            precision, device)


#: kernels/eval_pairs.cl's single-interface pair kernel for each Fresnel case.
INTERFACE_PAIR_KERNELS = {FRESNEL_CASE_DIELECTRIC: "eval_interface_pairs_dielectric",
                          FRESNEL_CASE_CONDUCTOR: "eval_interface_pairs_conductor",
                          FRESNEL_CASE_DIELECTRIC_RGB: "eval_interface_pairs_dielectric_rgb"}


def top_interface_args(material: Material, precision: str) -> tuple[list, int]:
    """The top interface as the pair kernels take it -- scalars α_x, α_y, cos φ, sin φ,
    η (RGB), k (RGB) in the precision's dtype -- and its Fresnel case (FRESNEL_CASE_*)."""
    check_precision_range(material, precision)
    dtype = np.dtype(precision)
    p = device_layers(material, precision)[0]
    eta, k = p[LAYER_ETA:LAYER_ETA + 3], p[LAYER_K:LAYER_K + 3]
    scalars = [dtype.type(x) for x in (p[LAYER_ALPHA_X], p[LAYER_ALPHA_Y], p[LAYER_COS_PHI],
                                       p[LAYER_SIN_PHI], *eta, *k)]
    return scalars, fresnel_case(eta, k)


def device_interface_brdf(material: Material, wi, wo, precision: str = "float64",
                          device: str | None = None, unit_bounds=None,
                          on_not_unit=None) -> np.ndarray:
    """f(wi, wo) (N, 3) of a single interface with the exact top lobe (what material_brdf
    computes for it) by the vectorised pair kernel (kernels/eval_pairs.cl); wi, wo: (N, 3)
    or (1, 3) direction rows, read in place and checked against unit_bounds as they are
    read (brdfgen.cl.launch.run_pairs_kernel)."""
    scalars, case = top_interface_args(material, precision)
    return run_pairs_kernel("eval_pairs.cl", INTERFACE_PAIR_KERNELS[case], scalars, wi, wo,
                            precision, device, unit_bounds=unit_bounds, on_not_unit=on_not_unit)
