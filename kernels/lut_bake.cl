/* lut_bake.cl -- entry kernels of the LUT baker (brdfgen/lut/bake.py): one work-item per
 * LUT cell, cells given as structure-of-arrays coordinates (μ, α, η, κ), so any grid,
 * warp or sampling and the μ nodes of the E_avg rules go through the same code.
 * The integrand kind (lut_quadrature.h LUT_KIND_*) is an argument: it is uniform over a
 * launch, costs nothing measurable against a compile-time constant, and one program per
 * precision serves every LUT (PoCL compiles each kernel once per work-group size).
 */
#include "lut_integrands.h"

__kernel void lut_bake_cells(const int kind, __global const real *mu, __global const real *alpha,
                             __global const real *eta, __global const real *kappa,
                             __global const real *gl_x, __global const real *gl_w,
                             const int order, __global real *out0, __global real *out1,
                             const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real2 v = lut_cell_integral(kind, mu[i], alpha[i], eta[i], kappa[i], gl_x, gl_w, order);
    out0[i] = v.x;
    out1[i] = v.y;
}

/* FGD, stage 1: per (μ, α) pair the weights ω_j of the interpolatory rule in c
 * (lut_integrands.h); omega is n × LUT_FGD_MOMENTS. */
__kernel void lut_fgd_pair_weights(__global const real *mu, __global const real *alpha,
                                   __global const real *gl_x, __global const real *gl_w,
                                   const int order, __global const real *c_x,
                                   __global const real *c_w, __global real *omega, const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real m[LUT_FGD_MOMENTS], om[LUT_FGD_MOMENTS];
    lut_cell_moments(mu[i], alpha[i], gl_x, gl_w, order, m);
    lut_fgd_weights(m, c_x, c_w, om);
    for (int j = 0; j < LUT_FGD_MOMENTS; ++j) omega[i * LUT_FGD_MOMENTS + j] = om[j];
}

/* FGD, stage 2: one work-item per cell; `pair` indexes the cell's (μ, α) row of omega.
 * Dielectric cells with η < 1 (TIR kink in c) are integrated directly, and α = 0 takes
 * the closed form (there W is a unit mass at c = μ, and at μ = 0 that sits on the end of
 * the interpolation interval, where the interpolant may exceed F by 1e-9). */
__kernel void lut_fgd_cells(__global const int *pair, __global const real *mu,
                            __global const real *alpha, __global const real *eta,
                            __global const real *kappa, __global const real *omega,
                            __global const real *c_x, __global const real *gl_x,
                            __global const real *gl_w, const int order, __global real *out,
                            const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real e = eta[i], k = kappa[i];
    if (lut_uses_tir(LUT_KIND_FGD, e, k) || !(alpha[i] > R(0.0)))
        out[i] = lut_cell_integral(LUT_KIND_FGD, mu[i], alpha[i], e, k, gl_x, gl_w, order).x;
    else
        out[i] = lut_fgd_from_weights(omega + pair[i] * LUT_FGD_MOMENTS, c_x, e, k);
}
