"""Twin of ``kernels/lobe_cache.h``: a stack's BRDF as a sum of anisotropic GGX lobes, and
the lobe-cache record that stores one lobe.

f(wi, wo) = Σ_k e_k D_k G2_k / (4 cos θi cos θo) (docs/design.md §2), lobe 0 replaced by
the exact microfacet BRDF of the top interface with OPT_EXACT_TOP.  A lobe is a
:class:`GgxLobe` of arrays (the struct ``ggx_lobe``); a record is LOBE_RECORD reals
(e.r, e.g, e.b, α_u, α_v, cos ψ, sin ψ, pad), a node MAX_INTERFACES records whose first
pad holds the lobe count.  The ``LOBE_*`` offsets are read from the header.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..cl.headers import header_defines
from ..options import OPT_EXACT_TOP
from .frame import to_layer_frame
from .layer_layout import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_SIN_PHI, \
    layer_eta, layer_k
from .microfacet_interface import interface_reflection_rgb, microfacet_reflection_dg

__all__ = ["LOBE_RECORD", "LOBE_ENERGY", "LOBE_ALPHA_U", "LOBE_ALPHA_V", "LOBE_COS_PSI",
           "LOBE_SIN_PSI", "LOBE_COUNT", "GgxLobe", "lobe_count", "lobe_read", "unused_lobe",
           "lobe_write", "lobe_mix", "lobe_has_energy", "first_statistical_lobe",
           "top_interface_brdf", "sum_statistical_lobes", "sum_lobes"]

_H = header_defines("lobe_cache.h")
LOBE_RECORD = _H["LOBE_RECORD"]
LOBE_ENERGY = _H["LOBE_ENERGY"]
LOBE_ALPHA_U = _H["LOBE_ALPHA_U"]
LOBE_ALPHA_V = _H["LOBE_ALPHA_V"]
LOBE_COS_PSI = _H["LOBE_COS_PSI"]
LOBE_SIN_PSI = _H["LOBE_SIN_PSI"]
LOBE_COUNT = _H["LOBE_COUNT"]


class GgxLobe(NamedTuple):
    """One lobe per pair: energy (..., 3), GGX α along u and v (...), u = (cos ψ, sin ψ)."""

    energy: np.ndarray
    alpha_u: np.ndarray
    alpha_v: np.ndarray
    cos_psi: np.ndarray
    sin_psi: np.ndarray


def lobe_count(node) -> int:
    """The number of lobes of a node (MAX_INTERFACES, LOBE_RECORD): record 0's pad."""
    return int(np.asarray(node)[0, LOBE_COUNT])


def lobe_read(rec) -> GgxLobe:
    """The lobe stored in records (..., LOBE_RECORD)."""
    rec = np.asarray(rec, np.float64)
    return GgxLobe(rec[..., LOBE_ENERGY:LOBE_ENERGY + 3], rec[..., LOBE_ALPHA_U],
                   rec[..., LOBE_ALPHA_V], rec[..., LOBE_COS_PSI], rec[..., LOBE_SIN_PSI])


def unused_lobe() -> GgxLobe:
    """What an unused record holds: no energy, α = 1, ψ = 0."""
    return GgxLobe(np.zeros(3), 1.0, 1.0, 1.0, 0.0)


def lobe_write(g: GgxLobe, count, rec) -> None:
    """Store lobe g into the records rec (..., LOBE_RECORD), in place; count into the pad."""
    rec[..., LOBE_ENERGY:LOBE_ENERGY + 3] = g.energy
    rec[..., LOBE_ALPHA_U] = g.alpha_u
    rec[..., LOBE_ALPHA_V] = g.alpha_v
    rec[..., LOBE_COS_PSI] = g.cos_psi
    rec[..., LOBE_SIN_PSI] = g.sin_psi
    rec[..., LOBE_COUNT] = count


def lobe_mix(a: GgxLobe, b: GgxLobe, w) -> GgxLobe:
    """(1 − w) a + w b per field (w (...)); the orientation as the unit vector
    (cos ψ, sin ψ), renormalised (ψ = 0 where it vanishes)."""
    w = np.asarray(w, np.float64)

    def mix(x, y):
        return x + (y - x) * w

    c, s = mix(a.cos_psi, b.cos_psi), mix(a.sin_psi, b.sin_psi)
    norm = np.hypot(c, s)
    ok = norm > 0
    return GgxLobe(a.energy + (b.energy - a.energy) * w[..., None], mix(a.alpha_u, b.alpha_u),
                   mix(a.alpha_v, b.alpha_v), np.where(ok, c / np.where(ok, norm, 1.0), 1.0),
                   np.where(ok, s / np.where(ok, norm, 1.0), 0.0))


def lobe_has_energy(e):
    """True where the lobe energies e (..., 3) sum to more than 0."""
    return np.asarray(e, np.float64).sum(axis=-1) > 0


def first_statistical_lobe(options) -> int:
    """1 when the exact top interface replaces lobe 0 (OPT_EXACT_TOP), else 0."""
    return 1 if options & OPT_EXACT_TOP else 0


def top_interface_brdf(wi, wo, layers):
    """Exact microfacet reflection (..., 3) of the top interface alone (layers[0])."""
    top = np.asarray(layers, np.float64)[0]
    return interface_reflection_rgb(wi, wo, top[LAYER_ALPHA_X], top[LAYER_ALPHA_Y],
                                    top[LAYER_COS_PHI], top[LAYER_SIN_PHI], layer_eta(top),
                                    layer_k(top))


def sum_statistical_lobes(wi, wo, options, lobes, n):
    """Σ e_k D_k G2_k / (4 cos θi cos θo) (..., 3) of the statistical lobes: every lobe
    k ≥ first_statistical_lobe of lobes[0 .. n) (GgxLobe of per-pair arrays) that carries
    energy."""
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    f = np.zeros(wi.shape[:-1] + (3,))
    for k in range(first_statistical_lobe(options), n):
        g = lobes[k]
        dg, _ = microfacet_reflection_dg(to_layer_frame(wi, g.cos_psi, g.sin_psi),
                                         to_layer_frame(wo, g.cos_psi, g.sin_psi),
                                         g.alpha_u, g.alpha_v)
        f += np.where(lobe_has_energy(g.energy)[..., None], g.energy * dg[..., None], 0.0)
    return f


def sum_lobes(wi, wo, layers, options, lobes, n, cap=1.0):
    """f(wi, wo) (..., 3) of lobes[0 .. n) (GgxLobe of per-pair arrays): the exact top lobe
    (OPT_EXACT_TOP) plus ``cap`` (..., 3) (the statistical lobes' energy cap,
    statistical_cap.py; 1: none) times sum_statistical_lobes."""
    f = np.asarray(cap, np.float64) * sum_statistical_lobes(wi, wo, options, lobes, n)
    if first_statistical_lobe(options):
        f = top_interface_brdf(wi, wo, layers) + f
    return f
