"""Twin of ``kernels/material.h``: f(wi, wo) of a whole material stack, the one function
every evaluation goes through.

Arguments in the order of the kernel's MATERIAL_PARAMS: ``layers`` is ``Material.pack()``,
``lut_fgd``/``lut_tir`` the packed LUTs (a 1-element dummy when unused), ``options`` the
option bits, ``lobe_cache`` lobe-cache nodes (n_nodes, MAX_INTERFACES, LOBE_RECORD) used
when ``lobe_cache_nodes`` > 1 (else the recursion runs per pair), or with the refracted
lobes their direction cache, ``lobe_weights`` their weight table (brdfgen.refracted), or
the statistical lobes' energy cap table (statistical_cap.py; None: uncapped).
"""

from __future__ import annotations

from ..options import OPT_EXACT_TOP, OPT_REFRACTED
from .layered import layered_brdf, layered_brdf_cached
from .lobe_cache import top_interface_brdf
from .refracted import refracted_brdf

__all__ = ["material_brdf"]


def material_brdf(wi, wo, layers, n_layers, lut_fgd, lut_tir, options, lobe_cache,
                  lobe_cache_nodes, lobe_weights=None):
    """f(wi, wo) (N, 3): the exact microfacet BRDF of a single interface with the exact top
    lobe (the layered model's limit, without the recursion), else the layered model
    (refracted lobes with OPT_REFRACTED, else statistical, capped by the table
    lobe_weights)."""
    if n_layers > 1 and options & OPT_REFRACTED:
        return refracted_brdf(wi, wo, layers, n_layers, lobe_cache, lobe_cache_nodes,
                              lobe_weights, options)
    if n_layers > 1 or not options & OPT_EXACT_TOP:
        if lobe_cache_nodes > 1:
            return layered_brdf_cached(wi, wo, layers, options, lobe_cache, lobe_weights)
        return layered_brdf(wi, wo, layers, n_layers, lut_fgd, lut_tir, options, lobe_weights)
    return top_interface_brdf(wi, wo, layers)
