/* material.h -- f(wi, wo) of a whole material stack: the one device function every entry
 * kernel (evaluation, table baking, previews) calls.
 *
 * Kernels declare the material with MATERIAL_PARAMS in their parameter list and pass it on
 * with MATERIAL_ARGS; brdfgen/model.py builds the matching arguments (MaterialArgs, in
 * this order).  layers: n_layers packed rows (layer_layout.h); lut_fgd, lut_tir: packed
 * LUTs for the FGD energy back-ends (a 1-element dummy when unused); options: the model's
 * option bits (model_options.h); lobe_cache, lobe_cache_nodes: the tabulated lobes of
 * layered.h's lobe cache (lobe_cache.h records; nodes = 0: evaluate the recursion per
 * pair, exactly), or the refracted lobes' direction cache (refracted.h); lobe_weights: the
 * refracted lobes' weight table, or the statistical lobes' energy cap table
 * (statistical_cap.h).  Twin: brdfgen/reference/material.py.
 */
#ifndef BRDFGEN_MATERIAL_H
#define BRDFGEN_MATERIAL_H
#include "brdfgen_real.h"
#include "layer_layout.h"
#include "lobe_cache.h"
#include "model_options.h"
#include "microfacet_interface.h"
#include "layered.h"
#include "refracted.h"

#define MATERIAL_PARAMS __global const real *layers, const int n_layers, \
    __global const real *lut_fgd, __global const real *lut_tir, const int options, \
    __global const real *lobe_cache, const int lobe_cache_nodes, \
    __global const real *lobe_weights
#define MATERIAL_ARGS layers, n_layers, lut_fgd, lut_tir, options, lobe_cache, \
    lobe_cache_nodes, lobe_weights

/* One interface with the exact top lobe: the exact microfacet BRDF (the layered model's
 * limit, computed without the recursion); otherwise the layered model: the refracted
 * lobes (refracted.h, from their direction cache in lobe_cache and weight table
 * lobe_weights) or the statistical lobes (layered.h, capped by the table in
 * lobe_weights). */
inline real3 material_brdf(real3 wi, real3 wo, MATERIAL_PARAMS)
{
    if (n_layers > 1 && (options & OPT_REFRACTED))
        return refracted_brdf(wi, wo, layers, n_layers, lobe_cache, lobe_cache_nodes,
                              lobe_weights, options);
    if (n_layers > 1 || !(options & OPT_EXACT_TOP)) {
        if (lobe_cache_nodes > 1)
            return layered_brdf_cached(wi, wo, layers, options, lobe_cache, lobe_cache_nodes,
                                       lobe_weights);
        return layered_brdf(wi, wo, layers, n_layers, lut_fgd, lut_tir, options, lobe_weights);
    }
    return top_interface_brdf(wi, wo, layers);
}

#endif
