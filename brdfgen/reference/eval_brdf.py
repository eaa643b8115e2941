"""Twin of the device functions of ``kernels/eval_brdf.cl`` (its entry kernels are compared
with the twins of what they call: material.h, layered.h)."""

from __future__ import annotations

import numpy as np

from .layer_layout import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_KIND, \
    LAYER_KIND_MEDIUM, LAYER_SIN_PHI, layer_eta, layer_k
from .microfacet_interface import fresnel_case, interface_reflection_rgb_xyz, \
    microfacet_reflection_dg_xyz
from .refracted_rows import refracted_tile_deeper

__all__ = ["lobe_brdf_xyz", "cached_lobe_brdf", "tile_top_lobe", "tile_refracted_pairs"]


def lobe_brdf_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, e_r, e_g, e_b, alpha_u, alpha_v,
                  cos_psi, sin_psi):
    """One statistical lobe, RGB (N, 3): energy e times the GGX D G2 / (4 cos θi cos θo) of
    roughness (α_u, α_v) along axes turned by ψ, for surface-frame directions and their
    half vector by components."""
    dg = microfacet_reflection_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_u, alpha_v,
                                      cos_psi, sin_psi)
    return np.stack(np.broadcast_arrays(e_r, e_g, e_b, dg)[:3], -1) * dg[..., None]


def cached_lobe_brdf(xi, yi, zi, xo, yo, zo, hx, hy, hz, ra, rb, w):
    """One lobe of the lobe cache, RGB (N, 3): records ra, rb (N, LOBE_RECORD) of the nodes
    either side of μ0 mixed with weight w (N,), the unit orientation vector renormalised,
    rendered by :func:`lobe_brdf_xyz`."""
    ra, rb = np.asarray(ra, np.float64), np.asarray(rb, np.float64)
    r = ra + (rb - ra) * np.asarray(w, np.float64)[..., None]
    n2 = r[..., 5] ** 2 + r[..., 6] ** 2
    ok = n2 > 0.0
    inv = 1.0 / np.sqrt(np.where(ok, n2, 1.0))
    c = np.where(ok, r[..., 5] * inv, 1.0)
    s = np.where(ok, r[..., 6] * inv, 0.0)
    return lobe_brdf_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, r[..., 0], r[..., 1], r[..., 2],
                         r[..., 3], r[..., 4], c, s)


def tile_top_lobe(mp, xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_x, alpha_y, cos_phi, sin_phi,
                  eta_r, eta_g, eta_b, k_r, k_g, k_b, fresnel_case, dr, dg, db):
    """(fr, fg, fb) (mp,): the exact top lobe (interface_reflection_rgb_xyz) plus the
    deeper lobes (dr, dg, db) of the first mp pairs of a tile; 0 where a direction is at
    or below the horizon."""
    sl = slice(0, mp)
    xi, yi, zi, xo, yo, zo, hx, hy, hz = (np.asarray(v, np.float64)[sl]
                                          for v in (xi, yi, zi, xo, yo, zo, hx, hy, hz))
    top = interface_reflection_rgb_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_x, alpha_y,
                                       cos_phi, sin_phi, eta_r, eta_g, eta_b, k_r, k_g, k_b,
                                       fresnel_case)
    above = (zi > 0.0) & (zo > 0.0)
    return tuple(np.where(above, t + np.asarray(d, np.float64)[sl], 0.0)
                 for t, d in zip(top, (dr, dg, db)))


def tile_refracted_pairs(layers, n_layers, tile, n_nodes, ms, options, cap_binds, m, mp, xi,
                         yi, zi, xo, yo, zo, hx, hy, hz):
    """RGB (m, 3) of the first m of the mp pairs of a tile: the deeper lobes
    (:func:`brdfgen.reference.refracted_rows.refracted_tile_deeper`, from the tile records
    ``tile`` of a direction cache on n_nodes nodes and the cap table in ms; none for one
    interface) plus the exact top lobe (:func:`tile_top_lobe`, the top layer's parameters
    and Fresnel case); 0 where a direction is at or below the horizon.  layers: the packed
    stack (n_layers, LAYER_STRIDE); directions and half vectors by component (mp,)."""
    layers = np.asarray(layers, np.float64).reshape(n_layers, -1)
    n_if = int(np.sum(layers[:, LAYER_KIND].astype(int) != LAYER_KIND_MEDIUM))
    if n_if >= 2:
        deeper = refracted_tile_deeper(layers, n_layers, tile, n_nodes, ms, options,
                                       cap_binds, n_if, mp, xi, yi, zi, xo, yo, zo, 1,
                                       [1.0], [0.0])[0]
    else:
        deeper = (np.zeros(mp),) * 3
    top = layers[0]
    eta, k = layer_eta(top), layer_k(top)
    out = tile_top_lobe(mp, xi, yi, zi, xo, yo, zo, hx, hy, hz, top[LAYER_ALPHA_X],
                        top[LAYER_ALPHA_Y], top[LAYER_COS_PHI], top[LAYER_SIN_PHI], *eta,
                        *k, fresnel_case(eta, k), *deeper)
    return np.stack(out, -1)[:m]
