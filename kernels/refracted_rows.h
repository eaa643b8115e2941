/* refracted_rows.h -- the refracted-lobe model (refracted.h) over a Rusinkiewicz table row:
 * (θh, φh, θd) fixed, φd varying, written for vectorisation across the row's cells.
 *
 * The refracted lobes depend on both directions' cosines and azimuths (refracted.h), so,
 * unlike the statistical lobes of table_rows.h, almost nothing of them is one value per
 * row: per row are the half vector, cos θd (the exact top lobe's D and Fresnel, which
 * table_rows.h row_add_lobe adds), the layer rows and for every interface its own h-space
 * covariance, its IOR relative to the medium above and its Fresnel case.  The speed comes
 * from evaluating the rest -- records, spreads, refraction, Fresnel, the two lobes, the
 * energy cap -- for REFR_ROW_TILE cells at once in loops over cells whose bodies are scalar
 * arithmetic, selects, vsqrt/vlog (brdfgen_real.h), pow055_v / pow_inv11_v and gathers (PoCL widens such a
 * loop; an OpenCL builtin, a real3, an inner loop or an out-of-line call keeps it scalar: brdfgen_real.h,
 * docs/performance.md).  The loops over interfaces and over the crossings above one sit
 * outside the loops over cells.  One call evaluates up to REFR_ROW_BLOCK rows of the same
 * (θh, θd): turning a pair about z by φh keeps both cosines, so what depends on them alone
 * (the records and weights, the refracted z, wi_k·h_k and the Fresnel) is computed once per
 * tile for all of them, and a tile holds only cells with both directions above the surface
 * (the others get no deeper lobe).
 *
 * Every function here is the per-cell function of refracted.h (or covariance.h,
 * microfacet_interface.h) it names, restated on scalars (one record entry, one covariance
 * (a, b, c), one channel) with the same operations up to rounding: hypot as the vsqrt of
 * the sum of squares, rsqrt as 1 / vsqrt, divisions by one value as products with its
 * reciprocal and D G2's divisions merged (refracted_ggx_dg_xyz), the lobe's half vector
 * formed before the turn into its frame (microfacet_reflection_dg_xyz), in float32 a
 * polynomial atan2 and the trapped lobe's roughness from the lobe's by a polynomial ratio
 * (variance_to_roughness_twice_v).  A change
 * to the per-cell math must be made here too: tests/test_refracted_rows.py pins the row
 * path to the per-cell path (material_brdf) in float32 and float64 and fails otherwise.
 * Twin: brdfgen/reference/refracted_rows.py (same names, same argument order).
 *
 * Why one header of ~720 lines: it is one concept, the refracted lobes over table rows,
 * and its functions are restatements of per-cell ones that must change together with them;
 * kept side by side (and beside their one twin module) a change to the per-cell math is
 * mirrored in one place, and the energy cap's restatement stays one local function.
 */
#ifndef BRDFGEN_REFRACTED_ROWS_H
#define BRDFGEN_REFRACTED_ROWS_H
#include "brdfgen_real.h"
#include "covariance.h"
#include "fresnel.h"
#include "layer_layout.h"
#include "microfacet_interface.h"
#include "model_options.h"
#include "refracted.h"
#include "table_rows.h"

/* Cells evaluated together: the private per-cell arrays of one tile (about 20 arrays).  A
 * tile's cells are padded to a multiple of REFR_ROW_LANES (the widest vector of reals the
 * loops over a tile use, 16 floats in a 512-bit register with AVX-512, BRDFGEN_TILE_LOOP;
 * a multiple of 8, the 256-bit width, too) by repeating its last cell: a row of 90 cells
 * otherwise leaves two cells per row to the scalar remainder loop of every loop over
 * cells (measured: 18 % of the time). */
#define REFR_ROW_TILE 32
#define REFR_ROW_LANES 16
/* Rows of the same (θh, θd) one call of refracted_rows_add_deeper evaluates: the φh
 * samples that share a tile's φh-independent part (its records, weights and Fresnel). */
#define REFR_ROW_BLOCK 16

/* min, max and the clamp to [0, 1] of the tile loops as selects: x86's vminps / vmaxps
 * (a < b ? a : b) alone, where the builtins' fmin / fmax (brdfgen_real.h vfmin, vfmax)
 * add an unordered compare and a blend per call for their NaN rule (measured: 3-4 % of
 * the pair kernel, docs/performance.md "Fifth pass").  The same values for ordered
 * operands; a NaN in a gives b, as fmin / fmax do: every call here puts the computed value
 * first and a bound or a second computed value that is never NaN second. */
BRDFGEN_INLINE real tile_min(real a, real b) { return a < b ? a : b; }

BRDFGEN_INLINE real tile_max(real a, real b) { return a > b ? a : b; }

BRDFGEN_INLINE real tile_clamp01(real x) { return tile_min(tile_max(x, R(0.0)), R(1.0)); }

/* wi and wo of cell j of a row in the surface frame: half_diff_cs_to_directions
 * (table_param.h) written out per component, as table_rows.h row_add_lobe does. */
BRDFGEN_INLINE void row_cell_directions(real cos_theta_h, real sin_theta_h, real cos_phi_h,
                                        real sin_phi_h, real cos_theta_d, real sin_theta_d,
                                        real cos_phi_d, real sin_phi_d, real *xi, real *yi,
                                        real *zi, real *xo, real *yo, real *zo)
{
    real dx = sin_theta_d * cos_phi_d, dy = sin_theta_d * sin_phi_d;
    real axi = cos_theta_h * dx + sin_theta_h * cos_theta_d;
    real axo = -cos_theta_h * dx + sin_theta_h * cos_theta_d;
    *zi = -sin_theta_h * dx + cos_theta_h * cos_theta_d;
    *zo = sin_theta_h * dx + cos_theta_h * cos_theta_d;
    *xi = cos_phi_h * axi - sin_phi_h * dy;
    *yi = sin_phi_h * axi + cos_phi_h * dy;
    *xo = cos_phi_h * axo + sin_phi_h * dy;
    *yo = sin_phi_h * axo - cos_phi_h * dy;
}

/* The tile records: the direction cache's and the weight table's entries that the tile
 * code reads, laid out for its gathers (brdfgen/refracted.py refracted_tile_records builds
 * them on the host from the two tables, once per material).  Both tables are linear
 * between nodes; a record of interval j (nodes j, j + 1) and slot k holds REFR_TILE_FIELDS
 * pairs (value at node j, value at node j + 1 minus it), so one 64-bit gather of adjacent
 * reals serves both nodes and the mix is value + difference · w (one fma), and a pair's
 * eight entries of one cosine and slot share one 64-byte line; the two nodes' records
 * were REFR_RECORD · MAX_INTERFACES reals apart (two lines, two 32-bit gathers per entry).
 * Slot-major: slot k's records of all intervals are contiguous, so the loop over a tile
 * for interface k reads 16 kB (float32) of the direction cache's part, which stays in L1,
 * instead of a stride over every slot (139 kB).  First the weight table's part, per slot
 * its (REFR_MS_NODES − 1) intervals (fields 0..5: b RGB, a RGB, refracted_ms_weight's;
 * 6, 7 unused), then the direction cache's, per slot its (n_nodes − 1) intervals: slot k
 * holds its t RGB, p_k and iso_k and the crossing above it (slot k − 1)'s q, κ∥, κ⊥ --
 * what interface k's lobes read (refracted_tile_deeper). */
