"""Twin of ``kernels/fresnel.h``: exact unpolarised Fresnel reflectance."""

from __future__ import annotations

import numpy as np

__all__ = ["fresnel_dielectric", "fresnel_conductor"]


def fresnel_dielectric(cos_theta_i, eta):
    """Unpolarised dielectric reflectance for relative IOR eta = η_t/η_i, in [0, 1].

    ``cos_theta_i < 0`` means light arrives from the far side (eta is inverted).  Returns 1
    under total internal reflection.  Factored amplitudes with g = sqrt(η² − 1 + c²):
    r_s = (1 − η²)/(c + g)², r_p = (η² − 1)(c²(η² + 1) − 1)/(η² c + g)² (precise as η → 1).
    """
    cos_theta_i, eta = np.broadcast_arrays(np.asarray(cos_theta_i, np.float64),
                                           np.asarray(eta, np.float64))
    flip = cos_theta_i < 0.0
    eta = np.where(flip, 1.0 / eta, eta)
    c = np.minimum(np.abs(cos_theta_i), 1.0)
    eta2_m1 = (eta - 1.0) * (eta + 1.0)
    g2 = eta2_m1 + c * c
    tir = ~(g2 > 0.0)
    g = np.sqrt(np.where(tir, 1.0, g2))
    eta2 = eta * eta
    with np.errstate(invalid="ignore", divide="ignore"):
        r_s = -eta2_m1 / (c + g) ** 2
        den_p = (eta2 * c + g) ** 2
        r_p = np.where(den_p > 0.0, eta2_m1 * (c * c * (eta2 + 1.0) - 1.0) / den_p, 1.0)
        r = np.clip(0.5 * (r_s * r_s + r_p * r_p), 0.0, 1.0)
    return np.where(tir, 1.0, r)


def fresnel_conductor(cos_theta_i, eta, k):
    """Unpolarised reflectance for the complex relative IOR eta + i k, in [0, 1].

    With a + i b = sqrt(η̃² − sin²θ): Rs = ((a − c)² + b²)/((a + c)² + b²),
    Rp = Rs ((a c − s²)² + b² c²)/((a c + s²)² + b² c²), c = cos θ, s² = sin²θ (written as
    sums of squares so nothing cancels).  cos_theta_i clamped to [0, 1]; equals
    :func:`fresnel_dielectric` for k = 0.
    """
    c = np.clip(np.asarray(cos_theta_i, np.float64), 0.0, 1.0)
    eta = np.asarray(eta, np.float64)
    k = np.asarray(k, np.float64)
    c, eta, k = np.broadcast_arrays(c, eta, k)
    c2 = c * c
    s2 = 1.0 - c2
    t0 = eta * eta - k * k - s2
    a2_plus_b2 = np.hypot(t0, 2.0 * eta * k)
    pos = t0 >= 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        a_pos = np.sqrt(0.5 * (a2_plus_b2 + t0))
        b_pos = np.where(a_pos > 0.0, eta * k / a_pos, 0.0)
        b_neg = np.sqrt(0.5 * (a2_plus_b2 - t0))
        a_neg = eta * k / b_neg
        a = np.where(pos, a_pos, a_neg)
        b = np.where(pos, b_pos, b_neg)
        b2 = b * b
        rs_num, rs_den = (a - c) ** 2 + b2, (a + c) ** 2 + b2
        rp_num, rp_den = (a * c - s2) ** 2 + b2 * c2, (a * c + s2) ** 2 + b2 * c2
        r_s = np.where(rs_den > 0.0, rs_num / rs_den, 1.0)
        r_p = np.where(rp_den > 0.0, r_s * rp_num / rp_den, 1.0)
    return np.clip(0.5 * (r_s + r_p), 0.0, 1.0)
