"""Twin of ``kernels/lut_quadrature.h``: the deterministic h-space product Gauss rule that
integrates every LUT (docs/luts.md §2).

Every LUT integrand is an integral over microfacet normals h of the isotropic GGX lobe for
the incident direction wi = (sqrt(1 − μ²), 0, μ).  The rule:

* the measure D(h) cos θh dωh is flattened by ψ = atan(tan θh / α) (its CDF is sin²ψ, so a
  Gauss rule in ψ puts its nodes where D has its mass, for every α);
* angles enter through their half-angle tangents, t = tan(ψ/2) ∈ [0, 1] and
  u = tan(φh/2) ∈ [0, 1] per quarter turn, so nodes need no trigonometry (docs/platform.md §1);
* φh ∈ [0, π] (the integrands are even in φh) is split at φh = π/2 and at every azimuth
  where a kink line starts or ends; along each φh the radius is split at every kink: the
  horizon of the reflected direction, TIR at the critical angle, the horizon of the
  refracted direction.  Between breakpoints the integrands are smooth, so Gauss–Legendre
  converges fast instead of at the O(N^-1/2..-1) of sampling a discontinuous integrand.

Breakpoints are closed forms in T = tan θh along the ray of azimuth φh (a = sinθi cos φh):
c = wi·h = (aT + μ)/sqrt(1 + T²),  wr.z = (−μT² + 2aT + μ)/(1 + T²).
All functions take float64 arrays and broadcast.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines

__all__ = [
    "LUT_KIND_ALBEDO", "LUT_KIND_DFG", "LUT_KIND_FGD", "LUT_KIND_DIELECTRIC", "LUT_KIND_TIR",
    "LUT_KIND_DIELECTRIC_RT",
    "LUT_PHI_BREAKS", "LUT_PSI_BREAKS", "LUT_GRADED", "LUT_GRADING", "lut_smoothstep",
    "lut_rule", "lut_incident", "lut_critical_cos", "lut_half_angle_tan",
    "lut_azimuth_tan", "lut_reflection_horizon_t", "lut_facing_t", "lut_grazing_layer_t",
    "lut_root_t", "lut_tir_t", "lut_refraction_horizon_t", "lut_uses_tir", "lut_sort",
    "lut_azimuth_breaks",
    "lut_radial_breaks", "lut_azimuth_node", "lut_radial_node", "lut_half_vector",
    "lut_geometric_weight",
]

_H = header_defines("lut_quadrature.h")
#: integrand kinds (kernels/lut_quadrature.h LUT_KIND_*, read from there)
LUT_KIND_ALBEDO = _H["LUT_KIND_ALBEDO"]           # E(μ, α), F = 1
LUT_KIND_DFG = _H["LUT_KIND_DFG"]                 # (∫(1 − Fc) …, ∫Fc …), Fc = (1 − VoH)^5
LUT_KIND_FGD = _H["LUT_KIND_FGD"]                 # ∫F(VoH; η, κ) …
LUT_KIND_DIELECTRIC = _H["LUT_KIND_DIELECTRIC"]   # (reflected, transmitted) albedo
LUT_KIND_TIR = _H["LUT_KIND_TIR"]                 # escaping fraction τ
#: the dielectric's (R, T), μ the transmitted cosine for η < 1 (fgt; lut_integrands)
LUT_KIND_DIELECTRIC_RT = _H["LUT_KIND_DIELECTRIC_RT"]

#: interior azimuth breakpoints per quarter turn and interior radial breakpoints per ray
LUT_PHI_BREAKS = _H["LUT_PHI_BREAKS"]
LUT_PSI_BREAKS = _H["LUT_PSI_BREAKS"]
#: graded breaks at μ q^k, k < LUT_GRADED (azimuth |a| and reflected wr.z)
LUT_GRADED = _H["LUT_GRADED"]
LUT_GRADING = _H["LUT_GRADING"]


def _f(x):
    return np.asarray(x, np.float64)


def lut_incident(mu):
    """wi = (sqrt(1 − μ²), 0, μ): the incident direction of a LUT cell (φi = 0)."""
    mu = _f(mu)
    return np.stack(np.broadcast_arrays(np.sqrt(np.maximum(1.0 - mu * mu, 0.0)),
                                        np.zeros_like(mu), mu), -1)


def lut_critical_cos(eta):
    """Cosine of the critical angle for relative IOR η < 1, sqrt(1 − η²); 0 for η >= 1."""
    eta = _f(eta)
    return np.where(eta < 1.0, np.sqrt(np.maximum(1.0 - eta * eta, 0.0)), 0.0)


def lut_half_angle_tan(num, den, alpha):
    """t = tan(ψ/2) for tan θh = num/den (num, den >= 0; den = 0 means θh = 90°), with
    tan ψ = tan θh / α:  t = num / (α den + sqrt(α² den² + num²)); 0 when undefined."""
    num, den, alpha = _f(num), _f(den), _f(alpha)
    d = alpha * den + np.sqrt((alpha * den) ** 2 + num * num)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d > 0.0, num / np.where(d > 0.0, d, 1.0), 0.0)


def lut_azimuth_tan(p):
    """u = tan(φ/2) of the azimuth with |cos φ| = p (p clamped to [0, 1])."""
    p = np.clip(_f(p), 0.0, 1.0)
    return np.sqrt((1.0 - p) / (1.0 + p))


def lut_reflection_horizon_t(mu, a, alpha):
    """t where the reflected direction reaches the horizon: root of −μT² + 2aT + μ = 0,
    T = (a + B)/μ = μ/(B − a), B = sqrt(a² + μ²) (the form without cancellation)."""
    mu, a = _f(mu), _f(a)
    b = np.sqrt(a * a + mu * mu)
    pos = a >= 0.0
    return lut_half_angle_tan(np.where(pos, a + b, mu), np.where(pos, mu, b - a), alpha)


def lut_facing_t(mu, a, alpha):
    """t where h turns away from wi (c = 0 at T = −μ/a); 1 (θh = 90°) when a >= 0."""
    mu, a = _f(mu), _f(a)
    return np.where(a >= 0.0, 1.0, lut_half_angle_tan(mu, np.maximum(-a, 0.0), alpha))


def lut_grazing_layer_t(mu, a, alpha, z):
    """t where the reflected direction has wr.z = z (0 < z), root of
    (μ + z) T² − 2aT − (μ − z) = 0:  T = (a + sqrt(a² + μ² − z²)) / (μ + z); 0 if none.
    At grazing incidence G2/μ = 2 zo / (zo si + μ so) falls from 2/si to 0 within
    zo ≲ μ: a layer next to the horizon that the graded breaks z = μ q^k resolve."""
    mu, a, z = _f(mu), _f(a), _f(z)
    disc = a * a + mu * mu - z * z
    num = a + np.sqrt(np.maximum(disc, 0.0))
    ok = (disc >= 0.0) & (num > 0.0)
    return np.where(ok, lut_half_angle_tan(np.maximum(num, 0.0), mu + z, alpha), 0.0)


def lut_root_t(num, den, alpha):
    """T = num/den as t where it is >= 0 (num, den of any sign), else 0."""
    num, den = _f(num), _f(den)
    good = ((num >= 0.0) & (den > 0.0)) | ((num <= 0.0) & (den < 0.0))
    return np.where(good, lut_half_angle_tan(np.abs(num), np.abs(den), alpha), 0.0)


def lut_tir_t(mu, a, alpha, cos_crit):
    """(t1, t2): where c = wi·h equals the critical cosine, roots of
    (a² − cc²) T² + 2aμ T + (μ² − cc²) = 0 (Numerical Recipes' stable form); 0 where a
    root is missing or negative (a spurious root of the squared equation only adds a piece)."""
    mu, a, cc = _f(mu), _f(a), _f(cos_crit)
    qa = a * a - cc * cc
    qb = a * mu
    qc = mu * mu - cc * cc
    disc = cc * cc * (a * a + mu * mu - cc * cc)
    sq = np.sqrt(np.maximum(disc, 0.0))
    q = -(qb + np.where(qb >= 0.0, sq, -sq))
    ok = (disc >= 0.0) & (q != 0.0)
    return (np.where(ok, lut_root_t(q, qa, alpha), 0.0),
            np.where(ok, lut_root_t(qc, q, alpha), 0.0))


def lut_refraction_horizon_t(mu, a, sin_phi, alpha, eta):
    """(t1, t2) where the refracted direction is horizontal (η < 1 only): h ∝ wi + η wt
    with wt in the horizon puts μT(cos φ, sin φ) on the circle of radius η around
    (sinθi, 0), i.e. μT = a ± sqrt(η² − sin²θi sin²φ); 0 where missing."""
    mu, a, eta = _f(mu), _f(a), _f(eta)
    s2 = np.maximum(1.0 - mu * mu, 0.0)
    disc = eta * eta - s2 * _f(sin_phi) ** 2
    sq = np.sqrt(np.maximum(disc, 0.0))
    ok = (disc >= 0.0) & (eta < 1.0)
    out = []
    for rho in (a + sq, a - sq):
        out.append(np.where(ok & (rho > 0.0),
                            lut_half_angle_tan(np.maximum(rho, 0.0), mu, alpha), 0.0))
    return tuple(out)


def lut_uses_tir(kind, eta, kappa):
    """Whether the integrand has a total-internal-reflection kink (dielectric, η < 1)."""
    eta, kappa = _f(eta), _f(kappa)
    tir_kind = (kind == LUT_KIND_FGD) | (kind == LUT_KIND_DIELECTRIC) | (kind == LUT_KIND_TIR)
    return tir_kind & (eta < 1.0) & ~(kappa > 0.0)


def lut_sort(b):
    """b (..., n) sorted ascending along the last axis."""
    return np.sort(_f(b), axis=-1)


def lut_azimuth_breaks(kind, mu, eta, kappa):
    """(..., LUT_PHI_BREAKS + 2) sorted u-edges of the azimuth pieces of one quarter turn
    (the same for φ ∈ [0, π/2] and its mirror [π/2, π]), 0 and 1 included.  Breaks:
    |a| = μ q^k (the horizon cut changes scale within |a| ≲ μ at grazing incidence), the
    azimuth beyond which the TIR circle c = cc no longer meets the ray (a² + μ² = cc²), the
    one beyond which the refraction horizon does (sinθi sin φ = η), and a = cc, where the
    far end of the ray (h at 90°, c → a) crosses the critical cosine, and the azimuth where
    the TIR line meets the reflection horizon."""
    mu, eta, kappa = _f(mu), _f(eta), _f(kappa)
    s = np.sqrt(np.maximum(1.0 - mu * mu, 0.0))
    inv_s = 1.0 / np.maximum(s, 1e-300)
    cc = lut_critical_cos(eta)
    tir = lut_uses_tir(kind, eta, kappa)
    graded = [lut_azimuth_tan(mu * LUT_GRADING ** k * inv_s) for k in range(LUT_GRADED)]
    b2 = np.where(tir, lut_azimuth_tan(np.sqrt(np.maximum(cc * cc - mu * mu, 0.0)) * inv_s), 0.0)
    refr = tir & (kind == LUT_KIND_DIELECTRIC)
    ratio = np.minimum(eta * inv_s, 1.0)
    b3 = np.where(refr, lut_azimuth_tan(np.sqrt(np.maximum(1.0 - ratio * ratio, 0.0))), 0.0)
    # where c(T → ∞) = a reaches cc: beyond it normals near 90° turn from TIR to escaping
    b4 = np.where(tir, lut_azimuth_tan(cc * inv_s), 0.0)
    # where the TIR line meets the reflection horizon: wr = (cos β, sin β, 0) with
    # wi·wr = 2cc² − 1 (c² = (1 + wi·wr)/2), h ∝ wi + wr = (s + cos β, sin β, μ)
    cos_b = (2.0 * cc * cc - 1.0) * inv_s
    hx = s + cos_b
    meets = tir & (kind != LUT_KIND_TIR) & (np.abs(cos_b) <= 1.0)
    p5 = np.abs(hx) / np.sqrt(np.maximum(s * s + 2.0 * s * cos_b + 1.0, 1e-300))
    b5 = np.where(meets, lut_azimuth_tan(p5), 0.0)
    b = lut_sort(np.stack(np.broadcast_arrays(*graded, b2, b3, b4, b5), -1))
    zero = np.zeros(b.shape[:-1] + (1,))
    return np.concatenate([zero, b, zero + 1.0], -1)


def lut_radial_breaks(kind, mu, alpha, eta, kappa, a, sin_phi):
    """(..., LUT_PSI_BREAKS + 2) sorted t-edges along the ray of azimuth φ (a = sinθi cos φ):
    0, the interior breakpoints clamped to the end, and the end -- the reflection horizon
    for reflection-only kinds, the facing limit c = 0 for the dielectric and TIR kinds."""
    mu, alpha, a = _f(mu), _f(alpha), _f(a)
    t_refl = lut_reflection_horizon_t(mu, a, alpha)
    t_face = lut_facing_t(mu, a, alpha)
    full = (kind == LUT_KIND_DIELECTRIC) | (kind == LUT_KIND_TIR)
    end = t_face if full else t_refl
    tir = lut_uses_tir(kind, eta, kappa)
    cc = lut_critical_cos(eta)
    t1, t2 = lut_tir_t(mu, a, alpha, cc)
    t1, t2 = np.where(tir, t1, 0.0), np.where(tir, t2, 0.0)
    zero = np.zeros(np.broadcast(mu, alpha, a, _f(eta)).shape)
    if kind != LUT_KIND_TIR:
        graze = [lut_grazing_layer_t(mu, a, alpha, mu * LUT_GRADING ** k)
                 for k in range(LUT_GRADED)]
    else:
        graze = [zero] * LUT_GRADED
    # c = (aT + μ)/sqrt(1 + T²) has complex singularities at distance ~α from ψ = π/2
    # (tan ψ = ±i/α): grade toward them with T = q^-k where that is beyond the lobe (T > α)
    slope = [np.where(LUT_GRADING ** -k > alpha, lut_half_angle_tan(1.0, LUT_GRADING ** k, alpha),
                      0.0) + zero for k in range(LUT_GRADED)]
    refl = t_refl if kind == LUT_KIND_DIELECTRIC else zero
    if kind == LUT_KIND_DIELECTRIC:
        r1, r2 = lut_refraction_horizon_t(mu, a, sin_phi, alpha, eta)
        r1, r2 = np.where(tir, r1, 0.0), np.where(tir, r2, 0.0)
    else:
        r1 = r2 = zero
    b = np.stack(np.broadcast_arrays(*graze, *slope, refl, t1, t2, r1, r2), -1)
    end = np.broadcast_to(end, b.shape[:-1])
    b = lut_sort(np.minimum(b, end[..., None]))
    return np.concatenate([np.zeros(b.shape[:-1] + (1,)), b, end[..., None]], -1)


def lut_smoothstep(x):
    """(y, dy/dx) of y = x²(3 − 2x): the map inside every piece.  Its Jacobian 6x(1 − x)
    vanishes at both ends, so a sqrt-type end (Fresnel at the critical angle, a kink line
    that starts tangentially) becomes analytic and Gauss keeps converging fast."""
    x = _f(x)
    return x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x)


def lut_rule(order: int):
    """(x, w): the rule of every piece, on [0, 1]: the order-n Gauss–Legendre rule
    (numpy's Golub–Welsch nodes) composed with :func:`lut_smoothstep`.  Built on the host
    in float64 and handed to the kernels, so twin and kernel use the same nodes."""
    x, w = np.polynomial.legendre.leggauss(int(order))
    x, w = 0.5 * (x + 1.0), 0.5 * w
    y, dy = lut_smoothstep(x)
    return y, w * dy


def lut_azimuth_node(u, quarter):
    """(cos φ, sin φ, dφ/du) at u = tan(φ/2) on the first quarter turn (quarter 0) or at
    the mirrored azimuth π − φ (quarter 1)."""
    u = _f(u)
    inv = 1.0 / (1.0 + u * u)
    c = (1.0 - u * u) * inv
    return (np.where(quarter == 0, c, -c), 2.0 * u * inv, 2.0 * inv)


def lut_radial_node(t):
    """(sin ψ, cos ψ, dψ/dt) at t = tan(ψ/2)."""
    t = _f(t)
    inv = 1.0 / (1.0 + t * t)
    return 2.0 * t * inv, (1.0 - t * t) * inv, 2.0 * inv


def lut_half_vector(alpha, sin_psi, cos_psi, cos_phi, sin_phi):
    """Unit microfacet normal with tan θh = α tan ψ at azimuth φ:
    (α sinψ cosφ, α sinψ sinφ, cosψ) / sqrt(α² sin²ψ + cos²ψ); (0, 0, 0) if degenerate."""
    alpha, sp, cp = _f(alpha), _f(sin_psi), _f(cos_psi)
    x = alpha * sp * _f(cos_phi)
    y = alpha * sp * _f(sin_phi)
    n2 = (alpha * sp) ** 2 + cp * cp
    inv = np.where(n2 > 0.0, 1.0 / np.sqrt(np.where(n2 > 0.0, n2, 1.0)), 0.0)
    return np.stack(np.broadcast_arrays(x * inv, y * inv, cp * inv), -1)


def lut_geometric_weight(mu, alpha, sin_psi, cos_psi, cos_phi):
    """(1/π) sin 2ψ · (wi·h)/cos θh = (2/π) sinψ (sinθi α sinψ cos φ + μ cosψ): the
    measure D(h) cos θh dωh = sin 2ψ dψ dφ/(2π) (doubled for φ ∈ [π, 2π]) times the
    factor wi·h/cos θh that turns it into the solid angle of the reflected direction,
    dωo = 4 |wi·h| dωh (Walter et al. 2007 eq. 14)."""
    mu, alpha, sp, cp = _f(mu), _f(alpha), _f(sin_psi), _f(cos_psi)
    s = np.sqrt(np.maximum(1.0 - mu * mu, 0.0))
    return (2.0 / np.pi) * sp * (s * alpha * sp * _f(cos_phi) + mu * cp)