#define REFR_TILE_FIELDS 8
#define REFR_TILE_T 0         /* 3: t RGB of slot k (REFR_T) */
#define REFR_TILE_P 3         /* p_k (REFR_P) */
#define REFR_TILE_ISO 4       /* iso_k (REFR_ISO) */
#define REFR_TILE_Q 5         /* q of slot k − 1 (REFR_Q) */
#define REFR_TILE_KPAR 6      /* κ∥ of slot k − 1 (REFR_KPAR) */
#define REFR_TILE_KPERP 7     /* κ⊥ of slot k − 1 (REFR_KPERP) */
/* pairs of the weight table's part, before the direction cache's */
#define REFR_TILE_MS_PAIRS ((REFR_MS_NODES - 1) * MAX_INTERFACES * REFR_TILE_FIELDS)

/* The interval of a table on n_nodes nodes μ_j = j / (n_nodes − 1) that holds cosine μ
 * (clamped to [0, 1]): *o, the offset (in pairs) of its record within a slot's records,
 * and *w, μ's weight toward node j + 1 (the last interval takes μ = 1 with w = 1, as
 * refracted_record). */
BRDFGEN_INLINE void refracted_tile_node(int n_nodes, real mu, int *o, real *w)
{
    real t = tile_clamp01(mu) * (real)(n_nodes - 1);
    int j = (int)t;
    j = j < n_nodes - 2 ? j : n_nodes - 2;
    *w = t - (real)j;
    /* one int offset (the gathers then take 32-bit indices: twice as wide) */
    *o = j * REFR_TILE_FIELDS;
}

/* value + difference · w of the pair at offset o (in pairs) of the tile records: in
 * float32 on a little-endian device one 64-bit load (a 64-bit gather in the loops over a
 * tile: half the loads of two 32-bit ones; the low half is the value), else two loads. */
BRDFGEN_INLINE real refracted_tile_pair(__global const real *tile, int o, real w)
{
#if BRDFGEN_DOUBLE || !defined(__ENDIAN_LITTLE__)
    return tile[2 * o] + tile[2 * o + 1] * w;
#else
    ulong v = ((__global const ulong *)tile)[o];
    return as_float((uint)v) + as_float((uint)(v >> 32)) * w;
#endif
}

/* Entry field (REFR_TILE_T ..) of slot k's direction-cache record at cosine μ, linear
 * between the direction cache's n_nodes nodes: refracted_record's entry. */
BRDFGEN_INLINE real refracted_tile_record_entry(__global const real *tile, int n_nodes,
                                                real mu, int k, int field)
{
    int o;
    real w;
    refracted_tile_node(n_nodes, mu, &o, &w);
    int slot = REFR_TILE_MS_PAIRS + k * ((n_nodes - 1) * REFR_TILE_FIELDS);
    return refracted_tile_pair(tile, slot + o + field, w);
}

/* Entry field (0..5: b RGB, a RGB) of slot k's weights at cosine μ, linear between the
 * weight table's REFR_MS_NODES nodes: refracted_ms_weight's entry. */
BRDFGEN_INLINE real refracted_tile_ms_entry(__global const real *tile, real mu, int k,
                                            int field)
{
    int o;
    real w;
    refracted_tile_node(REFR_MS_NODES, mu, &o, &w);
    return refracted_tile_pair(tile, k * ((REFR_MS_NODES - 1) * REFR_TILE_FIELDS) + o + field,
                               w);
}

/* (cos φ, sin φ) of a direction's azimuth, (1, 0) on the normal: spread_covariance's. */
BRDFGEN_INLINE void direction_azimuth_cs(real x, real y, real *cos_phi, real *sin_phi)
{
    real r2 = x * x + y * y;
    int off = r2 > R(0.0);
    real inv = off ? R(1.0) / vsqrt(off ? r2 : R(1.0)) : R(0.0);
    *cos_phi = off ? x * inv : R(1.0);
    *sin_phi = y * inv;
}

/* One crossing's J Σ J of spread_covariance, (*m11, *m12, *m22), with
 * J = P(φ) diag(κ∥, κ⊥) P(φ)ᵀ at the azimuth (cos_phi, sin_phi), Σ = (s_a, s_b, s_c)
 * the crossing's slope covariance: the same for every interface below the crossing
 * (spread_add_term weights it by that interface's p_k). */
BRDFGEN_INLINE void crossing_spread_term(real kpar, real kperp, real cos_phi, real sin_phi,
                                         real s_a, real s_b, real s_c, real *m11, real *m12,
                                         real *m22)
{
    real cp = cos_phi, sp = sin_phi;
    real j11 = kpar * cp * cp + kperp * sp * sp;
    real j12 = (kpar - kperp) * cp * sp;
    real j22 = kpar * sp * sp + kperp * cp * cp;
    *m11 = j11 * (j11 * s_a + j12 * s_b) + j12 * (j11 * s_b + j12 * s_c);
    *m12 = j11 * (j12 * s_a + j22 * s_b) + j12 * (j12 * s_b + j22 * s_c);
    *m22 = j12 * (j12 * s_a + j22 * s_b) + j22 * (j12 * s_b + j22 * s_c);
}

/* One crossing's term of spread_covariance added to (*a, *b, *c): f J Σ J with the
 * crossing's J Σ J (m11, m12, m22) (crossing_spread_term) and f = p_k q_j. */
BRDFGEN_INLINE void spread_add_term(real f, real m11, real m12, real m22, real *a, real *b,
                                    real *c)
{
    *a += f * m11;
    *b += f * m12;
    *c += f * m22;
}

/* covariance.h cov_principal's eigenvalues and unnormalised λmax eigenvector (vx, vy) on
 * scalars: hypot(x, y) as vsqrt(x² + y²) (the covariances here are roughness² and h-space
 * variances, far from float32's over- and underflow), the branch as selects. */
BRDFGEN_INLINE void cov_principal_axis_abc(real a, real b, real c, real *lmax, real *lmin,
                                           real *vx, real *vy)
{
    real m = R(0.5) * (a + c);
    real det = tile_max(a * c - b * b, R(0.0));
    real hd = R(0.5) * (a - c);
    real l1 = m + vsqrt(hd * hd + b * b);
    int pos = l1 > R(0.0);
    real l2 = pos ? tile_min(det / (pos ? l1 : R(1.0)), m) : R(0.0);
    *vx = a < c ? b : l1 - c;
    *vy = a < c ? l1 - a : b;
    *lmax = l1;
    *lmin = tile_max(l2, R(0.0));
}

/* covariance.h cov_principal on scalars: cov_principal_axis_abc's axis normalised, rsqrt
 * as 1 / vsqrt, (1, 0) for an isotropic covariance. */
BRDFGEN_INLINE void cov_principal_abc(real a, real b, real c, real *lmax, real *lmin,
                                      real *cos_psi, real *sin_psi)
{
    real vx, vy;
    cov_principal_axis_abc(a, b, c, lmax, lmin, &vx, &vy);
    real n2 = vx * vx + vy * vy;
    int ok = n2 > R(0.0);
    real inv = R(1.0) / vsqrt(ok ? n2 : R(1.0));
    *cos_psi = ok ? vx * inv : R(1.0);
    *sin_psi = ok ? vy * inv : R(0.0);
}

