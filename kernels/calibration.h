/* calibration.h -- the calibrated model's correction of the analytic model
 * (docs/calibrated.md).
 *
 * The calibrated model is the analytic model plus a tabulated residual that the Monte Carlo
 * reference measured for the same material:
 *     f_c = max(f_top + s(wi) s(wo) (max(f + R, 0) − f_top), 0)
 * with f the analytic value, f_top the top interface's exact microfacet lobe (which the
 * walks reproduce exactly and the analytic model has as its lobe 0), and
 *  - R the residual of f, tabulated at incident-direction nodes (θi; and φi over [0, π) for
 *    anisotropic stacks, the half turn giving the rest: docs/design.md §3) over bins of the
 *    pair's half vector h -- θh on a sqrt-like warp, so bins crowd where the lobes peak,
 *    and φh either absolute (anisotropic stacks: the layers' axes are fixed in the surface
 *    frame) or measured from the incident azimuth (isotropic stacks).  A lobe of a layered
 *    stack sits at h = n whatever the incident direction, so in these coordinates the
 *    residual changes slowly from node to node and interpolates well.  Within a node the
 *    bins are interpolated by normalized convolution (Knutsson & Westin 1993): each bin's
 *    residual weighs with its certainty c = ∫_bin cos θo dωo, so bins that the horizon
 *    cuts (at oblique light many are only partly reachable) or that lie at grazing exits,
 *    whose residuals are the noisiest, give way to their well-measured neighbours;
 *  - the two one-sided residuals R(wi → wo) (walks from wi) and R(wo → wi) combined with
 *    weights cos θo and cos θi: the combination is symmetric in (wi, wo), so reciprocity of
 *    the analytic model carries over, and each side is weighted by the inverse of its
 *    noise (a bin's residual is a flux divided by ∫ cos θ_exit dω, so its variance grows
 *    as 1/cos θ_exit);
 *  - the clamp at 0 where the residual is more negative than the model;
 *  - s (RGB) the energy match of everything below the top lobe: the walks measure each
 *    node's directional albedo far more precisely than any bin, so s is fitted
 *    (brdfgen/calibrated/energy.py) to make ∫ f_c cos θo dωo equal the measured albedo,
 *    interpolated between nodes, and stay below 1 everywhere; the exact top lobe is left
 *    as it is, and s(wi) s(wo) is symmetric in (wi, wo) too.
 * No trigonometric calls (PoCL's cost 250-450 ns each): polar angles enter through their
 * cosines and square roots, azimuths through calibration_azimuth's polynomial.
 *
 * Packed table `calib` (real; brdfgen/calibrated/table.py writes it): CALIB_HEADER header
 * entries, then the Ni incident-node cosines (descending: θ ascending), the bins
 * [Ni][Nj][Nh][Np][4] = (c·R_r, c·R_g, c·R_b, c) -- residuals in 1/sr times their
 * certainties (sr) -- and the energy scales [Ns][Nsp][3].
 * Twin: brdfgen/reference/calibration.py (same names, same argument order).
 */
#ifndef BRDFGEN_CALIBRATION_H
#define BRDFGEN_CALIBRATION_H
#include "brdfgen_real.h"

