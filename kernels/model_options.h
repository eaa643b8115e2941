/* model_options.h -- bits of the `options` argument of material_brdf (brdfgen/options.py
 * writes them; a test checks the two agree).  Each names one choice the literature
 * disagrees on (DESIGN.md §2). */
#ifndef BRDFGEN_MODEL_OPTIONS_H
#define BRDFGEN_MODEL_OPTIONS_H

#define OPT_ENERGY_MASK 3          /* interface energy back-end: */
#define OPT_ENERGY_FRESNEL 0       /*   exact Fresnel at the propagated mean cosine */
#define OPT_ENERGY_FGD 1           /*   FGD LUT (directional albedo incl. Fresnel) */
#define OPT_ENERGY_FGD_TIR 2       /*   FGD LUT plus the TIR LUT at inner interfaces */
#define OPT_S_ANGULAR 4            /* transmitted-roughness scale s: angle-dependent (paper)
                                      instead of its normal-incidence value (reference code) */
#define OPT_HALF_VECTOR 8          /* drive the recursion with |wi·h| (reciprocal variant)
                                      instead of the view cosine */
#define OPT_EXACT_TOP 16           /* top lobe as the exact microfacet BRDF (Fresnel at h) */

#endif
