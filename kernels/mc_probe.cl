/* mc_probe.cl -- element-wise entry points exposing the device functions of mc_rng.h and
 * mc_layered.h that read a __global stack row, so tests can compare each with its NumPy
 * twin (brdfgen.cl.device_call covers the functions taking only private values; it cannot
 * pass a __global row).  Element i uses row `rows + i * MC_STRIDE` and SoA inputs [i].
 */
#include "mc_layered.h"

/* Raw Philox4x32-10 words (the bit-for-bit test of brdfgen/reference/mc_rng.py). */
__kernel void mc_philox_words(__global const uint *c0, __global const uint *c1,
                              __global const uint *c2, __global const uint *c3,
                              const uint key0, const uint key1,
                              __global uint *r0, __global uint *r1, __global uint *r2,
                              __global uint *r3, const uint n)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    uint4 r = mc_philox4x32((uint4)(c0[i], c1[i], c2[i], c3[i]), (uint2)(key0, key1));
    r0[i] = r.x;
    r1[i] = r.y;
    r2[i] = r.z;
    r3[i] = r.w;
}

/* mc_rng_next4 twice on a fresh state: 8 uniforms per element (row-major out[i * 8 + j]). */
__kernel void mc_probe_rng(__global const uint *stream, __global const uint *sample,
                           const uint tag, const uint key0, const uint key1,
                           __global real *out, const uint n)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    mc_rng g = mc_rng_init(stream[i], sample[i], tag, key0, key1);
    real u[4];
    for (int k = 0; k < 2; ++k) {
        mc_rng_next4(&g, u);
        for (int j = 0; j < 4; ++j) out[i * 8 + k * 4 + j] = u[j];
    }
}

/* Per element: f = mc_interface_f(row, a, b); pdf = mc_interface_pdf(row, a, b, flags);
 * s = mc_sample_interface(row, a, flags, mode, uc, u1, u2) written as
 * (w.xyz, weight.rgb, pdf, ok, transmitted, delta) to smp[i * 10 + j];
 * matched = mc_index_matched(row). */
__kernel void mc_probe_interface(__global const real *rows, __global const real *ax,
                                 __global const real *ay, __global const real *az,
                                 __global const real *bx, __global const real *by,
                                 __global const real *bz, __global const int *flags,
                                 __global const int *mode, __global const real *uc,
                                 __global const real *u1, __global const real *u2,
                                 __global real *f, __global real *pdf, __global real *smp,
                                 __global int *matched, const uint n)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const real *row = rows + (size_t)i * MC_STRIDE;
    real3 a = (real3)(ax[i], ay[i], az[i]);
    real3 b = (real3)(bx[i], by[i], bz[i]);
    real3 fv = mc_interface_f(row, a, b);
    f[3 * i] = fv.x;
    f[3 * i + 1] = fv.y;
    f[3 * i + 2] = fv.z;
    pdf[i] = mc_interface_pdf(row, a, b, flags[i]);
    mc_sample s = mc_sample_interface(row, a, flags[i], mode[i], uc[i], u1[i], u2[i]);
    __global real *o = smp + (size_t)i * 10;
    o[0] = s.w.x;
    o[1] = s.w.y;
    o[2] = s.w.z;
    o[3] = s.weight.x;
    o[4] = s.weight.y;
    o[5] = s.weight.z;
    o[6] = s.pdf;
    o[7] = (real)s.ok;
    o[8] = (real)s.transmitted;
    o[9] = (real)s.delta;
    matched[i] = mc_index_matched(row);
}

/* mc_russian_roulette on a fresh rng state: out[i * 4] = survived, out[i * 4 + 1..3] the
 * rescaled beta; events[i] = draws made (0 or 1). */
__kernel void mc_probe_rr(__global const real *beta_r, __global const real *beta_g,
                          __global const real *beta_b, __global const real *flux_scale,
                          __global const int *depth, const uint key0, const uint key1,
                          __global real *out, __global uint *events, const uint n)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    mc_rng g = mc_rng_init(i, 0u, MC_TAG_EVAL, key0, key1);
    real3 beta = (real3)(beta_r[i], beta_g[i], beta_b[i]);
    int alive = mc_russian_roulette(&beta, flux_scale[i], depth[i], &g);
    out[4 * i] = (real)alive;
    out[4 * i + 1] = beta.x;
    out[4 * i + 2] = beta.y;
    out[4 * i + 3] = beta.z;
    events[i] = g.event;
}

/* Per element, on one shared stack: exit[i] = mc_exit_connection(stack, wi, w, beta, pdf,
 * delta, tr) with tr = (0.9, 0.5, 0.1) and beta = (1, 0.5, 0.25); light[i] =
 * mc_light_transmittance(stack, r, |w.z|).  Row-major (n, 3) outputs. */
__kernel void mc_probe_connections(__global const real *stack, __global const real *wi_x,
                                   __global const real *wi_y, __global const real *wi_z,
                                   __global const real *w_x, __global const real *w_y,
                                   __global const real *w_z, __global const real *pdf,
                                   __global const int *delta, __global const int *r,
                                   __global real *exit_out, __global real *light_out,
                                   const uint n)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    real3 wi = (real3)(wi_x[i], wi_y[i], wi_z[i]);
    real3 w = (real3)(w_x[i], w_y[i], w_z[i]);
    real3 e = mc_exit_connection(stack, wi, w, (real3)(R(1.0), R(0.5), R(0.25)), pdf[i],
                                 delta[i], (real3)(R(0.9), R(0.5), R(0.1)));
    real3 l = mc_light_transmittance(stack, r[i], fabs(w.z));
    exit_out[3 * i] = e.x;
    exit_out[3 * i + 1] = e.y;
    exit_out[3 * i + 2] = e.z;
    light_out[3 * i] = l.x;
    light_out[3 * i + 1] = l.y;
    light_out[3 * i + 2] = l.z;
}
