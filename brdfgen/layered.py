"""The analytic layered model behind ``brdfgen.evaluate`` and ``brdfgen.lobes``.

Kernel: ``kernels/layered.h`` (called through ``material_brdf`` in material.h); float64 twin:
:mod:`brdfgen.reference.layered`.  Options: :class:`brdfgen.options.ModelOptions`; LUTs:
:func:`brdfgen.lut.model_luts`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .directions import check_directions
from .errors import InputError
from .lut.model import model_luts
from .material import Interface, Material
from .cl.launch import run_pairs_kernel
from .cl.runtime import get_runtime
from .model import TABLE_LOBE_CACHE_NODES, device_brdf, material_args, tabulate_lobe_cache, \
    optical_layers, optical_stack, top_interface_args
from .options import OPT_EXACT_TOP, OPT_HALF_VECTOR, ModelOptions
from .refracted import refracted_cap_binds, refracted_tables
from .reference.covariance import cov_rotated_diag, roughness_to_variance
from .statistical_cap import material_statistical_cap
from .reference.layered import layered_brdf, layered_lobes, lobe_to_ggx
from .reference.refracted_rows import REFR_ROW_TILE

__all__ = ["evaluate_layered", "evaluate_layered_pairs", "lobes", "Lobe",
           "LOBE_CACHE_MIN_PAIRS"]


def _dummy():
    return np.zeros(1)


def evaluate_layered(material: Material, wi, wo, backend="opencl", precision="float64",
                     device=None, options: ModelOptions | None = None) -> np.ndarray:
    """f(wi, wo) (N, 3) of any stack through the layered model (statistical lobes: the
    recursion per pair, exact; refracted lobes: from the material's tables); wi, wo (N, 3)
    validated unit vectors."""
    options = options or ModelOptions()
    luts = model_luts(options)
    if backend == "numpy" and options.lobes == "refracted":
        from .reference.refracted import refracted_brdf
        cache, ms = refracted_tables(material, options, luts)
        return refracted_brdf(wi, wo, material.pack(), len(material.layers), cache,
                              cache.shape[0], ms, options.bits())
    if backend == "numpy":
        return layered_brdf(wi, wo, material.pack(), len(material.layers),
                            luts.get("fgd", _dummy()), luts.get("tir", _dummy()), options.bits(),
                            material_statistical_cap(material, options, luts))
    return device_brdf(material, wi, wo, options, precision, device, luts)


#: Batches of at least this many pairs are evaluated from the lobe cache (layered.h: the
#: lobes tabulated once over μ0 on TABLE_LOBE_CACHE_NODES nodes, then per pair only the
#: lobes' D G2); smaller ones run the recursion in every pair.  The interpolation error is
#: the tables' (tests/test_lobe_cache.py bounds it; docs/performance.md).
LOBE_CACHE_MIN_PAIRS = 1 << 15
#: Lobe caches (the refracted lobes: their tables) kept on the device for the materials
#: evaluated last: a renderer evaluates one material many times, and a cache costs 4096
#: recursions to rebuild (the refracted tables' look-up, hashing the LUTs it was built
#: from, and their upload took 7-14 ms a call: a tenth of a 2^21-pair evaluate).
LOBE_CACHES_KEPT = 8
_LOBE_CACHES: dict = {}


def _lobe_cache(material, options, rt, precision, luts):
    """The material's lobe cache on rt's device (MaterialArgs with it; with the refracted
    lobes MaterialArgs with the material's tables), built or reused."""
    key = (id(rt), material.pack().tobytes(), options.bits(), precision)
    args = _LOBE_CACHES.pop(key, None)
    if args is None:
        args = tabulate_lobe_cache(material_args(material, options, rt, precision, luts), rt,
                                   precision, TABLE_LOBE_CACHE_NODES)
    _LOBE_CACHES[key] = args           # most recently used last
    while len(_LOBE_CACHES) > LOBE_CACHES_KEPT:
        _LOBE_CACHES.pop(next(iter(_LOBE_CACHES)))
    return args


_CAP_BINDS: dict = {}


def _refracted_pair_args(material, options, rt, precision, luts) -> tuple:
    """The arguments of eval_refracted_pairs_tiled_f32/_f64 between the caller's rows (and
    their unit flags) and the result: MATERIAL_PARAMS with the material's tables
    (_lobe_cache), their tile records and whether their energy cap binds
    (brdfgen.refracted.refracted_cap_binds, found once per material)."""
    args = _lobe_cache(material, options, rt, precision, luts)
    key = (material.pack().tobytes(), options.bits())
    binds = _CAP_BINDS.pop(key, None)
    if binds is None:
        binds = refracted_cap_binds(refracted_tables(material, options, luts)[1])
    _CAP_BINDS[key] = binds
    while len(_CAP_BINDS) > LOBE_CACHES_KEPT:
        _CAP_BINDS.pop(next(iter(_CAP_BINDS)))
    return (*args.kernel_args(), args.tile_records, np.int32(binds))


def evaluate_layered_pairs(material: Material, wi, wo, precision, device, options,
                           unit_bounds=None, on_not_unit=None) -> np.ndarray:
    """f(wi, wo) (N, 3) of a layered stack on the OpenCL device by the pair kernels of
    kernels/eval_brdf.cl: the refracted lobes by eval_refracted_pairs_tiled_* (which read the
    rows themselves, no load_pairs) from the material's tables; the statistical lobes with
    the recursion per pair below LOBE_CACHE_MIN_PAIRS pairs (eval_layered_pairs), else from
    the lobe cache (eval_layered_cached_pairs, vectorised).
    wi, wo: (N, 3) or (1, 3) direction rows read in place and checked against unit_bounds
    as they are read (brdfgen.cl.launch.run_pairs_kernel)."""
    rt = get_runtime(device)
    n = max(wi.shape[0], wo.shape[0])
    luts = model_luts(options, material)
    check = dict(unit_bounds=unit_bounds, on_not_unit=on_not_unit)
    if options.lobes == "refracted":
        # the exact top lobe from the float64 half vector plus the deeper lobes from the
        # material's refracted-lobe tables (kept on the device), REFR_ROW_TILE pairs per
        # work item (eval_refracted_pairs_tiled_*; the per-pair eval_refracted_pairs gives the
        # same values to rounding, tests/test_refracted_rows.py)
        return run_pairs_kernel("eval_brdf.cl", "eval_refracted_pairs_tiled",
                                _refracted_pair_args(material, options, rt, precision, luts),
                                wi, wo, precision, device, pairs_per_item=REFR_ROW_TILE,
                                reads_rows=True, **check)
    if n < LOBE_CACHE_MIN_PAIRS:
        args = material_args(material, options, rt, precision, luts)
        return run_pairs_kernel("eval_brdf.cl", "eval_layered_pairs",
                                args.capped_recursion_args(), wi, wo, precision, device,
                                **check)
    args = _lobe_cache(material, options, rt, precision, luts)
    top, case = top_interface_args(material, precision)
    bits = options.bits()
    defines = {"BRDFGEN_N_LOBES": len(material.interfaces),
               "BRDFGEN_FIRST_LOBE": int(bool(bits & OPT_EXACT_TOP)),
               "BRDFGEN_FRESNEL_CASE": case}
    return run_pairs_kernel("eval_brdf.cl", "eval_layered_cached_pairs",
                            top + [np.int32(bool(bits & OPT_HALF_VECTOR)), args.lobe_cache,
                                   args.lobe_cache_nodes, args.lobe_weights], wi, wo,
                            precision, device,
                            defines=defines, **check)


@dataclass
class Lobe:
    """One output lobe of the layered model: paths that reach ``interface`` and go no
    deeper.  energy: RGB albedo of the lobe; alpha_u, alpha_v: GGX roughness along its
    principal axes; orientation_deg: angle of the u axis from the surface tangent x
    (toward y), in [−90, 90); covariance: (a, b, c) of [[a, b], [b, c]] in h-space; ior:
    the IOR of the medium the lobe lives in -- 1 for the statistical lobes (GGX lobes of
    the outside), the medium above the interface for the refracted lobes (GGX lobes at the
    refracted directions).  With the refracted lobes, energy is the lobe's directional
    albedo for w, and for the deeper lobes (k ≥ 1) (α_u, α_v, orientation_deg) describe
    the lobe as it leaves the surface: the single GGX reflection lobe of the outside, lit
    from w, whose exit directions have the projected-disc covariance ``disc_covariance``
    (2, 2) of the rendered f_k cos θ (brdfgen.lobe_roughness; the quantity the Monte Carlo
    reference measures per depth class), while ``covariance`` stays the lobe's h-space
    covariance in its medium at the specular configuration (docs/accuracy.md "The
    refracted lobes")."""

    interface: int
    energy: np.ndarray
    alpha_u: float
    alpha_v: float
    orientation_deg: float
    covariance: np.ndarray
    ior: float = 1.0
    disc_covariance: np.ndarray | None = None


def lobes(material, w, options: ModelOptions | dict | None = None, backend: str = "numpy",
          lut_names=None) -> list:
    """The lobes of ``material`` for the direction that drives the recursion.

    w: a unit vector (3,) in the surface frame.  Refracted lobes (the default): the
    incident direction; each lobe's energy is its directional albedo for w.  Statistical
    lobes: the direction whose cosine μ0 = w·n starts the recursion -- in "half" mode
    μ0 = |wi·h| (= cos θd), so pass any w with w·n = cos θd (for the specular configuration
    h = n, w = wo); in "view" mode pass the viewer direction wo; their energies include the
    energy cap that evaluate applies to the specular pair (w, w mirrored about the normal;
    docs/accuracy.md "Energy and limits").  Returns one
    :class:`Lobe` per interface, top first.  The numpy twin computes them.  The analytic
    model's lobes; ``brdfgen.lobes`` (:func:`brdfgen.evaluate.lobes`) adds the calibrated
    model's.
    """
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    kept = optical_layers(material)
    if len(kept) < len(material.layers):
        # the models see the stack without its optically absent interfaces (as evaluate
        # and the table baker do: brdfgen.model.optical_stack), so the lobes are that
        # stack's, numbered by the original interfaces
        seen = lobes(optical_stack(material), w, options, backend, lut_names)
        return _with_absent_interfaces(material, kept, seen)
    w = check_directions(w, "w").reshape(-1, 3)
    if w.shape[0] != 1:
        raise InputError("w", "give one direction (3,)")
    if not w[0, 2] > 0:
        raise InputError("w", "must point above the surface (w.z > 0)")
    if backend != "numpy":
        raise InputError("backend", "lobes are computed by the numpy twin; use 'numpy'")
    luts = model_luts(options)
    iors = np.ones(len(material.interfaces))
    outside = {}
    if options.lobes == "refracted":
        from .reference.refracted import refracted_lobe_energies
        cache, ms = refracted_tables(material, options, luts)
        e, cv, iors = refracted_lobe_energies(material.pack(), len(material.layers), cache, ms,
                                              options.bits(), w[0])
        energy, cov = e[None], cv[None]
        outside = _refracted_exit_lobes(material, options, cache, ms, w[0])
    else:
        energy, cov = layered_lobes(material.pack(), w[:, 2], options.bits(),
                                    luts.get("fgd", _dummy()), luts.get("tir", _dummy()))
        energy = _capped_energies(material, options, luts, energy, w[0])
    au, av, c, s = lobe_to_ggx(cov)
    out = []
    for k in range(energy.shape[1]):
        psi = np.degrees(np.arctan2(s[0, k], c[0, k]))
        psi = (psi + 90.0) % 180.0 - 90.0   # a lobe axis is a line: fold to [-90, 90)
        lobe = Lobe(k, energy[0, k].copy(), float(au[0, k]), float(av[0, k]), float(psi),
                    cov[0, k].copy(), float(iors[k]))
        if k in outside:
            r, disc = outside[k]
            lobe.alpha_u, lobe.alpha_v, lobe.orientation_deg = r.alpha_u, r.alpha_v, \
                r.orientation_deg
            lobe.disc_covariance = disc
        out.append(lobe)
    return out


def _capped_energies(material, options, luts, energy, w) -> np.ndarray:
    """The statistical lobes' energies (1, n, 3) scaled as evaluate scales them: by their
    energy cap (kernels/statistical_cap.h) of the specular pair (w, its mirror image about
    the normal), every lobe from first_statistical_lobe on (the exact top lobe is not
    capped)."""
    from .reference.lobe_cache import first_statistical_lobe
    from .reference.statistical_cap import statistical_cap
    cap = statistical_cap(material_statistical_cap(material, options, luts), w[None],
                          (w * np.array([-1.0, -1.0, 1.0]))[None])[0]
    out = np.array(energy, np.float64)
    out[:, first_statistical_lobe(options.bits()):] *= cap
    return out


def _with_absent_interfaces(material, kept, seen) -> list:
    """The lobes ``seen`` of material's optical stack (the layers ``kept``), one per
    interface of ``material``: an optically absent interface reflects nothing, so its
    lobe has zero energy and its own roughness and orientation."""
    out, it = [], iter(seen)
    for k, i in enumerate(j for j, x in enumerate(material.layers)
                          if isinstance(x, Interface)):
        if i in kept:
            lobe = next(it)
            lobe.interface = k
        else:
            x = material.layers[i]
            rot = np.radians(x.rotation_deg)
            cov = cov_rotated_diag(roughness_to_variance(x.alpha_x),
                                   roughness_to_variance(x.alpha_y), np.cos(rot), np.sin(rot))
            lobe = Lobe(k, np.zeros(3), float(x.alpha_x), float(x.alpha_y),
                        float((x.rotation_deg + 90.0) % 180.0 - 90.0), np.asarray(cov),
                        float(np.mean(x.eta)))
        out.append(lobe)
    return out


def _refracted_exit_lobes(material, options, cache, ms, w) -> dict:
    """k -> (LobeRoughness, disc covariance (2, 2)) of every deeper refracted lobe that
    carries light, as it leaves the surface lit from w (3,): the exit directions' disc
    covariance of f_k cos θ (reference/refracted.py refracted_lobe_moments) inverted into
    the single GGX lobe of the outside with that covariance (brdfgen.lobe_roughness).
    Why not the medium's α: refraction scales the lobe's disc by n_k, the escape cone and
    the transmittance out cut it, and a lobe lit from the refracted (less grazing)
    direction has another shape than an outside lobe lit from w; the Monte Carlo reference
    measures the lobe outside (docs/accuracy.md "α err, orientation err")."""
    from .lobe_roughness import exit_lobe_roughness
    from .reference.refracted import refracted_lobe_moments
    weight, _, disc = refracted_lobe_moments(material.pack(), len(material.layers), cache, ms,
                                             options.bits(), w)
    return {k: (exit_lobe_roughness(disc[k], w), disc[k].copy())
            for k in range(1, weight.size) if weight[k] > 0.0 and np.all(np.isfinite(disc[k]))}
