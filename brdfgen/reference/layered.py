"""Twin of ``kernels/layered.h``: the statistical layered model (Belcour 2018) with 2×2
covariances per lobe (Yamaguchi, Tokuyoshi, Yatagawa & Morishima 2019).

The recursion follows docs/model.md §1.5 step by step (energies per RGB channel, variances as
covariances (a, b, c) in h-space, scalar Jacobians), media as in §1.8, lobes turned into
anisotropic GGX by the eigen-decomposition of §2.4, and the BRDF as the sum of lobes
Σ_k e_k D_k G2_k / (4 |cos θi| |cos θo|) (docs/design.md §2).  Vectorised over N recursion
cosines; ``layers`` is ``Material.pack()``.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from ..conventions import ALPHA_MAX, ALPHA_MIN
from ..options import OPT_ENERGY_FRESNEL, OPT_ENERGY_FGD_TIR, OPT_ENERGY_MASK, \
    OPT_HALF_VECTOR, OPT_S_ANGULAR
from .covariance import (cov_principal, cov_rotated_diag, hg_variance, roughness_to_variance,
                         variance_to_roughness)
from .frame import dot, half_vector
from .layer_layout import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_ETA, \
    LAYER_HG_G, LAYER_KIND, LAYER_KIND_CONDUCTOR, LAYER_KIND_MEDIUM, LAYER_SIGMA_S, \
    LAYER_SIN_PHI, LAYER_THICKNESS, MAX_INTERFACES, layer_eta, layer_k, layer_sigma_a
from .lobe_cache import GgxLobe, LOBE_RECORD, first_statistical_lobe, lobe_count, lobe_mix, \
    lobe_read, lobe_write, sum_lobes, unused_lobe
from .lut_lookup import lut_lookup3, lut_lookup4
from .microfacet_interface import interface_fresnel_rgb

__all__ = ["MU_MIN", "avg3", "recursion_cosine", "transmitted_roughness_scale",
           "medium_transmittance", "interface_energy", "layered_lobes", "lobe_to_ggx",
           "statistical_lobe", "layered_brdf", "layered_lobe_records", "layered_cached_lobes",
           "layered_brdf_cached"]

#: Lower bound of the propagated cosine between layers (HDRP's ComputeAdding): keeps d/μ
#: and the Jacobians finite for grazing central paths (kernels/layered.h).
MU_MIN = header_defines("layered.h")["MU_MIN"]


def avg3(x):
    """Mean (...) of the three channels of x (..., 3)."""
    return np.mean(x, axis=-1)


def recursion_cosine(wi, wo, options):
    """μ0 that drives the recursion: cos θo of the viewer direction ("view"), or |wi·h|
    with h the half vector ("half", the reciprocal variant, Belcour 2018 §6.2)."""
    if options & OPT_HALF_VECTOR:
        return np.abs(dot(wi, half_vector(wi, wo)))
    return np.asarray(wo, np.float64)[..., 2]


def transmitted_roughness_scale(eta, mu, mu_t, options):
    """(s↓, s↑): the factor that maps a reflection-calibrated roughness to the spread of
    refracted directions (docs/model.md §1.4).  eta = η_below/η_above.  Default: Belcour's
    reference code, cosines frozen to 1 (s↓ = |η−1|/(2η), s↑ = |η−1|/2); with
    OPT_S_ANGULAR the angle-dependent form of the paper and HDRP."""
    eta = np.asarray(eta, np.float64)
    if options & OPT_S_ANGULAR:
        with np.errstate(divide="ignore", invalid="ignore"):
            s_dn = 0.5 * np.abs(eta * mu_t - mu) / (eta * mu_t)
            s_up = 0.5 * np.abs(mu / eta - mu_t) / (mu / eta)
        return np.where(mu_t > 0, s_dn, 0.0), np.where(mu_t > 0, s_up, 0.0)
    s = 0.5 * np.abs(eta - 1.0)
    return np.broadcast_to(s / eta, np.shape(mu)), np.broadcast_to(s, np.shape(mu))


def medium_transmittance(thickness, sigma_a, sigma_s, mu):
    """(1 + σs d/μ) exp(−(σa + σs) d/μ) per channel: absorption along the slant path d/μ
    plus the single-scattered forward part (docs/model.md §1.3, §1.8).  sigma_a (3,)."""
    path = thickness / np.asarray(mu, np.float64)[..., None]
    return (1.0 + sigma_s * path) * np.exp(-(np.asarray(sigma_a) + sigma_s) * path)


def interface_energy(mu, eta, k, alpha_eff, options, lut_fgd=None):
    """Reflected energy r (..., 3) of one interface for a beam at cosine μ: exact Fresnel
    at μ, or FGD(μ, α_eff, η, κ) from the packed LUT (docs/model.md §1.6)."""
    mu = np.asarray(mu, np.float64)[..., None]
    eta = np.asarray(eta, np.float64)
    k = np.asarray(k, np.float64)
    if (options & OPT_ENERGY_MASK) == OPT_ENERGY_FRESNEL:
        return interface_fresnel_rgb(mu[..., 0], eta, k)
    a = np.asarray(alpha_eff, np.float64)[..., None]
    return lut_lookup4(lut_fgd, mu, a, eta, k)


def layered_lobes(layers, mu0, options, lut_fgd=None, lut_tir=None):
    """Run the adding-doubling recursion for recursion cosines μ0 (N,).

    Returns (energy (N, K, 3), cov (N, K, 3)) for the K interfaces of the stack (media emit
    no lobe): lobe k = paths that reach interface k but go no deeper, its energy in RGB and
    its covariance (a, b, c) in h-space in the surface frame, in units of the top medium.
    """
    layers = np.asarray(layers, np.float64)
    mu = np.maximum(np.asarray(mu0, np.float64).ravel(), MU_MIN)
    n = mu.shape[0]
    zeros3, ones3 = np.zeros((n, 3)), np.ones((n, 3))
    r_dn, t_dn, r_up, t_up = zeros3.copy(), ones3.copy(), zeros3.copy(), ones3.copy()
    s_rdn, s_tdn, s_rup, s_tup = (np.zeros((n, 3)) for _ in range(4))
    j0i, ji0 = np.ones(n), np.ones(n)
    eta_above = 1.0          # IOR of the medium above the current layer (a medium inherits it)
    eta_exit = None          # η_above/η_below of the last dielectric interface, for TIR
    energies, covs = [], []
    for k, layer in enumerate(layers):
        kind = int(layer[LAYER_KIND])
        if kind == LAYER_KIND_MEDIUM:
            tau = medium_transmittance(layer[LAYER_THICKNESS], layer_sigma_a(layer),
                                       layer[LAYER_SIGMA_S], mu)
            var = hg_variance(layer[LAYER_HG_G]) if layer[LAYER_SIGMA_S] > 0 else 0.0
            sig_t = np.broadcast_to(np.array([var, 0.0, var]), (n, 3))
            r, rr_up, tt_dn, tt_up = zeros3, zeros3, tau, tau
            sig_r, sig_tdn, sig_tup = np.zeros((n, 3)), sig_t, sig_t
            j_dn = j_up = np.ones(n)
            mu_t = mu
            is_interface = False
        else:
            conductor = kind == LAYER_KIND_CONDUCTOR
            eta = layer_eta(layer) / eta_above
            kk = layer_k(layer) / eta_above
            eta_s = float(np.mean(eta))
            # Snell on the central path: cos²θt = (η² − 1 + μ²)/η², written so that an
            # index-matched layer (η = 1) passes μ through exactly even at grazing angles
            cos2_t_eta2 = eta_s * eta_s - 1.0 + mu * mu
            transmissive = (cos2_t_eta2 > 0.0) & (not conductor)
            mu_t = np.where(transmissive, np.sqrt(np.maximum(cos2_t_eta2, 0.0)) / eta_s, 1.0)
            cphi, sphi = layer[LAYER_COS_PHI], layer[LAYER_SIN_PHI]
            ax, ay = layer[LAYER_ALPHA_X], layer[LAYER_ALPHA_Y]
            sig_r = np.broadcast_to(cov_rotated_diag(roughness_to_variance(ax),
                                                     roughness_to_variance(ay), cphi, sphi), (n, 3))
            s_d, s_u = transmitted_roughness_scale(eta_s, mu, mu_t, options)
            sig_tdn = np.where(transmissive[:, None], cov_rotated_diag(
                roughness_to_variance(s_d * ax), roughness_to_variance(s_d * ay), cphi, sphi), 0.0)
            sig_tup = np.where(transmissive[:, None], cov_rotated_diag(
                roughness_to_variance(s_u * ax), roughness_to_variance(s_u * ay), cphi, sphi), 0.0)
            j_dn = np.where(transmissive, eta_s * mu_t / mu, 1.0)
            j_up = 1.0 / j_dn
            # the incident beam already carries the spread accumulated above (§1.5 step 3);
            # the isotropic FGD is looked up at the mean of the two principal variances
            alpha_eff = variance_to_roughness(0.5 * (s_tdn[:, 0] + s_tdn[:, 2]
                                                     + sig_r[:, 0] + sig_r[:, 2]))
            r = interface_energy(mu, eta, kk, alpha_eff, options, lut_fgd)
            t = np.zeros_like(r) if conductor else 1.0 - r
            tm = transmissive[:, None]
            rr_up = np.where(tm, r, 0.0)
            tt_dn = tt_up = np.where(tm, t, 0.0)
            if (options & OPT_ENERGY_MASK) == OPT_ENERGY_FGD_TIR and eta_exit is not None:
                tau = lut_lookup3(lut_tir, mu, alpha_eff, eta_exit)[:, None]
                r_up = np.clip(r_up + (1.0 - tau) * t_up, 0.0, 1.0)
                t_up = tau * t_up
            is_interface = True
        # §1.5 steps 5-8: multiple scattering between this layer and the stack above
        d = 1.0 - r_up * r
        valid = (avg3(d) > 0.0)[:, None]
        dd = np.where(valid, d, 1.0)
        m_r = np.where(valid, t_dn * r * t_up / dd, 0.0)
        m_ri = np.where(valid, tt_up * r_up * tt_dn / dd, 0.0)
        m_rr = np.where(valid, r_up * r / dd, 0.0)
        m = avg3(m_rr)[:, None]
        v_k = s_tup + j0i[:, None] * (s_tdn + sig_r + m * (sig_r + s_rup))
        new_r_dn = r_dn + m_r
        new_t_dn = np.where(valid, t_dn * tt_dn / dd, 0.0)
        new_r_up = rr_up + m_ri
        new_t_up = np.where(valid, tt_up * t_up / dd, 0.0)
        a_rdn, a_mr, a_new_rdn = avg3(r_dn)[:, None], avg3(m_r)[:, None], avg3(new_r_dn)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            new_s_rdn = np.where(a_new_rdn > 0, (a_rdn * s_rdn + a_mr * v_k) / a_new_rdn, 0.0)
            a_rup, a_mri, a_new_rup = avg3(rr_up)[:, None], avg3(m_ri)[:, None], avg3(new_r_up)[:, None]
            jd = j_dn[:, None]
            new_s_rup = np.where(a_new_rup > 0, (a_rup * sig_r + a_mri * (
                sig_tdn + jd * (sig_tup + s_rup + m * (sig_r + s_rup)))) / a_new_rup, 0.0)
        new_s_tdn = jd * s_tdn + sig_tdn + jd * (sig_r + s_rup) * m
        new_s_tup = ji0[:, None] * sig_tup + s_tup + ji0[:, None] * (sig_r + s_rup) * m
        if is_interface:
            lobe_ok = (avg3(m_r) > 0.0)[:, None]
            energies.append(np.where(lobe_ok, m_r, 0.0))
            covs.append(np.where(lobe_ok, v_k, 0.0))
            eta_exit = 1.0 / eta_s
            if kind != LAYER_KIND_CONDUCTOR:
                eta_above = layer[LAYER_ETA]
        r_dn, t_dn, r_up, t_up = new_r_dn, new_t_dn, new_r_up, new_t_up
        s_rdn, s_tdn, s_rup, s_tup = new_s_rdn, new_s_tdn, new_s_rup, new_s_tup
        mu = np.maximum(mu_t, MU_MIN)
        j0i, ji0 = j0i * j_dn, ji0 * j_up
    return np.stack(energies, axis=1), np.stack(covs, axis=1)


def lobe_to_ggx(cov):
    """Covariance (..., 3) → (α_u, α_v, cos ψ, sin ψ): GGX roughness along the principal
    axes (α clamped to [ALPHA_MIN, ALPHA_MAX]) and the angle ψ of the u axis from x."""
    lmax, lmin, c, s = cov_principal(cov)
    au = np.clip(variance_to_roughness(lmax), ALPHA_MIN, ALPHA_MAX)
    av = np.clip(variance_to_roughness(lmin), ALPHA_MIN, ALPHA_MAX)
    return au, av, c, s


def statistical_lobe(energy, cov) -> GgxLobe:
    """Lobe k of the recursion (its energy (N, 3) and covariance (N, 3)) as a GGX lobe:
    the energy and :func:`lobe_to_ggx` of the covariance."""
    return GgxLobe(energy, *lobe_to_ggx(cov))


def layered_brdf(wi, wo, layers, n_layers, lut_fgd, lut_tir, options, cap=None):
    """f(wi, wo) (N, 3) of a stack: Σ_k e_k D_k G2_k / (4 cos θi cos θo), each lobe an
    anisotropic GGX in its principal frame, the lobes from the recursion at each pair's μ0
    (:func:`brdfgen.reference.lobe_cache.sum_lobes`; with OPT_EXACT_TOP lobe 0 is the
    exact microfacet BRDF of the top interface), the statistical ones times their energy
    cap from the table ``cap`` (statistical_cap.py; None: uncapped, the lobes as the
    recursion gives them)."""
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    layers = np.asarray(layers, np.float64)[:n_layers]
    above = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    mu0 = recursion_cosine(wi, wo, options)
    energy, cov = layered_lobes(layers, np.where(above, mu0, 1.0), options, lut_fgd, lut_tir)
    n = energy.shape[1]
    lobes = [statistical_lobe(energy[:, k], cov[:, k]) if k >= first_statistical_lobe(options)
             else None for k in range(n)]
    f = sum_lobes(wi, wo, layers, options, lobes, n, _cap(cap, wi, wo))
    return np.where(above[:, None], f, 0.0)


def _cap(cap, wi, wo):
    """statistical_cap of the pairs, 1 without a table."""
    if cap is None:
        return 1.0
    from .statistical_cap import statistical_cap
    return statistical_cap(cap, wi, wo)


def layered_lobe_records(layers, mu0, options, lut_fgd=None, lut_tir=None):
    """The lobe-cache nodes (N, MAX_INTERFACES, LOBE_RECORD) at cosines μ0 (N,)
    (lobe_cache.h records): the recursion's lobes, unused slots e = 0, α = 1, ψ = 0,
    record 0 carrying the number of lobes."""
    energy, cov = layered_lobes(layers, mu0, options, lut_fgd, lut_tir)
    n, k = energy.shape[:2]
    node = np.zeros((n, MAX_INTERFACES, LOBE_RECORD))
    for j in range(MAX_INTERFACES):
        lobe_write(statistical_lobe(energy[:, j], cov[:, j]) if j < k else unused_lobe(),
                   k if j == 0 else 0.0, node[:, j])
    return node


def layered_cached_lobes(wi, wo, options, cache):
    """The lobes (a list of n GgxLobe of per-pair arrays, None for an exact top lobe) and
    their count n of each pair (wi, wo) (N, 3) from lobe-cache nodes ``cache`` (n_nodes,
    MAX_INTERFACES, LOBE_RECORD) at μ0_j = j/(n_nodes − 1): the two nodes around the
    pair's μ0 interpolated (:func:`~brdfgen.reference.lobe_cache.lobe_mix`)."""
    cache = np.asarray(cache, np.float64)
    n_nodes = cache.shape[0]
    t = np.clip(recursion_cosine(wi, wo, options), 0.0, 1.0) * (n_nodes - 1)
    j = np.minimum(t.astype(np.int64), n_nodes - 2)
    w = t - j
    n = lobe_count(cache[0])
    return [lobe_mix(lobe_read(cache[j, k]), lobe_read(cache[j + 1, k]), w)
            if k >= first_statistical_lobe(options) else None for k in range(n)], n


def layered_brdf_cached(wi, wo, layers, options, cache, cap=None):
    """f(wi, wo) (N, 3) from lobe-cache nodes ``cache`` (n_nodes, MAX_INTERFACES,
    LOBE_RECORD) at μ0_j = j/(n_nodes − 1), the two nodes around each pair's μ0
    interpolated (layered_cached_lobes) and summed, the statistical ones times their
    energy cap (as layered_brdf)."""
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    above = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    lobes, n = layered_cached_lobes(wi, wo, options, cache)
    f = sum_lobes(wi, wo, layers, options, lobes, n, _cap(cap, wi, wo))
    return np.where(above[:, None], f, 0.0)
