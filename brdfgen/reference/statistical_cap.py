"""Twin of ``kernels/statistical_cap.h``: the energy cap of the statistical lobes,
f = f_top + min(c(wi), c(wo)) · Σ_statistical lobes with c(w) = min(1, max(0, 1 − A_top(w))
/ A_stat(w)) from a per-material table (brdfgen/statistical_cap.py builds it; the layout
is in the header: an energy_cap.h table, then the threshold cosine).
Vectorised over pairs and row cells.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from .energy_cap import REFR_CAP_SIZE, energy_cap
from .frame import to_layer_frame
from .table_param import half_diff_cs_to_directions

__all__ = ["STAT_CAP_THRESHOLD", "STAT_CAP_FRAME", "STAT_CAP_SIZE", "STAT_CAP_LATTICE",
           "STAT_CAP_MARGIN",
           "STAT_CAP_ROW_BLOCK",
           "statistical_cap", "statistical_cap_rgb",
           "statistical_cap_pair", "row_statistical_cap"]

#: offsets of the threshold cosine and of the top interface's (cos φ, sin φ) in the table,
#: and the table's size (kernels/statistical_cap.h)
STAT_CAP_THRESHOLD = REFR_CAP_SIZE
STAT_CAP_FRAME = REFR_CAP_SIZE + 1
STAT_CAP_SIZE = REFR_CAP_SIZE + 3
_H = header_defines("statistical_cap.h")
STAT_CAP_LATTICE, STAT_CAP_MARGIN = _H["STAT_CAP_LATTICE"], _H["STAT_CAP_MARGIN"]
#: cells of a row whose caps row_statistical_cap looks up together (kernel only: the twin
#: takes the whole row at once)
STAT_CAP_ROW_BLOCK = _H["STAT_CAP_ROW_BLOCK"]


def statistical_cap(cap, wi, wo):
    """min(c(wi), c(wo)) (N, 3) of pairs wi, wo (N, 3) from the table cap: exactly 1 where
    both cosines are at least the table's threshold, else energy_cap at both in the top
    interface's frame."""
    cap = np.asarray(cap, np.float64).ravel()
    wi, wo = np.asarray(wi, np.float64), np.asarray(wo, np.float64)
    thr = cap[STAT_CAP_THRESHOLD]
    table = cap[:STAT_CAP_THRESHOLD]
    both = (wi[..., 2] >= thr) & (wo[..., 2] >= thr)
    fc, fs = cap[STAT_CAP_FRAME], cap[STAT_CAP_FRAME + 1]
    c = np.minimum(energy_cap(table, to_layer_frame(wi, fc, fs)),
                   energy_cap(table, to_layer_frame(wo, fc, fs)))
    return np.where(both[..., None], 1.0, c)


def statistical_cap_rgb(cap, x, y, z):
    """energy_cap (c_r, c_g, c_b) of the table at directions (x, y, z) (arrays of one
    shape) turned into the top interface's frame (the kernel reads it through
    refracted_rows.h energy_cap_rgb, whose twin is energy_cap too)."""
    cap = np.asarray(cap, np.float64).ravel()
    w = np.stack(np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (x, y, z))), -1)
    w = to_layer_frame(w, cap[STAT_CAP_FRAME], cap[STAT_CAP_FRAME + 1])
    c = energy_cap(cap[:STAT_CAP_THRESHOLD], w)
    return c[..., 0], c[..., 1], c[..., 2]


def statistical_cap_pair(cap, xi, yi, zi, xo, yo, zo):
    """statistical_cap (c_r, c_g, c_b) for surface-frame wi = (xi, yi, zi), wo = (xo, yo,
    zo) (arrays of one shape)."""
    wi = np.stack(np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (xi, yi, zi))), -1)
    wo = np.stack(np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (xo, yo, zo))), -1)
    c = statistical_cap(cap, wi, wo)
    return c[..., 0], c[..., 1], c[..., 2]


def row_statistical_cap(cap, cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h, cos_theta_d,
                        sin_theta_d, cos_pd, sin_pd, f):
    """The row's statistical lobes f (3, n) times statistical_cap of each cell's pair (its
    n φd samples cos_pd, sin_pd) where both directions are above the surface; f unchanged
    on a row whose lowest cosine cos(θh + θd) is at least the threshold; returns the new
    f."""
    cap = np.asarray(cap, np.float64).ravel()
    if cos_theta_h * cos_theta_d - sin_theta_h * sin_theta_d >= cap[STAT_CAP_THRESHOLD]:
        return f
    wi, wo = half_diff_cs_to_directions(cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h,
                                        cos_theta_d, sin_theta_d, np.asarray(cos_pd),
                                        np.asarray(sin_pd))
    above = (wi[..., 2] > 0.0) & (wo[..., 2] > 0.0)
    return f * np.where(above[..., None], statistical_cap(cap, wi, wo), 1.0).T