/* y^(1/1.1) for y in [1, 2]: in float32 a degree-7 polynomial in 2y − 3 (the Chebyshev
 * fit of y^(1/1.1) on [1, 2], rewritten in powers; 1.1e-8 relative in exact arithmetic,
 * 1.1e-7 evaluated in float32); float64 keeps exp and log. */
BRDFGEN_INLINE real roughness_ratio_root(real y)
{
#if BRDFGEN_DOUBLE
    return exp(log(y) / R(1.1));
#else
    real t = R(2.0) * y - R(3.0);
    return ((((((R(1.8430793237e-6) * t - R(7.3971350355e-6)) * t + R(2.8705578635e-5)) * t
               - R(1.3969715716e-4)) * t + R(8.0463121885e-4)) * t - R(6.6379056706e-3)) * t
            + R(4.3809572939e-1)) * t + R(1.4457159204);
#endif
}

/* The exponent part of x^p for positive normal x = 2^e y, y in [1, 2), and 0 < p < 1
 * given as p_hi + p_lo (p_hi with at most 16 significant bits, so p_hi e is exact):
 * returns 2^(p e) and writes y; x^p is then 2^(p e) y^p (pow055_v, pow_inv11_v).  In
 * float32 2^(p e) = 2^n 2^f with n the integer nearest p_hi e and f = (p_hi e − n) +
 * p_lo e, |f| ≤ 0.5 + 2e-4, 2^f the degree-6 Chebyshev fit of 2^f on [−0.5, 0.5] in
 * powers of f (2.6e-9 relative in exact arithmetic, 1.0e-7 evaluated in float32): the
 * bits of x and a polynomial, which widen, and none of vlog's error on log x carried into
 * the result (exp(p log x) carries |p log x| ulp).  float64: the builtins. */
BRDFGEN_INLINE real pow2_exponent_v(real x, real p_hi, real p_lo, real *y)
{
#if BRDFGEN_DOUBLE
    real fe = floor(log2(x));
    *y = x * exp2(-fe);
    return exp2((p_hi + p_lo) * fe);
#else
    int ix = as_int(x);
    *y = as_float((ix & 0x007fffff) | 0x3f800000);
    float fe = (float)(((ix >> 23) & 0xff) - 127);
    float hi = p_hi * fe;
    int n = (int)(hi + (hi >= 0.0f ? 0.5f : -0.5f));
    float f = (hi - (float)n) + p_lo * fe;
    float q = (((((1.5469731982e-4f * f + 1.3400432165e-3f) * f + 9.6180256029e-3f) * f
                 + 5.5503272142e-2f) * f + 2.4022651214e-1f) * f + 6.9314720671e-1f) * f
              + 1.0f;
    return q * as_float((n + 127) << 23);
#endif
}

/* x^0.55 for positive normal x ≤ 1 (roughness2_to_variance_v's α^1.1 of α² = x): in
 * float32 pow2_exponent_v times y^0.55 by the degree-7 Chebyshev fit on [1, 2] in powers of
 * 2y − 3 (2.5e-8 relative in exact arithmetic, 1.0e-7 evaluated in float32); about 2e-7
 * relative in all, fewer operations than vexp(0.55 vlog x) (docs/performance.md "Per-pair
 * evaluation").  float64: exp and log. */
BRDFGEN_INLINE real pow055_v(real x)
{
#if BRDFGEN_DOUBLE
    return exp(R(0.55) * log(x));
#else
    float y;
    float s = pow2_exponent_v(x, 0.5500030517578125f, -3.0517578125e-6f, &y);
    float t = 2.0f * y - 3.0f;
    return s * (((((((9.9262838995e-6f * t - 3.7171378776e-5f) * t + 1.2877483626e-4f) * t
                    - 5.6201666037e-4f) * t + 2.7690674516e-3f) * t - 1.7185797644e-2f) * t
                 + 2.2913507629e-1f) * t + 1.2498278556f);
#endif
}

/* x^(1/1.1) for positive normal x ≤ 1 (variance_to_roughness's): in float32
 * pow2_exponent_v times y^(1/1.1) by roughness_ratio_root (the same function on [1, 2]);
 * float64: exp and log. */
BRDFGEN_INLINE real pow_inv11_v(real x)
{
#if BRDFGEN_DOUBLE
    return exp(log(x) / R(1.1));
#else
    float y;
    float s = pow2_exponent_v(x, 0.909088134765625f, 2.7743252840606303e-6f, &y);
    return s * roughness_ratio_root(y);
#endif
}

/* covariance.h roughness_to_variance of α = √λ without calls: h(√λ) = λ^0.55 /
 * (1 − λ^0.55), λ clamped to [0, H_ALPHA_MAX²] (α^1.1 as pow055_v(λ): no square root). */
BRDFGEN_INLINE real roughness2_to_variance_v(real lambda)
{
    real l = tile_min(tile_max(lambda, R(0.0)), H_ALPHA_MAX * H_ALPHA_MAX);
    int pos = l > R(0.0);
    real a11 = pos ? pow055_v(pos ? l : R(1.0)) : R(0.0);
    return a11 / (R(1.0) - a11);
}

/* covariance.h variance_to_roughness without calls: (v / (1 + v))^(1/1.1) by
 * pow_inv11_v. */
BRDFGEN_INLINE real variance_to_roughness_v(real v)
{
    v = tile_max(v, R(0.0));
    real x = v / (R(1.0) + v);
    int pos = x > R(0.0);
    return pos ? pow_inv11_v(pos ? x : R(1.0)) : R(0.0);
}

/* variance_to_roughness_v of v and of 2v: α(2v) = α(v) (2 / (1 + x))^(1/1.1) with
 * x = v / (1 + v) = α(v)^1.1, since 2v / (1 + 2v) = 2x / (1 + x) (the trapped light's
 * lobe has twice the variance, refracted.h refracted_lobe_dg): one pow_inv11_v for both;
 * 2 / (1 + x) is in [1, 2]. */
BRDFGEN_INLINE void variance_to_roughness_twice_v(real v, real *alpha, real *alpha2)
{
    v = tile_max(v, R(0.0));
    real x = v / (R(1.0) + v);
    int pos = x > R(0.0);
    real a = pos ? pow_inv11_v(pos ? x : R(1.0)) : R(0.0);
    *alpha = a;
    *alpha2 = a * roughness_ratio_root(R(2.0) / (R(1.0) + x));
}

/* refracted.h spread_to_h on scalars: h(√λ) along each principal axis of (a, b, c); the
 * axis enters only as cos², sin² and cos sin, so as (vx², vy², vx vy) / |v|² (no root). */
BRDFGEN_INLINE void spread_to_h_abc(real a, real b, real c, real *ha, real *hb, real *hc)
{
    real l1, l2, vx, vy;
    cov_principal_axis_abc(a, b, c, &l1, &l2, &vx, &vy);
    real n2 = vx * vx + vy * vy;
    int ok = n2 > R(0.0);
    real inv2 = R(1.0) / (ok ? n2 : R(1.0));
    real d1 = roughness2_to_variance_v(l1), d2 = roughness2_to_variance_v(l2);
    real c2 = ok ? vx * vx * inv2 : R(1.0), s2 = ok ? vy * vy * inv2 : R(0.0);
    real x = ok ? vx * vy * inv2 : R(0.0);
    *ha = c2 * d1 + s2 * d2;
    *hb = x * (d1 - d2);
    *hc = s2 * d1 + c2 * d2;
}

