"""Twin of ``kernels/table_rows.h``: a Rusinkiewicz table row at a time.

Along a row (θh, φh, θd fixed, φd varying) the half vector and wi·h = cos θd are fixed, so
each lobe's D(h), the top lobe's Fresnel and the half-vector-driven lobes are per row; only
G2 varies with φd.  Rows are arrays here: the row angles broadcast against (..., n) cells.
"""

from __future__ import annotations

import numpy as np

from .frame import to_layer_frame
from .layer_layout import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_SIN_PHI
from .lobe_cache import LOBE_RECORD, first_statistical_lobe, lobe_count, lobe_has_energy, \
    lobe_read
from .microfacet_ggx import ggx_d
from .table_param import TABLE_INVALID

__all__ = ["row_half_vector", "row_clear", "row_add_lobe", "row_sum_lobes", "row_add_top_lobe",
           "row_finish"]


def row_half_vector(cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h):
    """h (..., 3) of rows: Rz(φh) Ry(θh) z."""
    return np.stack(np.broadcast_arrays(np.multiply(sin_theta_h, cos_phi_h),
                                        np.multiply(sin_theta_h, sin_phi_h),
                                        np.asarray(cos_theta_h, np.float64)), axis=-1)


def row_clear(n):
    """The three planes (3, n) of a cleared row."""
    return np.zeros((3, n))


def row_add_lobe(e, alpha_u, alpha_v, cos_psi, sin_psi, cos_theta_h, sin_theta_h, cos_phi_h,
                 sin_phi_h, cos_theta_d, sin_theta_d, cos_pd, sin_pd, f):
    """f (3, n) plus one lobe e · D(h) G2 / (4 cos θi cos θo) over the row's φd samples
    (cos_pd, sin_pd (n,)); scalar row angles and lobe parameters; returns the new f."""
    h = to_layer_frame(row_half_vector(cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h),
                       cos_psi, sin_psi)
    d = 0.25 * ggx_d(h, alpha_u, alpha_v)
    a, b = sin_theta_h * cos_theta_d, cos_theta_h * cos_theta_d
    c = cos_psi * cos_phi_h + sin_psi * sin_phi_h
    s = sin_phi_h * cos_psi - cos_phi_h * sin_psi
    dx = sin_theta_d * np.asarray(cos_pd, np.float64)
    dy = sin_theta_d * np.asarray(sin_pd, np.float64)
    xi, zi = cos_theta_h * dx + a, b - sin_theta_h * dx
    xo, zo = a - cos_theta_h * dx, b + sin_theta_h * dx
    ui, vi = c * xi - s * dy, s * xi + c * dy
    uo, vo = c * xo + s * dy, s * xo - c * dy
    si = np.sqrt(zi * zi + alpha_u ** 2 * ui * ui + alpha_v ** 2 * vi * vi)
    so = np.sqrt(zo * zo + alpha_u ** 2 * uo * uo + alpha_v ** 2 * vo * vo)
    ok = (zi > 0.0) & (zo > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(ok, 2.0 / (zo * si + zi * so), 0.0)
    return f + (np.asarray(e, np.float64) * d)[:, None] * g[None, :]


def row_sum_lobes(options, node, cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h,
                  cos_theta_d, sin_theta_d, cos_pd, sin_pd, f):
    """f (3, n) plus the row's statistical lobes: those of the lobe-cache node
    (MAX_INTERFACES, LOBE_RECORD) from first_statistical_lobe on that carry energy;
    returns the new f."""
    angles = (cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h, cos_theta_d, sin_theta_d,
              cos_pd, sin_pd)
    node = np.asarray(node, np.float64).reshape(-1, LOBE_RECORD)
    for k in range(first_statistical_lobe(options), lobe_count(node)):
        g = lobe_read(node[k])
        if lobe_has_energy(g.energy):
            f = row_add_lobe(g.energy, g.alpha_u, g.alpha_v, g.cos_psi, g.sin_psi, *angles, f)
    return f


def row_add_top_lobe(layers, top_fresnel, cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h,
                     cos_theta_d, sin_theta_d, cos_pd, sin_pd, f):
    """f (3, n) plus the exact top lobe: the top layer's GGX with energy top_fresnel (3,),
    its Fresnel at the row's cos θd; returns the new f."""
    top = np.asarray(layers, np.float64)[0]
    return row_add_lobe(np.asarray(top_fresnel, np.float64)[:3], top[LAYER_ALPHA_X],
                        top[LAYER_ALPHA_Y], top[LAYER_COS_PHI], top[LAYER_SIN_PHI],
                        cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h, cos_theta_d,
                        sin_theta_d, cos_pd, sin_pd, f)


def row_finish(cos_theta_h, sin_theta_h, cos_theta_d, sin_theta_d, cos_pd, f):
    """What the table stores for the row's values f (3, n): TABLE_INVALID where wi or wo is
    at or below the horizon, 0 where not finite, else f."""
    b = cos_theta_h * cos_theta_d
    dx = sin_theta_d * np.asarray(cos_pd, np.float64)
    above = (b - sin_theta_h * dx > 0.0) & (b + sin_theta_h * dx > 0.0)
    clean = np.where(np.isfinite(f), f, 0.0)
    return np.where(above[None, :], clean, TABLE_INVALID)
