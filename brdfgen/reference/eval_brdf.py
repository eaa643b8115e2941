"""Twin of the device functions of ``kernels/eval_brdf.cl`` (its entry kernels are compared
with the twins of what they call: material.h, layered.h)."""

from __future__ import annotations

import numpy as np

from .microfacet_interface import microfacet_reflection_dg_xyz

__all__ = ["cached_lobe_brdf"]


def cached_lobe_brdf(xi, yi, zi, xo, yo, zo, ra, rb, w):
    """One statistical lobe of the lobe cache, RGB (N, 3): records ra, rb (N, LOBE_RECORD)
    of the nodes either side of μ0 mixed with weight w (N,), the unit orientation vector
    renormalised, rendered as e · D G2 / (4 cos θi cos θo) in the lobe's principal frame
    (surface-frame directions by components)."""
    ra, rb = np.asarray(ra, np.float64), np.asarray(rb, np.float64)
    r = ra + (rb - ra) * np.asarray(w, np.float64)[..., None]
    n2 = r[..., 5] ** 2 + r[..., 6] ** 2
    ok = n2 > 0.0
    inv = 1.0 / np.sqrt(np.where(ok, n2, 1.0))
    c = np.where(ok, r[..., 5] * inv, 1.0)
    s = np.where(ok, r[..., 6] * inv, 0.0)
    dg, _ = microfacet_reflection_dg_xyz(xi, yi, zi, xo, yo, zo, r[..., 3], r[..., 4], c, s)
    return r[..., 0:3] * dg[..., None]