/* refracted.h refract_into on scalars: (*xn, *yn, *zn) = w refracted into a medium of IOR
 * n; returns 0 where n sin θ cannot be matched or z ≤ 0.  The divisions by n and n² as
 * products with their reciprocals (one rounding more each; n is the same for a whole loop,
 * so the reciprocals are computed once per loop). */
BRDFGEN_INLINE int refract_into_xyz(real x, real y, real z, real n, real *xn, real *yn,
                                    real *zn)
{
    real inv = R(1.0) / n;
    real z2 = ((n - R(1.0)) * (n + R(1.0)) + z * z) * (R(1.0) / (n * n));
    *xn = x * inv;
    *yn = y * inv;
    *zn = vsqrt(tile_max(z2, R(0.0)));
    return (z2 > R(0.0)) & (z > R(0.0));
}

/* microfacet_interface.h interface_fresnel_rgb_case on scalars: the RGB Fresnel at
 * cos θ = c of relative IOR (eta, k) per channel, with its case given (a constant after
 * inlining: no branch left in the loop). */
BRDFGEN_INLINE void interface_fresnel_rgb_abc(real c, real eta_r, real eta_g, real eta_b,
                                              real k_r, real k_g, real k_b, int fresnel_case,
                                              real *f_r, real *f_g, real *f_b)
{
    if (fresnel_case == FRESNEL_CASE_CONDUCTOR) {
        *f_r = fresnel_conductor(c, eta_r, k_r);
        *f_g = fresnel_conductor(c, eta_g, k_g);
        *f_b = fresnel_conductor(c, eta_b, k_b);
    } else if (fresnel_case == FRESNEL_CASE_DIELECTRIC) {
        real f = fresnel_dielectric(c, eta_r);
        *f_r = f;
        *f_g = f;
        *f_b = f;
    } else {
        *f_r = fresnel_dielectric(c, eta_r);
        *f_g = fresnel_dielectric(c, eta_g);
        *f_b = fresnel_dielectric(c, eta_b);
    }
}

/* atan2(y, x) in (−π, π] without the call in float32 (PoCL has no vector atan2): Cephes'
 * atanf reduction to |t| ≤ tan(π/8) and its degree-9 odd polynomial (Moshier 1989,
 * "Methods and Programs for Mathematical Functions", atanf.c; 1.2e-7 relative), then the
 * quadrant; atan2(0, 0) = 0 as the builtin.  The reduced argument is one division: lo / hi,
 * or (lo − hi) / (lo + hi) = (q − 1) / (q + 1) above tan(π/8).  float64 keeps the builtin
 * (its bakes are not the speed target; the polynomial would need twice the degree). */
BRDFGEN_INLINE real row_atan2(real y, real x)
{
#if BRDFGEN_DOUBLE
    return atan2(y, x);
#else
    real ax = vfabs(x), ay = vfabs(y);
    real hi = tile_max(ax, ay), lo = tile_min(ax, ay);
    int big = lo > R(0.41421356237309504880) * hi;      /* q = lo / hi > tan(π/8) */
    real num = big ? lo - hi : lo, den = big ? lo + hi : hi;
    real t = num / (den > R(0.0) ? den : R(1.0));
    real z = t * t;
    real p = (((R(8.05374449538e-2) * z - R(1.38776856032e-1)) * z + R(1.99777106478e-1))
              * z - R(3.33329491539e-1)) * z * t + t;
    real a = big ? p + R(0.78539816339744830962) : p;   /* atan(q), q = lo / hi */
    a = ay > ax ? R(1.57079632679489661923) - a : a;
    a = x < R(0.0) ? R(3.14159265358979323846) - a : a;
    return y < R(0.0) ? -a : a;
#endif
}

/* energy_cap.h energy_cap, RGB, of the cap table cap at direction (x, y, z) (in the frame
 * the table's azimuths are measured in): per channel min(1, max(0, 1 − A_top) / A_lobes)
 * from the table's two bounds (energy_cap_top: bilinear over u = sqrt(cos θ) and the
 * log-roughness coordinate t of the azimuth in the top interface's frame;
 * energy_cap_lobes: over u and φ ∈ [0, π), periodic in φ), in scalar arithmetic with vlog,
 * row_atan2 and selects for the loops PoCL vectorises; the table coordinates are found once
 * for the three channels.  The refracted lobes' cap (refracted_cap_rgb) and the
 * statistical lobes' (statistical_cap.h statistical_cap_rgb) read their tables through
 * it. */
BRDFGEN_INLINE void energy_cap_rgb(__global const real *cap, real x, real y, real z,
                                   real *c_r, real *c_g, real *c_b)
{
    real u = vsqrt(tile_clamp01(z)) * (real)(REFR_CAP_MU - 1);
    int i = (int)u;
    i = i < REFR_CAP_MU - 2 ? i : REFR_CAP_MU - 2;
    real wu = u - (real)i;
    /* A_top's coordinates (energy_cap_top) */
    real xl = cap[0] * x + cap[1] * y, yl = -cap[1] * x + cap[0] * y;
    real r2 = xl * xl + yl * yl;
    real c2 = r2 > R(0.0) ? xl * xl / (r2 > R(0.0) ? r2 : R(1.0)) : R(1.0);
    real a2 = cap[2] * c2 + cap[3] * (R(1.0) - c2);
    real t = tile_clamp01((R(0.5) * vlog(a2) - cap[4]) * cap[5]) * (real)(REFR_CAP_T - 1);
    int jt = (int)t;
    jt = jt < REFR_CAP_T - 2 ? jt : REFR_CAP_T - 2;
    real wt = t - (real)jt;
    int t00 = 3 * (i * REFR_CAP_T + jt), t10 = t00 + 3 * REFR_CAP_T;
    /* A_lobes' coordinates (energy_cap_lobes) */
    real phi = row_atan2(y, x);
    real tp = (phi < R(0.0) ? phi + R(3.14159265358979323846) : phi)
        * (R(1.0) / R(3.14159265358979323846)) * (real)REFR_CAP_PHI;
    int j = (int)tp;
    j = j < REFR_CAP_PHI - 1 ? j : REFR_CAP_PHI - 1;
    real wp = tp - (real)j;
    int j1 = j + 1 < REFR_CAP_PHI ? j + 1 : 0;
    int d00 = 3 * (i * REFR_CAP_PHI + j), d01 = 3 * (i * REFR_CAP_PHI + j1);
    __global const real *top = cap + REFR_CAP_TOP, *deep = cap + REFR_CAP_DEEP;
    /* channel ch: the two bounds, then the room left by the top and the lobes'
     * share of it (divided only where the lobes exceed the room, a_lobes > room ≥ 0) */
#define ENERGY_CAP_OF(ch, out)                                                            \
    {                                                                                     \
        real tlo = top[t00 + ch] + (top[t00 + 3 + ch] - top[t00 + ch]) * wt;              \
        real thi = top[t10 + ch] + (top[t10 + 3 + ch] - top[t10 + ch]) * wt;              \
        real a_top = tlo + (thi - tlo) * wu;                                              \
        int e00 = d00 + ch, e01 = d01 + ch, e10 = d00 + 3 * REFR_CAP_PHI + ch;            \
        int e11 = d01 + 3 * REFR_CAP_PHI + ch;                                            \
        real lo = deep[e00] + (deep[e01] - deep[e00]) * wp;                               \
        real hi = deep[e10] + (deep[e11] - deep[e10]) * wp;                               \
        real a_lobes = lo + (hi - lo) * wu;                                               \
        real room = tile_max(R(1.0) - a_top, R(0.0));                                        \
        real q = room / (a_lobes > room ? a_lobes : R(1.0));                              \
        *(out) = a_lobes > room ? q : R(1.0);                                             \
    }
    ENERGY_CAP_OF(0, c_r)
    ENERGY_CAP_OF(1, c_g)
    ENERGY_CAP_OF(2, c_b)
#undef ENERGY_CAP_OF
}