#define CALIB_N_THETA 0       /* Ni: incident θ nodes */
#define CALIB_N_PHI 1         /* Nj: incident φ nodes over [0, π) (1 = isotropic stack) */
#define CALIB_N_THETA_H 2     /* Nh: half-vector polar bins */
#define CALIB_N_PHI_H 3       /* Np: half-vector azimuth bins over [0, 2π) */
#define CALIB_RELATIVE 4      /* azimuth mode: CALIB_AZ_ABSOLUTE, _RELATIVE or _TURNED */
#define CALIB_N_SCALE_THETA 5 /* Ns: energy-scale nodes in x = sqrt(cos θ) (0: no scale) */
#define CALIB_N_SCALE_PHI 6   /* Nsp: energy-scale nodes over φ ∈ [0, π) */
#define CALIB_HEADER 8
/* Azimuth modes of the half-vector bins (header slot CALIB_RELATIVE).  ABSOLUTE: φh from
 * x, incident φ nodes (anisotropic stacks, calibration format 1).  RELATIVE: φh from the
 * incident azimuth and no φ nodes (isotropic stacks).  TURNED: φh from the incident
 * azimuth and φ nodes over the half turn (anisotropic stacks): between two φ nodes the
 * two tables are mixed in the frame of the incident direction, so a deeper lobe that turns
 * with the light is not smeared over the angle between the nodes (docs/calibrated.md
 * "Model"); the normal-incidence node, which has no azimuth, keeps absolute bins. */
#define CALIB_AZ_ABSOLUTE 0
#define CALIB_AZ_RELATIVE 1
#define CALIB_AZ_TURNED 2
/* The Philox tag of the calibration walks: their random numbers never coincide with the
 * reference estimators' (mc_rng.h MC_TAG_EVAL 0, MC_TAG_FORWARD 1) for any seed. */
#define CALIB_MC_TAG 2u

#define CALIB_TWO_PI R(6.28318530717958647692)
#define CALIB_HALF_PI R(1.57079632679489661923)

/* atan(t) for t ∈ [0, 1]: odd minimax polynomial, |error| ≤ 1.7e-6 rad. */
inline real calibration_atan01(real t)
{
    real t2 = t * t;
    return t * (R(0.99997722) + t2 * (R(-0.33262283) + t2 * (R(0.19354034) + t2 *
           (R(-0.11642635) + t2 * (R(0.05264719) + t2 * R(-0.01171907))))));
}

/* Azimuth of (x, y) in [0, 2π) (0 for the origin), within 1.7e-6 rad of atan2. */
inline real calibration_azimuth(real x, real y)
{
    real ax = fabs(x), ay = fabs(y);
    real hi = fmax(ax, ay), lo = fmin(ax, ay);
    if (!(hi > R(0.0))) return R(0.0);
    real a = calibration_atan01(lo / hi);
    if (ay > ax) a = CALIB_HALF_PI - a;
    if (x < R(0.0)) a = BRDFGEN_PI - a;
    if (y < R(0.0)) a = CALIB_TWO_PI - a;
    return a >= CALIB_TWO_PI ? R(0.0) : a;
}

/* Polar coordinate of the half vector's bins: u = (1 − cos θh)^(1/4) ∈ [0, 1], which
 * grows like sqrt(θh) near the pole (MERL's warp of θh) and reaches 1 at the horizon.
 * 1 − cos θh is taken as sin²θh / (1 + cos θh), which keeps its precision near the pole
 * (the plain difference is 0 in float32 below θh ≈ 3e-4). */
inline real calibration_half_u(real3 h)
{
    real d = (h.x * h.x + h.y * h.y) / (R(1.0) + fmax(h.z, R(0.0)));
    return vsqrt(vsqrt(fmin(d, R(1.0))));
}

/* Table coordinates of a pair (wi incident) in azimuth mode `relative` (CALIB_AZ_*):
 * *phi_i ∈ [0, π] the incident azimuth after the half-turn fold (absolute and turned
 * modes; 0 in relative mode), *u the half vector's polar coordinate, *phi_h its azimuth
 * in [0, 2π) -- from x (absolute), or from the incident azimuth (relative, turned).  The half turn (x, y) → (−x, −y) maps an anisotropic stack onto itself, so
 * an incident azimuth in [π, 2π) is turned by π together with h. */
