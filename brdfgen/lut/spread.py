"""The transmitted spread of a rough dielectric interface as an equivalent reflection
roughness: the values of the ``spread`` model LUT (docs/accuracy.md "The refracted lobes").

Light from medium a at cosine μ crosses a rough interface of GGX roughness α and relative
IOR η = n_b/n_a.  Its transmitted directions (single scattering: visible normals from the
incident direction, Snell at each, weight (1 − F) G2/G1 -- what the Monte Carlo reference's
interface does, docs/montecarlo.md) spread around the refracted central direction.  The
layered model needs that spread where it renders a deeper lobe: as added roughness of the
lobe's own reflection in the medium below the coat.  Belcour 2018 scales α by the
first-order ratio s = |η cos θb − cos θa| / (2 η cos θb) of the deviation of a refracted
and a reflected direction per microfacet tilt (Belcour 2018, refraction operator); measured
here, the covariance of the real transmitted lobe is much narrower for rough interfaces and
at grazing light -- steep facets refract past the horizon, are masked or totally reflected,
so the heavy GGX tail does not carry over -- and narrower in the plane of incidence than
across it (refraction compresses in-plane deviations by cos θa / cos θb).

So the LUT stores, per axis (∥: the plane of incidence, ⊥: across it), the ratio κ = β/α of
the roughness β of the reflection lobe whose disc covariance equals the transmitted lobe's,
both in the medium the deeper lobe is rendered in:

- η ≥ 1 (light going down): the transmitted covariance in medium b's projected disc,
  matched by a reflection lit at the refracted cosine μ_b = sqrt(1 − (1 − μ²)/η²);
- η < 1 (light inside going up, μ its cosine inside): the exit covariance in the outer
  disc, brought into the inner disc (× η², the projected disc scales by the IOR ratio
  across parallel interfaces) and matched by a reflection lit at μ; where no light gets
  out (beyond the critical angle) the value of the nearest μ that transmits is kept.

Both covariances come from the same deterministic estimator: a stratified lattice of
LATTICE² visible normals (Heitz 2018 sampling, the first uniform warped toward GGX's tail
as roughness.py does), no random numbers.  The reflection-lobe variances V(β, μ) are
tabulated on BETA_NODES × 65 cosines and inverted per axis by log-log interpolation.  The
bake runs once per machine in NumPy (about a minute) and is cached with the other model
LUTs (brdfgen.lut.model_lut).
"""

from __future__ import annotations

import numpy as np

from ..reference.frame import dot, reflect, refract
from ..reference.fresnel import fresnel_dielectric
from ..reference.microfacet_ggx import sample_ggx_vndf, smith_g1, smith_g2

__all__ = ["spread_cells", "reflection_variance", "exit_incident_cosine", "LATTICE",
           "BETA_NODES"]

#: Visible normals per lattice axis (the ratios agree to 1e-3 with 128, measured).
LATTICE = 48
#: Exponent of the tail warp u1 = 1 − (1 − t)^p of the lattice's first uniform.
TAIL_POWER = 3
#: Roughness nodes of the reflection-variance table the covariances are inverted against.
BETA_NODES = np.geomspace(2e-4, 1.0, 48)
#: Cosines of that table (reflection lit at μ), uniform in μ.
_MU_NODES = np.linspace(0.0, 1.0, 65)
#: Incident cosines below this take its value.
MU_FLOOR = 1e-2
#: α used for the LUT's α = 0 node (the ratio's smooth limit, reached below α ≈ 1e-2).
ALPHA_FLOOR = 1e-3
_TABLE = None


def exit_incident_cosine(mu, eta):
    """The incident cosine of a cell of the fgt / spread LUTs: the axis cosine itself for
    η ≥ 1; for η < 1 (light leaving a denser medium) the axis is the cosine of the
    transmitted direction, so the incident cosine is sqrt(1 − η² (1 − μ²)) -- the total
    internal reflection edge then sits at μ = 0, where the sqrt warp resolves it, instead
    of at a cosine that moves with η."""
    mu, eta = np.asarray(mu, np.float64), np.asarray(eta, np.float64)
    return np.where(eta < 1.0, np.sqrt(np.clip(1.0 - eta * eta * (1.0 - mu * mu), 0.0, 1.0)),
                    mu)


def _lattice():
    t = (np.arange(LATTICE) + 0.5) / LATTICE
    u1, u2 = (a.ravel() for a in np.meshgrid(1.0 - (1.0 - t) ** TAIL_POWER, t,
                                             indexing="ij"))
    jac = np.repeat(TAIL_POWER * (1.0 - t) ** (TAIL_POWER - 1), LATTICE)
    return u1, u2, jac


def _disc_variances(x, w):
    """(V∥, V⊥): weighted variances of the disc coordinates x (M, 2), x ∥ the plane."""
    e = np.sum(w, axis=-1, keepdims=True)
    mean = np.sum(w[..., None] * x, axis=-2) / e
    d = x - mean[..., None, :]
    return (np.sum(w * d[..., 0] ** 2, axis=-1) / e[..., 0],
            np.sum(w * d[..., 1] ** 2, axis=-1) / e[..., 0])