/* refracted.h refracted_cap, RGB, at direction (x, y, z): energy_cap_rgb of the cap table
 * after the weight table in ms. */
BRDFGEN_INLINE void refracted_cap_rgb(__global const real *ms, real x, real y, real z,
                                      real *c_r, real *c_g, real *c_b)
{
    energy_cap_rgb(ms + REFR_MS_SIZE, x, y, z, c_r, c_g, c_b);
}

/* microfacet_interface.h microfacet_reflection_dg_xyz (GGX D G2 / (4 cos θi cos θo), the
 * axes turned by ψ) with its four divisions as two: D = 1 / (π αu αv t²) with
 * t = (hu² αv² + hv² αu²) / (αu² αv²) + hz², and D G2 / (4 cos cos) =
 * 0.5 / (π αu αv t² (cos θo s_i + cos θi s_o)) over one division (s the G2 roots).  The
 * callers' α ≥ REFR_ALPHA_MIN keeps αu² αv² and the product normal in float32. */
BRDFGEN_INLINE real refracted_ggx_dg_xyz(real xi, real yi, real zi, real xo, real yo,
                                         real zo, real hx, real hy, real hz, real alpha_u,
                                         real alpha_v, real cos_psi, real sin_psi)
{
    real c = cos_psi, s = sin_psi;
    real hu = c * hx + s * hy, hv = c * hy - s * hx;
    real au2 = alpha_u * alpha_u, av2 = alpha_v * alpha_v;
    real t = (hu * hu * av2 + hv * hv * au2) / (au2 * av2) + hz * hz;
    real xiu = c * xi + s * yi, xiv = c * yi - s * xi;
    real xou = c * xo + s * yo, xov = c * yo - s * xo;
    real si = vsqrt(zi * zi + au2 * (xiu * xiu) + av2 * (xiv * xiv));
    real so = vsqrt(zo * zo + au2 * (xou * xou) + av2 * (xov * xov));
    real den = BRDFGEN_PI * alpha_u * alpha_v * t * t * (zo * si + zi * so);
    int ok = (zi > R(0.0)) & (zo > R(0.0)) & (hz > R(0.0)) & (den > R(0.0));
    real dg = R(0.5) / (ok ? den : R(1.0));
    return ok ? dg : R(0.0);
}

/* The D G2 / (4 cos cos) of refracted_lobe_dg at refracted directions wi_k, wo_k (and
 * their unit half vector h) for the principal roughness² l1, l2 (already scaled) and axis
 * (cos ψ, sin ψ) of the lobe's h-space covariance, α clamped to [REFR_ALPHA_MIN,
 * REFR_ALPHA_MAX]: *dg1 for (l1, l2), *dg2 for (2 l1, 2 l2) (the trapped light's lobe:
 * 2Σ has Σ's axes and twice its eigenvalues). */
BRDFGEN_INLINE void refracted_lobe_dg_abc(real xi, real yi, real zi, real xo, real yo,
                                          real zo, real hx, real hy, real hz, real l1,
                                          real l2, real cos_psi, real sin_psi, real *dg1,
                                          real *dg2)
{
    real au, au2, av, av2;
    variance_to_roughness_twice_v(l1, &au, &au2);
    variance_to_roughness_twice_v(l2, &av, &av2);
    au = tile_min(tile_max(au, REFR_ALPHA_MIN), REFR_ALPHA_MAX);
    av = tile_min(tile_max(av, REFR_ALPHA_MIN), REFR_ALPHA_MAX);
    au2 = tile_min(tile_max(au2, REFR_ALPHA_MIN), REFR_ALPHA_MAX);
    av2 = tile_min(tile_max(av2, REFR_ALPHA_MIN), REFR_ALPHA_MAX);
    *dg1 = refracted_ggx_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, au, av, cos_psi,
                                sin_psi);
    *dg2 = refracted_ggx_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, au2, av2, cos_psi,
                                sin_psi);
}

/* The φh-independent part of interface k's lobes (refracted_deeper_brdf's term k) at the
 * m cells of a tile of directions (xi.., xo..) at φh = 0: turning the pair about z by φh
 * keeps both cosines, so the records and weights gathered at them, the refracted z
 * components, |wi_k + wo_k| (as hinv) and wi_k·h_k (so the Fresnel) hold for every row of
 * the same (θh, θd) (docs/accuracy.md "The bake-time trade").  Writes per cell the
 * refracted z (zik, zok), 1 / |wi_k + wo_k| (hinv, 0 for opposite directions), the half
 * vector's z (hz), ok = both refract, and the lobes' weights a = w1 T F and b = w2 T F per channel (T the
 * transmittance product / n², w1 / w2 refracted_ms_weight's, F at wi_k·h_k); n the
 * medium's IOR, eta/k the interface's IOR relative to it, fresnel_case its case. */
