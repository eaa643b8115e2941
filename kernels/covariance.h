/* covariance.h -- symmetric 2x2 covariances of lobes in the projected disc (Yamaguchi,
 * Tokuyoshi, Yatagawa & Morishima 2019, §3; docs/model.md §2).
 *
 * A covariance [[a, b], [b, c]] is a real3 (a, b, c).  h(α) is Belcour 2018's linearised
 * variance, in which successive rough events add.  Twin: brdfgen/reference/covariance.py.
 * The powers α^1.1, x^(1/1.1), x^0.8 are written as exp(p log x): PoCL's pow is 5x slower
 * (docs/platform.md §1).
 */
#ifndef BRDFGEN_COVARIANCE_H
#define BRDFGEN_COVARIANCE_H
#include "brdfgen_real.h"

#define H_ALPHA_MAX R(0.9999)

/* h(α) = α^1.1 / (1 − α^1.1), α clamped to [0, 0.9999]. */
inline real roughness_to_variance(real alpha)
{
    real a = fmin(fmax(alpha, R(0.0)), H_ALPHA_MAX);
    real a11 = a > R(0.0) ? exp(R(1.1) * log(a)) : R(0.0);
    return a11 / (R(1.0) - a11);
}

/* h⁻¹(v) = (v / (1 + v))^(1/1.1), v clamped to ≥ 0. */
inline real variance_to_roughness(real v)
{
    v = fmax(v, R(0.0));
    real x = v / (R(1.0) + v);
    return x > R(0.0) ? exp(log(x) / R(1.1)) : R(0.0);
}

/* R(φ) diag(d1, d2) R(φ)ᵀ. */
inline real3 cov_rotated_diag(real d1, real d2, real cos_phi, real sin_phi)
{
    real c2 = cos_phi * cos_phi, s2 = sin_phi * sin_phi, cs = cos_phi * sin_phi;
    return (real3)(c2 * d1 + s2 * d2, cs * (d1 - d2), s2 * d1 + c2 * d2);
}

/* Eigen-decomposition: *lmax ≥ *lmin ≥ 0 and (cos ψ, sin ψ) of the λmax eigenvector.
 * λmax = m + sqrt(((a − c)/2)² + b²): the discriminant m² − det written without the
 * cancellation that loses half the digits near isotropy; λmin = det/λmax avoids the
 * cancellation of m − sqrt(…) for elongated lobes; the eigenvector comes from the better conditioned of
 * (b, λmax − a) and (λmax − c, b); Σ ∝ I (isotropic) gives ψ = 0 rather than 0/0. */
inline void cov_principal(real3 cov, real *lmax, real *lmin, real *cos_psi, real *sin_psi)
{
    real a = cov.x, b = cov.y, c = cov.z;
    real m = R(0.5) * (a + c);
    real det = fmax(a * c - b * b, R(0.0));
    real l1 = m + hypot(R(0.5) * (a - c), b);
    real l2 = l1 > R(0.0) ? fmin(det / l1, m) : R(0.0);
    real vx = a < c ? b : l1 - c;
    real vy = a < c ? l1 - a : b;
    real n2 = vx * vx + vy * vy;
    *lmax = l1;
    *lmin = fmax(l2, R(0.0));
    if (n2 > R(0.0)) {
        real inv = rsqrt(n2);
        *cos_psi = vx * inv;
        *sin_psi = vy * inv;
    } else {
        *cos_psi = R(1.0);
        *sin_psi = R(0.0);
    }
}

/* σ_HG(g) = ((1 − g)/g)^0.8 / (1 + g), g clamped to [1e-4, 1] (Photon's g_to_variance). */
inline real hg_variance(real g)
{
    g = fmin(fmax(g, R(1e-4)), R(1.0));
    real x = (R(1.0) - g) / g;
    real p = x > R(0.0) ? exp(R(0.8) * log(x)) : R(0.0);
    return p / (R(1.0) + g);
}

#endif