inline void calibration_coords(real3 wi, real3 wo, int relative, real *phi_i, real *u,
                               real *phi_h)
{
    real sg = (wi.y < R(0.0) || (wi.y == R(0.0) && wi.x < R(0.0))) ? R(-1.0) : R(1.0);
    real3 h = wi + wo;
    real len2 = dot(h, h);
    h = len2 > R(0.0) ? h * rsqrt(len2) : (real3)(R(1.0), R(0.0), R(0.0));
    *u = calibration_half_u(h);
    if (relative) {
        real r2 = wi.x * wi.x + wi.y * wi.y;
        real c = R(1.0), s = R(0.0);
        if (r2 > R(0.0)) {
            real inv = rsqrt(r2);
            c = wi.x * inv;
            s = wi.y * inv;
        }
        *phi_i = relative == CALIB_AZ_TURNED ? calibration_azimuth(sg * wi.x, sg * wi.y)
                                             : R(0.0);
        *phi_h = calibration_azimuth(c * h.x + s * h.y, c * h.y - s * h.x);
    } else {
        *phi_i = calibration_azimuth(sg * wi.x, sg * wi.y);
        *phi_h = calibration_azimuth(sg * h.x, sg * h.y);
    }
}

/* The (θh, φh) bin of an exit direction wo of a walk from wi, θ-major: it · n_phi_h + ip. */
inline int calibration_bin(real3 wi, real3 wo, int n_theta_h, int n_phi_h, int relative)
{
    real phi_i, u, phi_h;
    calibration_coords(wi, wo, relative, &phi_i, &u, &phi_h);
    int it = min((int)(u * (real)n_theta_h), n_theta_h - 1);
    int ip = min((int)(phi_h * ((real)n_phi_h / CALIB_TWO_PI)), n_phi_h - 1);
    return it * n_phi_h + ip;
}

/* Linear interpolation position of x among n cell centres of [0, 1]: lower index *i0, the
 * next *i1 and the weight *t of *i1; clamped (constant) beyond the first and last centre. */
inline void calibration_cell(real x, int n, int *i0, int *i1, real *t)
{
    real p = x * (real)n - R(0.5);
    if (!(p > R(0.0))) { *i0 = 0; *i1 = 0; *t = R(0.0); return; }
    if (p >= (real)(n - 1)) { *i0 = n - 1; *i1 = n - 1; *t = R(0.0); return; }
    int k = (int)p;
    *i0 = k;
    *i1 = k + 1;
    *t = p - (real)k;
}

/* The same around a circle of n cells (period 1): always two neighbours. */
inline void calibration_cell_periodic(real x, int n, int *i0, int *i1, real *t)
{
    real p = x * (real)n - R(0.5);
    real f = floor(p);
    int k = (int)f;
    *t = p - f;
    k = k % n;
    if (k < 0) k += n;
    *i0 = k;
    *i1 = (k + 1) % n;
}

/* Incident-node position of cos θi among the node cosines mu[0..n) (descending):
 * interpolation linear in cos θ, clamped beyond the first and last node. */
inline void calibration_node(__global const real *mu, int n, real cos_theta, int *j0, int *j1,
                             real *t)
{
    if (n < 2 || !(cos_theta < mu[0])) { *j0 = 0; *j1 = 0; *t = R(0.0); return; }
    if (!(cos_theta > mu[n - 1])) { *j0 = n - 1; *j1 = n - 1; *t = R(0.0); return; }
    int j = 0;
    while (j < n - 2 && !(cos_theta > mu[j + 1])) ++j;
    *j0 = j;
    *j1 = j + 1;
    *t = (mu[j] - cos_theta) / (mu[j] - mu[j + 1]);
}

/* Residual (RGB, 1/sr) of one incident node (j, k) at bin position (a0, a1, ta) ×
 * (b0, b1, tb): the bilinear weights times the bins' certainties, normalized (0 where the
 * four bins are all unreachable). */