BRDFGEN_INLINE void refracted_row_interface_fixed(
    __global const real *tile, int n_nodes, int k, real n,
    real eta_r, real eta_g, real eta_b, real k_r, real k_g, real k_b, int fresnel_case, int m,
    const real *xi, const real *yi, const real *zi, const real *xo, const real *yo,
    const real *zo, real *zik_, real *zok_, real *hinv_, real *hz_, int *ok_, real *a_r,
    real *a_g, real *a_b, real *b_r, real *b_g, real *b_b)
{
    real inv_n2 = R(1.0) / (n * n);
    BRDFGEN_TILE_LOOP
    for (int j = 0; j < m; ++j) {
        real xik, yik, zik, xok, yok, zok;
        int ok = refract_into_xyz(xi[j], yi[j], zi[j], n, &xik, &yik, &zik);
        ok = refract_into_xyz(xo[j], yo[j], zo[j], n, &xok, &yok, &zok) & ok;
        /* frame.h half_vector: (wi + wo) / |wi + wo|, 0 for opposite directions */
        real hx = xik + xok, hy = yik + yok, hz = zik + zok;
        real hn2 = hx * hx + hy * hy + hz * hz;
        real hinv = hn2 > R(0.0) ? R(1.0) / vsqrt(hn2 > R(0.0) ? hn2 : R(1.0)) : R(0.0);
        hx *= hinv;
        hy *= hinv;
        hz *= hinv;
        real fr, fg, fb;
        interface_fresnel_rgb_abc(xik * hx + yik * hy + zik * hz, eta_r, eta_g, eta_b, k_r,
                                  k_g, k_b, fresnel_case, &fr, &fg, &fb);
        real mi = zi[j], mo = zo[j];
        real t_r = refracted_tile_record_entry(tile, n_nodes, mi, k, REFR_TILE_T)
            * refracted_tile_record_entry(tile, n_nodes, mo, k, REFR_TILE_T) * inv_n2;
        real t_g = refracted_tile_record_entry(tile, n_nodes, mi, k, REFR_TILE_T + 1)
            * refracted_tile_record_entry(tile, n_nodes, mo, k, REFR_TILE_T + 1) * inv_n2;
        real t_b = refracted_tile_record_entry(tile, n_nodes, mi, k, REFR_TILE_T + 2)
            * refracted_tile_record_entry(tile, n_nodes, mo, k, REFR_TILE_T + 2) * inv_n2;
        real w1_r = refracted_tile_ms_entry(tile, mi, k, 0)
            * refracted_tile_ms_entry(tile, mo, k, 0);
        real w1_g = refracted_tile_ms_entry(tile, mi, k, 1)
            * refracted_tile_ms_entry(tile, mo, k, 1);
        real w1_b = refracted_tile_ms_entry(tile, mi, k, 2)
            * refracted_tile_ms_entry(tile, mo, k, 2);
        real w2_r = refracted_tile_ms_entry(tile, mi, k, 3)
            * refracted_tile_ms_entry(tile, mo, k, 3);
        real w2_g = refracted_tile_ms_entry(tile, mi, k, 4)
            * refracted_tile_ms_entry(tile, mo, k, 4);
        real w2_b = refracted_tile_ms_entry(tile, mi, k, 5)
            * refracted_tile_ms_entry(tile, mo, k, 5);
        zik_[j] = zik;
        zok_[j] = zok;
        hinv_[j] = hinv;
        hz_[j] = hz;
        ok_[j] = ok;
        a_r[j] = w1_r * t_r * fr;
        a_g[j] = w1_g * t_g * fg;
        a_b[j] = w1_b * t_b * fb;
        b_r[j] = w2_r * t_r * fr;
        b_g[j] = w2_g * t_g * fg;
        b_b[j] = w2_b * t_b * fb;
    }
}

/* (*x, *y) = (x0, y0) turned about z by φh: row_cell_directions' last step, so a tile's
 * pair at φh = 0 turned gives the pair of its row at φh, rounding included. */
BRDFGEN_INLINE void row_turn_phi_h(real cos_phi_h, real sin_phi_h, real x0, real y0, real *x,
                                   real *y)
{
    *x = cos_phi_h * x0 - sin_phi_h * y0;
    *y = sin_phi_h * x0 + cos_phi_h * y0;
}

/* Interface k's lobes added to the m cells of one row of a tile: directions (xi.., xo..)
 * of the row, the spreads (sai, sbi, sci / sao, sbo, sco) along them as roughness²
 * covariances, (own_a, own_b, own_c) the interface's own h-space covariance, n the
 * medium's IOR, trapped: OPT_TRAPPED set, and the tile's φh-independent part
 * (refracted_row_interface_fixed). */
BRDFGEN_INLINE void refracted_row_interface(
    real n, real own_a, real own_b, real own_c, int trapped, int m, const real *xi,
    const real *yi, const real *xo, const real *yo, const real *sai, const real *sbi,
    const real *sci, const real *sao, const real *sbo, const real *sco, const real *zik_,
    const real *zok_, const real *hinv_, const real *hz_, const int *ok_, const real *a_r,
    const real *a_g, const real *a_b, const real *b_r, const real *b_g, const real *b_b,
    real *f_r, real *f_g, real *f_b)
{
    real inv_n = R(1.0) / n;    /* refract_into_xyz's reciprocal */
    BRDFGEN_TILE_LOOP
    for (int j = 0; j < m; ++j) {
        real hia, hib, hic, hoa, hob, hoc;
        spread_to_h_abc(sai[j], sbi[j], sci[j], &hia, &hib, &hic);
        spread_to_h_abc(sao[j], sbo[j], sco[j], &hoa, &hob, &hoc);
        real ca = own_a + hia + hoa, cb = own_b + hib + hob, cc = own_c + hic + hoc;
        /* refract_into_xyz's x and y; z from the tile */
        real xik = xi[j] * inv_n, yik = yi[j] * inv_n, xok = xo[j] * inv_n;
        real yok = yo[j] * inv_n;
        real zik = zik_[j], zok = zok_[j], hinv = hinv_[j];
        real hx = (xik + xok) * hinv, hy = (yik + yok) * hinv, hz = hz_[j];
        real l1, l2, cs, sn;
        cov_principal_abc(ca, cb, cc, &l1, &l2, &cs, &sn);
        real dg1, dg2;
        refracted_lobe_dg_abc(xik, yik, zik, xok, yok, zok, hx, hy, hz, l1, l2, cs, sn, &dg1,
                              &dg2);
        dg2 = trapped ? dg2 : R(0.0);
        real l_r = a_r[j] * dg1 + b_r[j] * dg2;
        real l_g = a_g[j] * dg1 + b_g[j] * dg2;
        real l_b = a_b[j] * dg1 + b_b[j] * dg2;
        int ok = ok_[j];
        f_r[j] += ok ? l_r : R(0.0);
        f_g[j] += ok ? l_g : R(0.0);
        f_b[j] += ok ? l_b : R(0.0);
    }
}

/* refracted.h refracted_deeper_brdf for the mp cells (a multiple of REFR_ROW_LANES) of
 * one tile of directions (xi0, yi0, zi), (xo0, yo0, zo), turned about z to n_rows azimuths
 * (cos_phi_h[r], sin_phi_h[r]) (n_rows ≤ REFR_ROW_BLOCK; one turn by 0 evaluates the tile
 * as it is: row_turn_phi_h is then exact), written into dr[r], dg[r], db[r]: per interface
 * k ≥ 1 its turn-independent part -- records, weights, Fresnel
 * (refracted_row_interface_fixed) and the crossings' record entries -- once, and per turn
 * the turned directions, the spreads (the crossings j < k one loop over the tile each) and
 * the lobes (refracted_row_interface); with one turn (the pair kernel) the turned
 * directions, their azimuths and each crossing's J Σ J are computed once, for the first
 * interface below the crossing, and kept (the same operations on the same values, so the
 * same results; for three interfaces 4 J Σ J a pair instead of 6, the azimuths once
 * instead of twice); then per turn the cap min(c(wi), c(wo)).  n_if ≥ 2:
 * the stack's interfaces.  Cells with a direction at or below the surface get 0 before
 * the cap (ok = 0).  cap_binds = 0: the host found that the cap is 1 at every direction
 * (brdfgen.refracted.refracted_cap_binds), so it is not evaluated (the same values). */
