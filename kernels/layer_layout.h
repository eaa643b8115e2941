/* layer_layout.h -- how a material stack is packed into a flat array of reals, and the
 * accessors that read a layer's RGB fields.
 *
 * brdfgen/material.py writes exactly this layout; the Python constants are read from this
 * file (brdfgen/reference/layer_layout.py, the twin).  Every layer occupies LAYER_STRIDE
 * reals; unused slots are 0.  IORs stored here are absolute (docs/design.md §2); rotations
 * as (cos φ, sin φ).
 */
#ifndef BRDFGEN_LAYER_LAYOUT_H
#define BRDFGEN_LAYER_LAYOUT_H
#include "brdfgen_real.h"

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

/* Interfaces per stack the kernels accept (brdfgen/material.py enforces it). */
#define MAX_INTERFACES 8

/* Absolute IOR n of a layer, per channel. */
inline real3 layer_eta(__global const real *layer)
{
    return (real3)(layer[LAYER_ETA], layer[LAYER_ETA + 1], layer[LAYER_ETA + 2]);
}

/* Absolute extinction coefficient k of a layer, per channel (dielectric: 0). */
inline real3 layer_k(__global const real *layer)
{
    return (real3)(layer[LAYER_K], layer[LAYER_K + 1], layer[LAYER_K + 2]);
}

/* Absorption coefficient σa of a medium layer per unit thickness, per channel. */
inline real3 layer_sigma_a(__global const real *layer)
{
    return (real3)(layer[LAYER_SIGMA_A], layer[LAYER_SIGMA_A + 1], layer[LAYER_SIGMA_A + 2]);
}

#endif