inline real3 calibration_node_value(__global const real *res, int j, int k, int nj, int nh,
                                    int np, int a0, int a1, real ta, int b0, int b1, real tb)
{
    __global const real *p = res + (size_t)((j * nj + k) * nh) * np * 4;
    __global const real *q00 = p + (a0 * np + b0) * 4, *q01 = p + (a0 * np + b1) * 4;
    __global const real *q10 = p + (a1 * np + b0) * 4, *q11 = p + (a1 * np + b1) * 4;
    real w00 = (R(1.0) - ta) * (R(1.0) - tb), w01 = (R(1.0) - ta) * tb;
    real w10 = ta * (R(1.0) - tb), w11 = ta * tb;
    real c = w00 * q00[3] + w01 * q01[3] + w10 * q10[3] + w11 * q11[3];
    if (!(c > R(0.0))) return (real3)(R(0.0), R(0.0), R(0.0));
    real3 v = w00 * (real3)(q00[0], q00[1], q00[2]) + w01 * (real3)(q01[0], q01[1], q01[2]) +
              w10 * (real3)(q10[0], q10[1], q10[2]) + w11 * (real3)(q11[0], q11[1], q11[2]);
    return v / c;
}

/* The one-sided residual R(wi → wo) (1/sr, RGB) that walks from wi measured: bilinear in
 * the half-vector bins, linear in cos θi between θ nodes and (anisotropic) linear in φi
 * between φ nodes, periodic over the half turn. */
inline real3 calibration_lookup(__global const real *calib, real3 wi, real3 wo)
{
    int ni = (int)calib[CALIB_N_THETA], nj = (int)calib[CALIB_N_PHI];
    int nh = (int)calib[CALIB_N_THETA_H], np = (int)calib[CALIB_N_PHI_H];
    int relative = (int)calib[CALIB_RELATIVE];
    __global const real *mu = calib + CALIB_HEADER;
    __global const real *res = mu + ni;
    real phi_i, u, phi_h;
    calibration_coords(wi, wo, relative, &phi_i, &u, &phi_h);
    int a0, a1, b0, b1, j0, j1, k0 = 0, k1 = 0;
    real ta, tb, tj, tk = R(0.0);
    calibration_cell(u, nh, &a0, &a1, &ta);
    calibration_cell_periodic(phi_h * (R(1.0) / CALIB_TWO_PI), np, &b0, &b1, &tb);
    calibration_node(mu, ni, wi.z, &j0, &j1, &tj);
    if (nj > 1) {
        /* nodes at φ_k = k π / nj: cell "centres" of a circle of period π, shifted by half
         * a cell so that node k sits at position k */
        calibration_cell_periodic(phi_i * BRDFGEN_INV_PI + R(0.5) / (real)nj, nj, &k0, &k1,
                                  &tk);
    }
    /* turned mode: normal incidence has no azimuth to turn with; its node was walked once
     * (at z, binned from x), so the rows of that node are looked up with the half vector's
     * azimuth from x, not folded by the half turn (its table is the one walk's, for every
     * incident azimuth) */
    int n0 = b0, n1 = b1;
    real tn = tb;
    if (relative == CALIB_AZ_TURNED && j0 == 0 && mu[0] >= R(1.0)) {
        real pha = calibration_azimuth(wi.x + wo.x, wi.y + wo.y);
        calibration_cell_periodic(pha * (R(1.0) / CALIB_TWO_PI), np, &n0, &n1, &tn);
    }
    real3 r00 = calibration_node_value(res, j0, k0, nj, nh, np, a0, a1, ta, n0, n1, tn);
    real3 r01 = calibration_node_value(res, j0, k1, nj, nh, np, a0, a1, ta, n0, n1, tn);
    real3 r10 = calibration_node_value(res, j1, k0, nj, nh, np, a0, a1, ta, b0, b1, tb);
    real3 r11 = calibration_node_value(res, j1, k1, nj, nh, np, a0, a1, ta, b0, b1, tb);
    return (R(1.0) - tj) * ((R(1.0) - tk) * r00 + tk * r01) +
           tj * ((R(1.0) - tk) * r10 + tk * r11);
}