BRDFGEN_TILE_FUNCTION
inline void refracted_tile_deeper(__global const real *layers, int n_layers,
                                  __global const real *tile, int n_nodes,
                                  __global const real *ms, int options, int cap_binds,
                                  int n_if, int mp,
                                  const real *restrict xi0, const real *restrict yi0,
                                  const real *restrict zi, const real *restrict xo0,
                                  const real *restrict yo0, const real *restrict zo,
                                  int n_rows, const real *restrict cos_phi_h,
                                  const real *restrict sin_phi_h,
                                  real (*restrict dr)[REFR_ROW_TILE],
                                  real (*restrict dg)[REFR_ROW_TILE],
                                  real (*restrict db)[REFR_ROW_TILE])
{
    int trapped = (options & OPT_TRAPPED) != 0;
    /* one row of it */
    real xi[REFR_ROW_TILE], yi[REFR_ROW_TILE], xo[REFR_ROW_TILE], yo[REFR_ROW_TILE];
    real ci[REFR_ROW_TILE], si[REFR_ROW_TILE], co[REFR_ROW_TILE], so[REFR_ROW_TILE];
    real sai[REFR_ROW_TILE], sbi[REFR_ROW_TILE], sci[REFR_ROW_TILE];
    real sao[REFR_ROW_TILE], sbo[REFR_ROW_TILE], sco[REFR_ROW_TILE];
    /* interface k's φh-independent part */
    real zik[REFR_ROW_TILE], zok[REFR_ROW_TILE], hinv[REFR_ROW_TILE], hz[REFR_ROW_TILE];
    int okk[REFR_ROW_TILE];
    real a_r[REFR_ROW_TILE], a_g[REFR_ROW_TILE], a_b[REFR_ROW_TILE];
    real b_r[REFR_ROW_TILE], b_g[REFR_ROW_TILE], b_b[REFR_ROW_TILE];
    real iso_i[REFR_ROW_TILE], iso_o[REFR_ROW_TILE], p_i[REFR_ROW_TILE], p_o[REFR_ROW_TILE];
    /* crossing c's record entries along wi and wo: q_c, κ∥, κ⊥ (the same for every deeper
     * interface k, so gathered once, at k = c + 1; the factor p_k is interface k's) */
    real cr[MAX_INTERFACES - 1][6][REFR_ROW_TILE];
    /* with one turn (n_rows = 1, the pair kernel): crossing c's J Σ J along wi and wo
     * (crossing_spread_term), the same for every deeper interface, so computed once, at
     * k = c + 1, and the turned directions and their azimuths, computed at k = 1 */
    real mc[MAX_INTERFACES - 1][6][REFR_ROW_TILE];
    int keep = n_rows == 1;
    for (int r = 0; r < n_rows; ++r)
        BRDFGEN_TILE_LOOP
        for (int j = 0; j < mp; ++j) {
            dr[r][j] = R(0.0);
            dg[r][j] = R(0.0);
            db[r][j] = R(0.0);
        }
    for (int k = 1; k < n_if; ++k) {
        BRDFGEN_TILE_LOOP
        for (int j = 0; j < mp; ++j) {
            iso_i[j] = refracted_tile_record_entry(tile, n_nodes, zi[j], k, REFR_TILE_ISO);
            iso_o[j] = refracted_tile_record_entry(tile, n_nodes, zo[j], k, REFR_TILE_ISO);
            p_i[j] = refracted_tile_record_entry(tile, n_nodes, zi[j], k, REFR_TILE_P);
            p_o[j] = refracted_tile_record_entry(tile, n_nodes, zo[j], k, REFR_TILE_P);
        }
        /* the crossing above k (slot k − 1): in slot k's record */
        BRDFGEN_TILE_LOOP
        for (int j = 0, c = k - 1; j < mp; ++j) {
            cr[c][0][j] = refracted_tile_record_entry(tile, n_nodes, zi[j], k, REFR_TILE_Q);
            cr[c][1][j] = refracted_tile_record_entry(tile, n_nodes, zi[j], k, REFR_TILE_KPAR);
            cr[c][2][j] = refracted_tile_record_entry(tile, n_nodes, zi[j], k,
                                                      REFR_TILE_KPERP);
            cr[c][3][j] = refracted_tile_record_entry(tile, n_nodes, zo[j], k, REFR_TILE_Q);
            cr[c][4][j] = refracted_tile_record_entry(tile, n_nodes, zo[j], k, REFR_TILE_KPAR);
            cr[c][5][j] = refracted_tile_record_entry(tile, n_nodes, zo[j], k,
                                                      REFR_TILE_KPERP);
        }
        __global const real *l = layers + interface_row(layers, n_layers, k) * LAYER_STRIDE;
        real nk = medium_ior_above(layers, n_layers, k);
        /* roughness_to_variance as roughness2_to_variance_v of α²: the same h(α) without
         * libm's scalar exp and log calls (once per tile, but called out of line) */
        real own_ax = l[LAYER_ALPHA_X], own_ay = l[LAYER_ALPHA_Y];
        real3 own = cov_rotated_diag(roughness2_to_variance_v(own_ax * own_ax),
                                     roughness2_to_variance_v(own_ay * own_ay),
                                     l[LAYER_COS_PHI], l[LAYER_SIN_PHI]);
        real inv = R(1.0) / nk;
        real3 eta = layer_eta(l) * inv, kk = layer_k(l) * inv;
        int fc = fresnel_case(eta, kk);
        /* the case as a constant in each call: the loop over cells keeps no branch */
        if (fc == FRESNEL_CASE_CONDUCTOR)
            refracted_row_interface_fixed(tile, n_nodes, k, nk, eta.x, eta.y, eta.z,
                                          kk.x, kk.y, kk.z, FRESNEL_CASE_CONDUCTOR, mp,
                                          xi0, yi0, zi, xo0, yo0, zo, zik, zok, hinv, hz,
                                          okk, a_r, a_g, a_b, b_r, b_g, b_b);
        else if (fc == FRESNEL_CASE_DIELECTRIC)
            refracted_row_interface_fixed(tile, n_nodes, k, nk, eta.x, eta.y, eta.z,
                                          kk.x, kk.y, kk.z, FRESNEL_CASE_DIELECTRIC, mp,
                                          xi0, yi0, zi, xo0, yo0, zo, zik, zok, hinv, hz,
                                          okk, a_r, a_g, a_b, b_r, b_g, b_b);
        else
            refracted_row_interface_fixed(tile, n_nodes, k, nk, eta.x, eta.y, eta.z,
                                          kk.x, kk.y, kk.z, FRESNEL_CASE_DIELECTRIC_RGB,
                                          mp, xi0, yi0, zi, xo0, yo0, zo, zik, zok, hinv,
                                          hz, okk, a_r, a_g, a_b, b_r, b_g, b_b);
        for (int r = 0; r < n_rows; ++r) {
            real cph = cos_phi_h[r], sph = sin_phi_h[r];
            if (!keep || k == 1) {
                BRDFGEN_TILE_LOOP
                for (int j = 0; j < mp; ++j) {
                    row_turn_phi_h(cph, sph, xi0[j], yi0[j], &xi[j], &yi[j]);
                    row_turn_phi_h(cph, sph, xo0[j], yo0[j], &xo[j], &yo[j]);
                    direction_azimuth_cs(xi[j], yi[j], &ci[j], &si[j]);
                    direction_azimuth_cs(xo[j], yo[j], &co[j], &so[j]);
                }
            }
            BRDFGEN_TILE_LOOP
            for (int j = 0; j < mp; ++j) {
                sai[j] = sci[j] = iso_i[j];
                sao[j] = sco[j] = iso_o[j];
                sbi[j] = sbo[j] = R(0.0);
            }
            for (int c = 0; c < k; ++c) {
                if (keep && c < k - 1) {
                    /* kept from interface c + 1's pass */
                    BRDFGEN_TILE_LOOP
                    for (int j = 0; j < mp; ++j) {
                        spread_add_term(p_i[j] * cr[c][0][j], mc[c][0][j], mc[c][1][j],
                                        mc[c][2][j], &sai[j], &sbi[j], &sci[j]);
                        spread_add_term(p_o[j] * cr[c][3][j], mc[c][3][j], mc[c][4][j],
                                        mc[c][5][j], &sao[j], &sbo[j], &sco[j]);
                    }
                    continue;
                }
                __global const real *lc = layers + interface_row(layers, n_layers, c)
                    * LAYER_STRIDE;
                real ax = lc[LAYER_ALPHA_X], ay = lc[LAYER_ALPHA_Y];
                real3 s = cov_rotated_diag(ax * ax, ay * ay, lc[LAYER_COS_PHI],
                                           lc[LAYER_SIN_PHI]);
                real s_a = s.x, s_b = s.y, s_c = s.z;
                BRDFGEN_TILE_LOOP
                for (int j = 0; j < mp; ++j) {
                    real mi11, mi12, mi22, mo11, mo12, mo22;
                    crossing_spread_term(cr[c][1][j], cr[c][2][j], ci[j], si[j], s_a, s_b, s_c,
                                         &mi11, &mi12, &mi22);
                    crossing_spread_term(cr[c][4][j], cr[c][5][j], co[j], so[j], s_a, s_b, s_c,
                                         &mo11, &mo12, &mo22);
                    spread_add_term(p_i[j] * cr[c][0][j], mi11, mi12, mi22, &sai[j], &sbi[j],
                                    &sci[j]);
                    spread_add_term(p_o[j] * cr[c][3][j], mo11, mo12, mo22, &sao[j], &sbo[j],
                                    &sco[j]);
                    mc[c][0][j] = mi11;
                    mc[c][1][j] = mi12;
                    mc[c][2][j] = mi22;
                    mc[c][3][j] = mo11;
                    mc[c][4][j] = mo12;
                    mc[c][5][j] = mo22;
                }
            }
            refracted_row_interface(nk, own.x, own.y, own.z, trapped, mp, xi, yi, xo, yo,
                                    sai, sbi, sci, sao, sbo, sco, zik, zok, hinv, hz, okk,
                                    a_r, a_g, a_b, b_r, b_g, b_b, dr[r], dg[r], db[r]);
        }
    }
    if (!cap_binds) return;
    for (int r = 0; r < n_rows; ++r) {
        real cph = cos_phi_h[r], sph = sin_phi_h[r];
        BRDFGEN_TILE_LOOP
        for (int j = 0; j < mp; ++j) {
            real x, y, xq, yq;
            row_turn_phi_h(cph, sph, xi0[j], yi0[j], &x, &y);
            row_turn_phi_h(cph, sph, xo0[j], yo0[j], &xq, &yq);
            real ci_r, ci_g, ci_b, co_r, co_g, co_b;
            refracted_cap_rgb(ms, x, y, zi[j], &ci_r, &ci_g, &ci_b);
            refracted_cap_rgb(ms, xq, yq, zo[j], &co_r, &co_g, &co_b);
            dr[r][j] *= tile_min(ci_r, co_r);
            dg[r][j] *= tile_min(ci_g, co_g);
            db[r][j] *= tile_min(ci_b, co_b);
        }
    }
}

