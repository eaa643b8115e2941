/* pair_rows.h -- reading one pair of the caller's direction rows: the unit-vector check and
 * the half vector, in the input's own precision.  Shared by eval_pairs.cl load_pairs (which
 * writes the pairs as planar arrays for the pair kernels) and eval_brdf.cl's tiled refracted
 * pair kernels (which read the rows themselves, a tile at a time: no planar write and
 * re-read, docs/performance.md "Per-pair evaluation").  Macros, not functions: the same
 * statements in float and double (the type W), assigning to the caller's variables or
 * array elements.
 */
#ifndef BRDFGEN_PAIR_ROWS_H
#define BRDFGEN_PAIR_ROWS_H

#include "brdfgen_real.h"

/* Square roots that PoCL's vectoriser widens (an OpenCL builtin call keeps the loop
 * scalar, brdfgen_real.h). */
#if defined(__clang__) && defined(__has_builtin)
#if __has_builtin(__builtin_sqrtf) && __has_builtin(__builtin_sqrt)
#define SQRT_F32(x) __builtin_sqrtf(x)
#define SQRT_F64(x) __builtin_sqrt(x)
#endif
#endif
#ifndef SQRT_F32
#define SQRT_F32(x) sqrt(x)
#define SQRT_F64(x) sqrt(x)
#endif

/* Pair j of the rows wi, wo (row j at w + j·stride; stride 0 broadcasts one direction),
 * read as type W (the wider of the input's and `real`): assigns the directions (as real)
 * to XI .. ZO, the unit half vector of the pair on the side of +z (frame.h half_vector; 0
 * for wi = −wo) to HX, HY, HZ, and to BAD bit 0 where wi_j, bit 1 where wo_j is not a unit
 * vector, |w|² outside [lo2, hi2] in W (NaN and ±inf fail both comparisons).  h in the
 * input's precision: at grazing specular pairs wi + wo cancels in x and y, and summed
 * after rounding to float32 the rounding of |x| ≈ 1 (6e-8) is not small against the tilt
 * of h (cos θ ~ 1e-6 at θ = 89.9999°) -- float32 gave 0.57 relative there
 * (tests/test_float32_horizon.py). */
#define PAIR_ROW(W, SQRT, wi, stride_i, wo, stride_o, j, lo2, hi2, XI, YI, ZI, XO, YO, ZO, \
                 HX, HY, HZ, BAD)                                                          \
    {                                                                                      \
        W xi_ = wi[(j) * (stride_i)], yi_ = wi[(j) * (stride_i) + 1];                      \
        W zi_ = wi[(j) * (stride_i) + 2];                                                  \
        W xo_ = wo[(j) * (stride_o)], yo_ = wo[(j) * (stride_o) + 1];                      \
        W zo_ = wo[(j) * (stride_o) + 2];                                                  \
        W ni_ = xi_ * xi_ + yi_ * yi_ + zi_ * zi_, no_ = xo_ * xo_ + yo_ * yo_ + zo_ * zo_; \
        W x_ = xi_ + xo_, y_ = yi_ + yo_, z_ = zi_ + zo_;                                  \
        W len2_ = x_ * x_ + y_ * y_ + z_ * z_;                                             \
        int ok_ = len2_ > (W)0;                                                            \
        W inv_ = (W)1 / SQRT(ok_ ? len2_ : (W)1);                                          \
        inv_ = z_ < (W)0 ? -inv_ : inv_;                                                   \
        inv_ = ok_ ? inv_ : (W)0;                                                          \
        XI = (real)xi_; YI = (real)yi_; ZI = (real)zi_;                                    \
        XO = (real)xo_; YO = (real)yo_; ZO = (real)zo_;                                    \
        HX = (real)(x_ * inv_); HY = (real)(y_ * inv_); HZ = (real)(z_ * inv_);            \
        BAD = (uchar)(((ni_ >= (lo2)) & (ni_ <= (hi2)) ? 0 : 1) |                          \
                      ((no_ >= (lo2)) & (no_ <= (hi2)) ? 0 : 2));                          \
    }

#endif
