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
from .options import ModelOptions

__all__ = ["evaluate_layered", "lobes", "Lobe", "model_luts"]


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
          lut_names=None, model: str = "analytic", calibration=None) -> list:
    """The lobes of ``material`` for the direction that drives the recursion.

    w: a unit vector (3,) in the surface frame whose cosine μ0 = w·n starts the recursion:
    in the default "half" mode μ0 = |wi·h| (= cos θd), so pass any w with w·n = cos θd
    (for the specular configuration h = n, w = wo); in "view" mode pass the viewer
    direction wo.  Returns one :class:`Lobe` per interface,
    top first.  The numpy twin computes them (the kernel runs the same recursion inside
    every evaluation).

    model="calibrated" (docs/calibrated.md): the same lobes with every energy replaced by
    what the calibration's Monte Carlo walks measured for light from w (the albedo of the
    paths whose deepest interface is the lobe's), interpolated between incident nodes; the
    shapes stay the analytic ones.  calibration: as for :func:`brdfgen.evaluate`.
    """
    from .evaluate import check_directions
    from .calibrated import check_model
    from .reference.layered import layered_lobes, lobe_to_ggx
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    check_model(model)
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
    if model == "calibrated":
        from .calibrated import calibrated_lobes, resolve_calibration
        return calibrated_lobes(out, resolve_calibration(material, calibration, options),
                                w[0])
    if calibration is not None:
        raise InputError("calibration", "only the calibrated model takes a calibration "
                         "(model='calibrated')")
    return out