/* refracted.h refracted_deeper_brdf over n_rows rows of the same (θh, θd) at φh samples
 * (cos_phi_h[r], sin_phi_h[r]), added to their n cells; row r's cells at
 * f_x + r·row_stride.  For every tile of REFR_ROW_TILE cells with both directions above
 * the surface: their directions at φh = 0, then refracted_tile_deeper with the rows' φh as
 * its turns.  Row angles and cos_pd / sin_pd as table_rows.h row_add_lobe; n_rows ≤
 * REFR_ROW_BLOCK. */
BRDFGEN_TILE_FUNCTION
inline void refracted_rows_add_deeper(__global const real *layers, int n_layers,
                                      __global const real *tile, int n_nodes,
                                      __global const real *ms, int options,
                                      real cos_theta_h, real sin_theta_h,
                                      __global const real *restrict cos_phi_h,
                                      __global const real *restrict sin_phi_h, int n_rows,
                                      real cos_theta_d, real sin_theta_d,
                                      __global const real *restrict cos_pd,
                                      __global const real *restrict sin_pd, uint n,
                                      uint row_stride, __global real *restrict f_r,
                                      __global real *restrict f_g,
                                      __global real *restrict f_b)
{
    int n_if = 0;
    for (int l = 0; l < n_layers; ++l)
        n_if += (int)layers[l * LAYER_STRIDE + LAYER_KIND] != LAYER_KIND_MEDIUM;
    if (n_if < 2) return;
    /* the tile at φh = 0 */
    real xi0[REFR_ROW_TILE], yi0[REFR_ROW_TILE], zi[REFR_ROW_TILE];
    real xo0[REFR_ROW_TILE], yo0[REFR_ROW_TILE], zo[REFR_ROW_TILE];
    /* the block's azimuths */
    real cph[REFR_ROW_BLOCK], sph[REFR_ROW_BLOCK];
    for (int r = 0; r < n_rows; ++r) {
        cph[r] = cos_phi_h[r];
        sph[r] = sin_phi_h[r];
    }
    /* the rows' deeper lobes */
    real dr[REFR_ROW_BLOCK][REFR_ROW_TILE], dg[REFR_ROW_BLOCK][REFR_ROW_TILE];
    real db[REFR_ROW_BLOCK][REFR_ROW_TILE];
    uint cell[REFR_ROW_TILE];   /* the row cells of the tile */
    uint next = 0;
    for (;;) {
        /* The tile: the next REFR_ROW_TILE cells with both directions above the surface
         * (cos θ > 0 is the same for every φh).  The others get no deeper lobe (ok = 0 in
         * refracted_row_interface: 0 added, then capped), so they are left out: 38 % of
         * the cells of a uniform (θh, θd, φd) grid. */
        int m = 0;
        for (; next < n && m < REFR_ROW_TILE; ++next) {
            row_cell_directions(cos_theta_h, sin_theta_h, R(1.0), R(0.0), cos_theta_d,
                                sin_theta_d, cos_pd[next], sin_pd[next], &xi0[m], &yi0[m],
                                &zi[m], &xo0[m], &yo0[m], &zo[m]);
            cell[m] = next;
            m += (zi[m] > R(0.0)) & (zo[m] > R(0.0));
        }
        if (m == 0) break;
        int mp = (m + REFR_ROW_LANES - 1) / REFR_ROW_LANES * REFR_ROW_LANES;
        for (int j = m; j < mp; ++j) {
            xi0[j] = xi0[m - 1];
            yi0[j] = yi0[m - 1];
            zi[j] = zi[m - 1];
            xo0[j] = xo0[m - 1];
            yo0[j] = yo0[m - 1];
            zo[j] = zo[m - 1];
        }
        refracted_tile_deeper(layers, n_layers, tile, n_nodes, ms, options, 1, n_if, mp, xi0,
                              yi0, zi, xo0, yo0, zo, n_rows, cph, sph, dr, dg, db);
        for (int r = 0; r < n_rows; ++r) {
            __global real *pr = f_r + (size_t)r * row_stride;
            __global real *pg = f_g + (size_t)r * row_stride;
            __global real *pb = f_b + (size_t)r * row_stride;
            for (int j = 0; j < m; ++j) {
                pr[cell[j]] += dr[r][j];
                pg[cell[j]] += dg[r][j];
                pb[cell[j]] += db[r][j];
            }
        }
    }
}

#endif