/* The reciprocal residual: [cos θo R(wi → wo) + cos θi R(wo → wi)] / (cos θi + cos θo),
 * symmetric in (wi, wo); 0 unless both directions are above the horizon. */
inline real3 calibration_residual(__global const real *calib, real3 wi, real3 wo)
{
    if (!(wi.z > R(0.0)) || !(wo.z > R(0.0))) return (real3)(R(0.0), R(0.0), R(0.0));
    real3 a = calibration_lookup(calib, wi, wo);
    real3 b = calibration_lookup(calib, wo, wi);
    return (wo.z * a + wi.z * b) / (wi.z + wo.z);
}

/* Energy scale s(w) (RGB, > 0): bilinear over nodes uniform in x = sqrt(cos θ) ∈ [0, 1]
 * (end points included: they crowd toward the horizon, where albedos change fastest) and,
 * for anisotropic stacks, φ ∈ [0, π) (half-turn folded); 1 without a scale table. */
inline real3 calibration_energy_scale(__global const real *calib, real3 w)
{
    int ns = (int)calib[CALIB_N_SCALE_THETA], nsp = (int)calib[CALIB_N_SCALE_PHI];
    if (ns < 2) return (real3)(R(1.0), R(1.0), R(1.0));
    int ni = (int)calib[CALIB_N_THETA], nj = (int)calib[CALIB_N_PHI];
    int nh = (int)calib[CALIB_N_THETA_H], np = (int)calib[CALIB_N_PHI_H];
    __global const real *scale = calib + CALIB_HEADER + ni + (size_t)ni * nj * nh * np * 4;
    real p = vsqrt(fmax(w.z, R(0.0))) * (real)(ns - 1);
    int i0 = min((int)p, ns - 2);
    real ti = fmin(p - (real)i0, R(1.0));
    int k0 = 0, k1 = 0;
    real tk = R(0.0);
    if (nsp > 1) {
        real sg = (w.y < R(0.0) || (w.y == R(0.0) && w.x < R(0.0))) ? R(-1.0) : R(1.0);
        real phi = calibration_azimuth(sg * w.x, sg * w.y);
        calibration_cell_periodic(phi * BRDFGEN_INV_PI + R(0.5) / (real)nsp, nsp, &k0, &k1,
                                  &tk);
    }
    __global const real *a = scale + (i0 * nsp + k0) * 3, *b = scale + (i0 * nsp + k1) * 3;
    __global const real *c = scale + ((i0 + 1) * nsp + k0) * 3;
    __global const real *d = scale + ((i0 + 1) * nsp + k1) * 3;
    real w00 = (R(1.0) - ti) * (R(1.0) - tk), w01 = (R(1.0) - ti) * tk;
    real w10 = ti * (R(1.0) - tk), w11 = ti * tk;
    return w00 * (real3)(a[0], a[1], a[2]) + w01 * (real3)(b[0], b[1], b[2]) +
           w10 * (real3)(c[0], c[1], c[2]) + w11 * (real3)(d[0], d[1], d[2]);
}

/* The calibrated BRDF from the analytic value f and the top interface's exact lobe f_top
 * at (wi, wo): max(f_top + s(wi) s(wo) (max(f + R, 0) − f_top), 0); f itself (0) where a
 * direction is at or below the horizon. */
inline real3 calibrated_brdf(__global const real *calib, real3 f, real3 f_top, real3 wi,
                             real3 wo)
{
    if (!(wi.z > R(0.0)) || !(wo.z > R(0.0))) return f;
    real3 zero = (real3)(R(0.0), R(0.0), R(0.0));
    real3 g = fmax(f + calibration_residual(calib, wi, wo), zero);
    real3 s = calibration_energy_scale(calib, wi) * calibration_energy_scale(calib, wo);
    return fmax(f_top + s * (g - f_top), zero);
}

#endif
