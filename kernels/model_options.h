/* model_options.h -- bits of the `options` argument of material_brdf (brdfgen/options.py
 * writes them; a test checks the two agree).  Each names one choice the literature
 * disagrees on (docs/design.md §2). */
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
#define OPT_REFRACTED 32           /* deeper lobes as each interface's own microfacet lobe at
                                      the refracted directions (refracted.h) instead of
                                      statistical lobes (layered.h) */
#define OPT_S_MEASURED 64          /* transmitted spread from the spread LUT (2×2: in and
                                      across the plane of incidence) instead of s; refracted */
#define OPT_TRAPPED 128            /* re-emit the light the coat totally reflects after the
                                      first bounce as a wider lobe; refracted */
#define OPT_S_RMS 256              /* with OPT_S_MEASURED: the spread LUT's two ratios
                                      root-mean-squared onto both axes (an isotropic
                                      Jacobian, which keeps an anisotropic coat's axes);
                                      refracted */

#endif
