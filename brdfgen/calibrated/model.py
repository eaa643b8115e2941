"""Evaluating the calibrated model: ``brdfgen.evaluate(..., model="calibrated")`` and
``brdfgen.lobes(..., model="calibrated")`` (docs/calibrated.md).

OpenCL: kernels/calibrated.cl ``eval_calibrated`` (the analytic material_brdf, then
calibrated_brdf of kernels/calibration.h).  NumPy: the analytic twin, then the twin of
calibrated_brdf (brdfgen/reference/calibration.py).
"""

from __future__ import annotations

import numpy as np

from ..reference.calibration import calibrated_brdf, calibration_cell_periodic, \
    calibration_node

__all__ = ["run_calibrated", "evaluate_calibrated", "calibrated_lobes", "node_weights"]


def run_calibrated(material, options, packed, wi, wo, precision, device) -> np.ndarray:
    """f (N, 3) of the calibrated model with the packed table ``packed`` (float64 array of
    Calibration.pack) on the OpenCL device; wi, wo (N, 3) validated unit vectors."""
    import pyopencl as cl
    from ..cl.launch import run_pairs_kernel
    from ..cl.runtime import get_runtime
    from ..model import material_kernel_args
    rt = get_runtime(device)
    dtype = rt.check_precision(precision)
    args = material_kernel_args(material, options, rt, precision)
    calib = cl.Buffer(rt.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                      hostbuf=np.ascontiguousarray(packed, dtype))
    return run_pairs_kernel("calibrated.cl", "eval_calibrated", args + [calib],
                            np.ascontiguousarray(wi), np.ascontiguousarray(wo), precision,
                            device)


def evaluate_calibrated(material, wi, wo, calibration, options, backend, precision,
                        device) -> np.ndarray:
    """f (N, 3) of the calibrated model; wi, wo (N, 3) validated unit vectors."""
    packed = calibration.pack()
    if backend == "numpy":
        from ..evaluate import evaluate
        f = evaluate(material, wi, wo, backend="numpy", options=options)
        return calibrated_brdf(packed, f, wi, wo)
    return run_calibrated(material, options, packed, wi, wo, precision, device)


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
