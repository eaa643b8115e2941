/* layer_layout.h -- how one layer of a material stack is packed into a flat array of reals.
 *
 * brdfgen/material.py writes exactly this layout (LAYER_* constants there; a test checks
 * the two agree).  Every layer occupies LAYER_STRIDE reals; unused slots are 0.
 * IORs stored here are absolute (DESIGN.md §2); rotations as (cos φ, sin φ).
 */
#ifndef BRDFGEN_LAYER_LAYOUT_H
#define BRDFGEN_LAYER_LAYOUT_H

#define LAYER_KIND_DIELECTRIC 0
#define LAYER_KIND_CONDUCTOR 1
#define LAYER_KIND_MEDIUM 2

#define LAYER_KIND 0
#define LAYER_ETA 1        /* 3 reals: n per channel (dielectric: the same value thrice) */
#define LAYER_K 4          /* 3 reals: k per channel (dielectric: 0) */
#define LAYER_ALPHA_X 7
#define LAYER_ALPHA_Y 8
#define LAYER_COS_PHI 9
#define LAYER_SIN_PHI 10
#define LAYER_THICKNESS 11
#define LAYER_SIGMA_A 12   /* 3 reals, per unit thickness */
#define LAYER_SIGMA_S 15
#define LAYER_HG_G 16
#define LAYER_STRIDE 17

#endif
