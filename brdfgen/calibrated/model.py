"""Evaluating the calibrated model: ``brdfgen.evaluate(..., model="calibrated")`` and
``brdfgen.lobes(..., model="calibrated")`` (docs/calibrated.md).

OpenCL: kernels/calibrated.cl ``eval_calibrated`` (the analytic material_brdf, then
calibrated_brdf of kernels/calibration.h).  NumPy: the analytic twin, then the twin of
calibrated_brdf (brdfgen/reference/calibration.py).
"""

from __future__ import annotations

import numpy as np

from ..options import ModelOptions
from ..reference.calibration import calibration_cell_periodic, calibration_node

__all__ = ["run_calibrated", "calibrated_pairs", "calibrated_lobes", "node_weights"]


def run_calibrated(material, options, packed, wi, wo, precision, device, luts=None,
                   unit_bounds=None, on_not_unit=None) -> np.ndarray:
    """f (N, 3) of the calibrated model with the packed table ``packed`` (float64 array of
    Calibration.pack) on the OpenCL device: kernels/calibrated.cl eval_calibrated.  wi, wo:
    (N, 3) or (1, 3) direction rows (brdfgen.cl.launch.run_pairs_kernel).  The analytic
    part comes from the lobe cache for batches of LOBE_CACHE_MIN_PAIRS or more pairs, as
    brdfgen.evaluate's analytic path."""
    from ..cl.launch import run_pairs_kernel
    from ..cl.runtime import get_runtime
    from ..layered import LOBE_CACHE_MIN_PAIRS, _lobe_cache
    from ..lut.model import model_luts
    from ..model import material_args
    options = ModelOptions.coerce(options)
    rt = get_runtime(device)
    dtype = rt.check_precision(precision)
    luts = model_luts(options, material) if luts is None else luts
    n = max(np.shape(wi)[0], np.shape(wo)[0])
    if options.runs_recursion(material) and n >= LOBE_CACHE_MIN_PAIRS:
        args = _lobe_cache(material, options, rt, precision, luts)
    else:
        args = material_args(material, options, rt, precision, luts)
    calib = _buffer(rt, np.ascontiguousarray(packed, dtype))
    return run_pairs_kernel("calibrated.cl", "eval_calibrated",
                            list(args.kernel_args()) + [calib], np.ascontiguousarray(wi),
                            np.ascontiguousarray(wo), precision, device,
                            unit_bounds=unit_bounds, on_not_unit=on_not_unit)


def _buffer(rt, host):
    import pyopencl as cl
    return cl.Buffer(rt.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                     hostbuf=host)


def calibrated_pairs(material, wi, wo, calibration, options, precision, device,
                     unit_bounds=None, on_not_unit=None) -> np.ndarray:
    """f (N, 3) of the calibrated model at direction rows on the device (what
    brdfgen.evaluate runs for model="calibrated")."""
    return run_calibrated(material, options, calibration.pack(), wi, wo, precision, device,
                          unit_bounds=unit_bounds, on_not_unit=on_not_unit)


def node_weights(calibration, w) -> list:
    """[(i, j, weight)] of the incident nodes that the kernel's interpolation mixes for the
    incident direction w (3,): linear in cos θ between θ nodes, in φ between φ nodes
    (half-turn folded)."""
    from ..reference.calibration import calibration_coords
    mu = np.cos(np.radians(calibration.theta_nodes_deg))
    j0, j1, tj = (np.asarray(x).item() for x in calibration_node(mu, mu.size, w[2]))
    if calibration.n_phi > 1:
        phi_i, _, _ = calibration_coords(w, np.array([0.0, 0.0, 1.0]), False)
        k0, k1, tk = (np.asarray(x).item() for x in
                      calibration_cell_periodic(phi_i / np.pi + 0.5 / calibration.n_phi,
                                                calibration.n_phi))
    else:
        k0 = k1 = 0
        tk = 0.0
    return [(j0, k0, (1 - tj) * (1 - tk)), (j0, k1, (1 - tj) * tk), (j1, k0, tj * (1 - tk)),
            (j1, k1, tj * tk)]


def calibrated_lobes(analytic_lobes, calibration, w) -> list:
    """The calibrated lobe list for direction w: the analytic lobes (shape: α_u, α_v,
    orientation, covariance) with each lobe's energy replaced by the energy the Monte
    Carlo walks measured for its depth class (paths whose deepest interface is that
    lobe's), interpolated between the incident nodes like the residual."""
    from dataclasses import replace
    e = np.zeros_like(calibration.lobe_energy[0, 0])
    for i, j, wt in node_weights(calibration, w):
        e = e + wt * calibration.lobe_energy[i, j]
    return [replace(lb, energy=e[k].copy()) for k, lb in enumerate(analytic_lobes)]