def _incident(mu):
    mu = np.asarray(mu, np.float64)
    return np.stack([np.sqrt(np.maximum(1.0 - mu * mu, 0.0)), np.zeros_like(mu), mu], -1)


def reflection_variance():
    """(V∥, V⊥) (n_mu, n_beta) of single GGX reflection lobes of roughness BETA_NODES lit
    at the cosines _MU_NODES (F ≡ 1, exits below the horizon dropped)."""
    global _TABLE
    if _TABLE is None:
        u1, u2, jac = _lattice()
        vp = np.zeros((_MU_NODES.size, BETA_NODES.size))
        vq = np.zeros_like(vp)
        for i, mu in enumerate(_MU_NODES):
            wi = _incident(max(mu, 1e-4))
            for j, beta in enumerate(BETA_NODES):
                m = sample_ggx_vndf(np.broadcast_to(wi, (u1.size, 3)), beta, beta, u1, u2)
                wr = reflect(np.broadcast_to(wi, m.shape), m)
                ok = wr[:, 2] > 1e-7
                with np.errstate(divide="ignore", invalid="ignore"):
                    g = np.where(ok, smith_g2(wi, wr, beta, beta)
                                 / smith_g1(wi, beta, beta), 0.0)
                vp[i, j], vq[i, j] = _disc_variances(wr[:, :2], g * jac)
        _TABLE = (np.maximum.accumulate(vp, axis=1), np.maximum.accumulate(vq, axis=1))
    return _TABLE


def _equivalent_roughness(v, mu, table):
    """β with table V(β, μ) = v, per element (log-log interpolation in β, linear in μ)."""
    t = np.clip(mu, 0.0, 1.0) * (_MU_NODES.size - 1)
    i = np.minimum(t.astype(np.int64), _MU_NODES.size - 2)
    w = (t - i)[:, None]
    curve = table[i] * (1.0 - w) + table[i + 1] * w
    curve = np.maximum.accumulate(np.maximum(curve, 1e-300), axis=1)
    lv = np.log(curve)
    lb = np.log(BETA_NODES)
    x = np.log(np.maximum(v, 1e-300))
    return np.exp(np.array([np.interp(x[k], lv[k], lb) for k in range(x.size)]))


def _transmitted_variances(mu, alpha, eta):
    """(V∥, V⊥, ok) of the transmitted directions' disc coordinates for cells (M,)."""
    u1, u2, jac = _lattice()
    n = mu.size
    wi = _incident(np.maximum(mu, 1e-4))[:, None, :]
    a = alpha[:, None]
    m = sample_ggx_vndf(np.broadcast_to(wi, (n, u1.size, 3)), a, a, u1[None], u2[None])
    wib = np.broadcast_to(wi, m.shape)
    c = dot(wib, m)
    f = fresnel_dielectric(c, eta[:, None])
    ok, wt = refract(wib, m, np.broadcast_to(eta[:, None], c.shape))
    ok &= wt[..., 2] < -1e-7
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(ok, smith_g2(wib, wt, a, a) / smith_g1(wi[..., 0, :], alpha, alpha)[:, None],
                     0.0)
    w = np.where(ok, (1.0 - f) * g, 0.0) * jac
    good = np.sum(w, axis=-1) > 0.0
    w = np.where(good[:, None], w, 1.0)
    vp, vq = _disc_variances(-wt[..., :2], w)
    return vp, vq, good


def spread_cells(mu, alpha, eta):
    """(κ∥, κ⊥) (M,) of cells given by flat (μ, α, η) arrays (module docstring); α = 0
    is evaluated at ALPHA_FLOOR, η = 1 (no interface) gives 0."""
    mu, alpha, eta = (np.ascontiguousarray(np.asarray(x, np.float64).ravel())
                      for x in (mu, alpha, eta))
    alpha = np.maximum(alpha, ALPHA_FLOOR)
    # exactly grazing light is degenerate (the visible normals' tail has no variance
    # there): the value at MU_FLOOR stands for cosines below it (on either side)
    mu = np.maximum(mu, MU_FLOOR)
    mu = exit_incident_cosine(mu, eta)
    vp_tab, vq_tab = reflection_variance()
    kp, kq = np.zeros(mu.size), np.zeros(mu.size)
    chunk = 32
    for lo in range(0, mu.size, chunk):
        sl = slice(lo, lo + chunk)
        m, a, e = mu[sl], alpha[sl], eta[sl]
        vp, vq, good = _transmitted_variances(m, a, e)
        up = e < 1.0
        # the cosine the matching reflection is lit at, and the disc scale into it
        mu_b = np.where(up, m, np.sqrt(np.clip(1.0 - (1.0 - m * m) / (e * e), 0.0, 1.0)))
        scale = np.where(up, e * e, 1.0)
        kp[sl] = np.where(good, _equivalent_roughness(vp * scale, mu_b, vp_tab) / a, 0.0)
        kq[sl] = np.where(good, _equivalent_roughness(vq * scale, mu_b, vq_tab) / a, 0.0)
    matched = np.abs(eta - 1.0) < 1e-9
    return np.where(matched, 0.0, kp), np.where(matched, 0.0, kq)
