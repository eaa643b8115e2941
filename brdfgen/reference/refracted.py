"""Twin of ``kernels/refracted.h``: the refracted-lobe layered model.

Every deeper interface k is rendered as its own microfacet reflection in the medium above
it (absolute IOR n_k), at the directions refracted into that medium, weighted by the
transmittance of the stack above along both directions (docs/accuracy.md "The refracted
lobes"; the header states the formulas).  Vectorised over directions and pairs;
``layers`` is ``Material.pack()``.  LUTs are the packed model LUTs (brdfgen.lut):
``fgd`` (conductor and dielectric reflection), ``fgt`` (a dielectric's reflected and
transmitted energy, both sides), ``spread`` (the transmitted spread ratios κ∥, κ⊥); one
not needed by the options may be a dummy.

Why one module of ~680 lines: the twin mirrors kernels/refracted.h function for function
(one concept, the refracted lobes) and adds the vectorised per-material tables the header
reads (the energy cap, the direction cache), which exist only to feed those functions.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from ..conventions import ALPHA_MAX, ALPHA_MIN
from ..options import OPT_ENERGY_FRESNEL, OPT_ENERGY_MASK, OPT_S_ANGULAR, OPT_S_MEASURED, \
    OPT_S_RMS, OPT_TRAPPED
from .energy_cap import REFR_CAP_DEEP, REFR_CAP_FRAME, REFR_CAP_MU, REFR_CAP_PHI, \
    REFR_CAP_SIZE, REFR_CAP_T, REFR_CAP_TOP, energy_cap, energy_cap_lobes, energy_cap_top
from .covariance import cov_principal, cov_rotated_diag, hg_variance, roughness_to_variance, \
    variance_to_roughness
from .frame import dot, from_layer_frame, half_vector, reflect, to_layer_frame
from .layer_layout import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_ETA, LAYER_HG_G, \
    LAYER_KIND, LAYER_KIND_CONDUCTOR, LAYER_KIND_MEDIUM, LAYER_SIGMA_S, LAYER_SIN_PHI, \
    LAYER_THICKNESS, MAX_INTERFACES, layer_eta, layer_k, layer_sigma_a
from .layered import MU_MIN, medium_transmittance
from .lobe_cache import top_interface_brdf
from .lut_lookup import lut_channel, lut_lookup3, lut_lookup4
from .microfacet_ggx import ggx_vndf_pdf, sample_ggx_vndf
from .microfacet_interface import interface_fresnel_rgb, microfacet_reflection_dg

__all__ = ["REFR_NODES", "REFR_RECORD", "REFR_MS_NODES", "refracted_interfaces",
           "interface_row", "medium_ior_above", "region_transmittance", "lut_cosine",
           "interface_energies",
           "spread_ratios", "refracted_walk", "refracted_cache", "refracted_record",
           "refract_into", "spread_covariance", "spread_to_h", "refracted_lobe_dg",
           "refracted_lobe_terms", "refracted_ms_weight", "refracted_cap", "refracted_cap_top",
           "refracted_cap_deep", "REFR_CAP_SIZE", "refracted_deeper_brdf",
           "refracted_brdf", "refracted_cap_table", "refracted_cap_top_table",
           "refracted_cap_cosines", "refracted_cap_directions", "refracted_curvature_bound",
           "refracted_neighbour_max", "REFR_MS_SIZE", "refracted_ms_node",
           "refracted_balance", "refracted_ms_table", "refracted_lobe_energies",
           "refracted_lobe_moments"]

_H = header_defines("refracted.h")
REFR_NODES = _H["REFR_NODES"]
REFR_T, REFR_G, REFR_TMED, REFR_R = _H["REFR_T"], _H["REFR_G"], _H["REFR_TMED"], _H["REFR_R"]
REFR_P, REFR_Q, REFR_KPAR, REFR_KPERP = _H["REFR_P"], _H["REFR_Q"], _H["REFR_KPAR"], \
    _H["REFR_KPERP"]
REFR_ISO, REFR_RECORD = _H["REFR_ISO"], _H["REFR_RECORD"]
REFR_MS_NODES, REFR_MS_LATTICE, REFR_MS_RULE = _H["REFR_MS_NODES"], _H["REFR_MS_LATTICE"], \
    _H["REFR_MS_RULE"]
REFR_MS_RECORD, REFR_BALANCE_ITERATIONS = _H["REFR_MS_RECORD"], _H["REFR_BALANCE_ITERATIONS"]
REFR_MS_MU_MIN = _H["REFR_MS_MU_MIN"]
REFR_CAP_LATTICE, REFR_CAP_TOP_LATTICE = _H["REFR_CAP_LATTICE"], _H["REFR_CAP_TOP_LATTICE"]
REFR_CAP_MU_MIN = _H["REFR_CAP_MU_MIN"]
#: reals of the weight table at the start of the ms buffer (the cap table follows)
REFR_MS_SIZE = REFR_MS_NODES * MAX_INTERFACES * REFR_MS_RECORD
REFR_ALPHA_MIN, REFR_ALPHA_MAX = _H["REFR_ALPHA_MIN"], _H["REFR_ALPHA_MAX"]
REFR_MATCHED, REFR_KAPPA_MAX = _H["REFR_MATCHED"], _H["REFR_KAPPA_MAX"]


def refracted_interfaces(layers):
    """Row indices of the interfaces (not media) of a packed stack, top first."""
    layers = np.asarray(layers, np.float64)
    return [i for i in range(layers.shape[0]) if int(layers[i, LAYER_KIND]) != LAYER_KIND_MEDIUM]


def interface_row(layers, n_layers, k):
    """Row of the packed stack that holds interface k (interfaces counted from the top,
    media skipped); n_layers when there is none."""
    rows = refracted_interfaces(np.asarray(layers)[:n_layers])
    return rows[k] if k < len(rows) else n_layers


def medium_ior_above(layers, n_layers, k):
    """Absolute IOR (channel mean; dielectrics have one) of the medium above interface k:
    1 (air) for k = 0, else that of the dielectric interface k − 1."""
    if k == 0:
        return 1.0
    return float(np.mean(layer_eta(np.asarray(layers)[interface_row(layers, n_layers, k - 1)])))


def region_transmittance(layers, k, mu):
    """(..., 3) transmittance at cosine μ (...) of the media between interface k − 1 and
    interface k (one crossing), 1 where there are none."""
    layers = np.asarray(layers, np.float64)
    idx = refracted_interfaces(layers)
    mu = np.asarray(mu, np.float64)
    tau = np.ones(mu.shape + (3,))
    for i in range(idx[k - 1] + 1 if k > 0 else 0, idx[k]):
        layer = layers[i]
        tau = tau * medium_transmittance(layer[LAYER_THICKNESS], layer_sigma_a(layer),
                                         layer[LAYER_SIGMA_S], np.maximum(mu, MU_MIN))
    return tau


def _own_h_mean(layer):
    """h⁻¹ of the mean of the two principal h-variances of an interface's own roughness."""
    return variance_to_roughness(0.5 * (roughness_to_variance(layer[LAYER_ALPHA_X])
                                        + roughness_to_variance(layer[LAYER_ALPHA_Y])))


def lut_cosine(mu, eta):
    """The fgt / spread LUT's cosine coordinate of a crossing met at cosine μ with relative
    IOR η (brdfgen.lut.bake.exit_incident_cosine): μ itself for η ≥ 1, the transmitted
    direction's cosine sqrt(1 − (1 − μ²)/η²) for η < 1 (0 beyond the critical angle)."""
    mu = np.asarray(mu, np.float64)
    if eta >= 1.0:
        return mu
    return np.sqrt(np.maximum(1.0 - (1.0 - mu * mu) / (eta * eta), 0.0))


def interface_energies(mu, eta, k, alpha, conductor, options, lut_fgd, lut_fgt):
    """(R, T) (..., 3) of an interface met at cosine μ (...) with relative (η, κ) (3,) and
    roughness α (...): exact Fresnel at μ (energy "fresnel"), or the FGD LUT (conductor)
    and the fgt LUT (dielectric: reflected and transmitted energy, either side).  A
    dielectric of relative IOR within REFR_MATCHED of 1 is no interface: (0, 1)."""
    mu = np.asarray(mu, np.float64)
    eta, k = np.asarray(eta, np.float64), np.asarray(k, np.float64)
    ones = np.ones(mu.shape + (3,))
    if conductor:
        if (options & OPT_ENERGY_MASK) == OPT_ENERGY_FRESNEL:
            return interface_fresnel_rgb(mu, eta, k), 0.0 * ones
        return np.minimum(lut_lookup4(lut_fgd, mu[..., None], np.asarray(alpha)[..., None],
                                      eta, k), 1.0), 0.0 * ones
    eta_s = float(np.mean(eta))
    if abs(eta_s - 1.0) < REFR_MATCHED:
        return 0.0 * ones, ones
    if (options & OPT_ENERGY_MASK) == OPT_ENERGY_FRESNEL:
        r = interface_fresnel_rgb(mu, eta, k)
        return r, 1.0 - r
    x = lut_cosine(mu, eta_s)
    r = lut_lookup3(lut_channel(lut_fgt, 0), x, alpha, eta_s)
    t = lut_lookup3(lut_channel(lut_fgt, 1), x, alpha, eta_s)
    r = np.clip(r, 0.0, 1.0)
    t = np.clip(t, 0.0, 1.0 - r)
    return r[..., None] * ones, t[..., None] * ones


def spread_ratios(mu, mu_t, eta, alpha, options, lut_spread):
    """(κ∥, κ⊥) (...) of a dielectric crossing met at cosine μ, refracted cosine μ_t:
    the spread LUT's ratios down at μ and up at μ_t, root-mean-squared (the two crossings
    of a pair average to the same value either way round, which keeps f reciprocal),
    at most REFR_KAPPA_MAX (s_mode "measured"; "measured_rms": their root mean square on
    both axes); or Belcour's s on both axes (s_mode "angular": the paper's
    ½|η μ_t − μ|/(η μ_t), "normal": the reference code's ½|η − 1|/η)."""
    mu, mu_t = np.asarray(mu, np.float64), np.asarray(mu_t, np.float64)
    if abs(eta - 1.0) < REFR_MATCHED:
        z = np.zeros(mu.shape)
        return z, z
    if options & OPT_S_MEASURED:
        x_dn, x_up = lut_cosine(mu, eta), lut_cosine(mu_t, 1.0 / eta)
        down = [lut_lookup3(lut_channel(lut_spread, c), x_dn, alpha, eta) for c in (0, 1)]
        up = [lut_lookup3(lut_channel(lut_spread, c), x_up, alpha, 1.0 / eta) for c in (0, 1)]
        kp = np.sqrt(0.5 * (down[0] ** 2 + up[0] ** 2))
        kq = np.sqrt(0.5 * (down[1] ** 2 + up[1] ** 2))
        if options & OPT_S_RMS:
            # one ratio on both axes: J = κ I turns no lobe.  Linearised, the refracted
            # direction of Walter et al. 2007 (eq. 40) moves by one scalar times the
            # normal's tangential tilt δm (the rest of the change is along the normal), the
            # same along and across the plane of incidence; an anisotropic J tilts the
            # thin axis of a coat smooth along y, where the walks keep the exit lobe at
            # h_y = 0 (docs/accuracy.md "The spread's Jacobian")
            kp = kq = np.sqrt(0.5 * (kp * kp + kq * kq))
        return np.minimum(kp, REFR_KAPPA_MAX), np.minimum(kq, REFR_KAPPA_MAX)
    if options & OPT_S_ANGULAR:
        s = 0.5 * np.abs(eta * mu_t - mu) / (eta * mu_t)
    else:
        s = np.full(mu.shape, 0.5 * abs(eta - 1.0) / eta)
    return s, s


def refracted_walk(layers, mu0, options, lut_fgd, lut_fgt, lut_spread):
    """The direction records (N, MAX_INTERFACES, REFR_RECORD) of outer cosines μ0 (N,):
    per interface slot k, t (3), g (3), the media transmittance directly above it (3), its
    reflected energy r (3), p_k, and for a dielectric the crossing's q_k, κ∥, κ⊥, and the
    scattering media's isotropic spread (REFR_* offsets; kernels/refracted.h).

    The central path of μ0 is followed down through the stack (Snell, μ ≥ MU_MIN):
    T↓ (outside view) and T↑ (inside view at the refracted cosine) of every dielectric and
    the media transmittances, added as Belcour 2018's adding-doubling on energies
    (T↓ ← T↓ t↓/d, T↑ ← T↑ t↑/d, R↑ ← r↑ + t↑ R↑ t↓/d, d = 1 − R↑ r↓).  Each interface
    is met at the roughness its own α and the spread above add up to (the isotropic mean)."""
    layers = np.asarray(layers, np.float64)
    mu = np.maximum(np.asarray(mu0, np.float64).ravel(), MU_MIN)
    n = mu.size
    rec = np.zeros((n, MAX_INTERFACES, REFR_RECORD))
    t_dn, t_up, r_up, t_med = np.ones((n, 3)), np.ones((n, 3)), np.zeros((n, 3)), np.ones((n, 3))
    n_above = 1.0
    spread_tr = np.zeros(n)      # trace of the spread above, invariant units
    spread_iso = np.zeros(n)     # the isotropic part of it (scattering media)
    slot = 0
    for layer in layers:
        kind = int(layer[LAYER_KIND])
        if kind == LAYER_KIND_MEDIUM:
            tau = medium_transmittance(layer[LAYER_THICKNESS], layer_sigma_a(layer),
                                       layer[LAYER_SIGMA_S], mu)
            t_dn, t_up, t_med, r_up = t_dn * tau, t_up * tau, t_med * tau, r_up * tau * tau
            if layer[LAYER_SIGMA_S] > 0.0:
                # forward scattering spreads like a reflection of roughness h⁻¹(σ_HG)
                a = variance_to_roughness(hg_variance(layer[LAYER_HG_G]))
                iso = (2.0 * a * mu * n_above) ** 2
                spread_iso = spread_iso + iso
                spread_tr = spread_tr + 2.0 * iso
            continue
        conductor = kind == LAYER_KIND_CONDUCTOR
        eta, kk = layer_eta(layer) / n_above, layer_k(layer) / n_above
        eta_s = float(np.mean(eta))
        ax, ay = layer[LAYER_ALPHA_X], layer[LAYER_ALPHA_Y]
        p = 1.0 / (2.0 * mu * n_above) ** 2
        # the roughness the beam meets: own h-variance plus the spread above (isotropic)
        spread_h = roughness_to_variance(np.sqrt(0.5 * spread_tr * p))
        own_h = 0.5 * (roughness_to_variance(ax) + roughness_to_variance(ay))
        alpha_eff = variance_to_roughness(spread_h + own_h)
        r, t = interface_energies(mu, eta, kk, alpha_eff, conductor, options, lut_fgd,
                                  lut_fgt)
        t_sym = np.sqrt(t_dn * np.minimum(t_up, t_dn))
        r_eff = np.minimum(r_up, 1.0 - t_sym)
        d_g = 1.0 - r * r_eff
        g = np.where(d_g > 0.0, 1.0 / np.where(d_g > 0.0, d_g, 1.0), 1.0)
        rec[:, slot, REFR_T:REFR_T + 3] = t_sym
        rec[:, slot, REFR_G:REFR_G + 3] = g
        rec[:, slot, REFR_TMED:REFR_TMED + 3] = t_med
        rec[:, slot, REFR_R:REFR_R + 3] = r
        rec[:, slot, REFR_P] = p
        rec[:, slot, REFR_ISO] = spread_iso * p
        if conductor:
            break
        cos2_t_eta2 = eta_s * eta_s - 1.0 + mu * mu
        mu_t = np.where(cos2_t_eta2 > 0.0, np.sqrt(np.maximum(cos2_t_eta2, 0.0)) / eta_s, 1.0)
        a_own = _own_h_mean(layer)
        r_in, t_in = interface_energies(mu_t, 1.0 / eta, 0.0 * kk, np.full(n, a_own), False,
                                        options, lut_fgd, lut_fgt)
        d = 1.0 - r_up * r
        d = np.where(d > 0.0, d, 1.0)
        t_dn, t_up = t_dn * t / d, t_up * t_in / d
        r_up = r_in + t_in * r_up * t / d
        t_med = np.ones((n, 3))
        a_c = np.sqrt(0.5 * (ax * ax + ay * ay))
        kp, kq = spread_ratios(mu, mu_t, eta_s, np.full(n, a_c), options, lut_spread)
        q = (2.0 * mu_t * n_above * eta_s) ** 2
        rec[:, slot, REFR_Q] = q
        rec[:, slot, REFR_KPAR] = kp
        rec[:, slot, REFR_KPERP] = kq
        spread_tr = spread_tr + q * 0.5 * (kp * kp + kq * kq) * (ax * ax + ay * ay)
        n_above = float(layer[LAYER_ETA])
        mu = np.maximum(mu_t, MU_MIN)
        slot += 1
    return rec


def refracted_cache(layers, options, lut_fgd, lut_fgt, lut_spread, nodes=REFR_NODES):
    """The direction cache (nodes, MAX_INTERFACES, REFR_RECORD): refracted_walk at
    μ_j = j / (nodes − 1)."""
    return refracted_walk(layers, np.arange(nodes) / (nodes - 1), options, lut_fgd, lut_fgt,
                          lut_spread)


def refracted_record(cache, n_nodes, mu, n_slots):
    """Records (N, MAX_INTERFACES, REFR_RECORD) at cosines μ (N,): the cache's (n_nodes,
    MAX_INTERFACES, REFR_RECORD) nodes either side mixed linearly (μ clamped to [0, 1]),
    for the first n_slots interface slots (the others 0)."""
    cache = np.asarray(cache, np.float64).reshape(n_nodes, MAX_INTERFACES, REFR_RECORD)
    t = np.clip(np.asarray(mu, np.float64), 0.0, 1.0) * (n_nodes - 1)
    j = np.minimum(t.astype(np.int64), n_nodes - 2)
    w = (t - j)[:, None, None]
    out = np.zeros((t.size, MAX_INTERFACES, REFR_RECORD))
    out[:, :n_slots] = cache[j, :n_slots] + (cache[j + 1, :n_slots] - cache[j, :n_slots]) * w
    return out


def refract_into(w, n):
    """(ok, w_n): directions w (N, 3) above the surface refracted into a medium of IOR n
    under parallel interfaces (projected disc / n); ok False where n sin θ cannot be
    matched (only for n < 1) or w is at or below the horizon.  cos² θ_n = 1 − (1 − cos² θ)
    / n² is formed as ((n − 1)(n + 1) + cos² θ) / n², without the cancellation of 1 − s²
    at grazing light (n = 1 then gives w itself, to the last bit)."""
    w = np.asarray(w, np.float64)
    x, y = w[..., 0] / n, w[..., 1] / n
    z2 = ((n - 1.0) * (n + 1.0) + w[..., 2] * w[..., 2]) / (n * n)
    ok = (z2 > 0.0) & (w[..., 2] > 0.0)
    return ok, np.stack([x, y, np.sqrt(np.maximum(z2, 0.0))], -1)


def spread_covariance(rec, layers, n_layers, k, w):
    """S (N, 3): the spread the rough interfaces above interface k add to it along
    directions w (N, 3) with records rec (N, MAX_INTERFACES, REFR_RECORD), as a roughness²
    covariance (a, b, c) at interface k: Σ_{j<k} p_k q_j J_j Σ_j J_j + iso_k I, with
    Σ_j = R diag(α_x², α_y²) Rᵀ the crossing's slope covariance and J_j = P(φ) diag(κ∥,
    κ⊥) P(φ)ᵀ turning its in-plane and across-plane ratios to the direction's azimuth φ."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    w = np.asarray(w, np.float64)
    r2 = w[:, 0] ** 2 + w[:, 1] ** 2
    inv = np.where(r2 > 0.0, 1.0 / np.sqrt(np.where(r2 > 0.0, r2, 1.0)), 0.0)
    cp, sp = np.where(r2 > 0.0, w[:, 0] * inv, 1.0), w[:, 1] * inv
    idx = refracted_interfaces(layers)
    a = rec[:, k, REFR_ISO].copy()
    b = np.zeros(w.shape[0])
    c = rec[:, k, REFR_ISO].copy()
    for j in range(k):
        layer = layers[idx[j]]
        ax, ay = layer[LAYER_ALPHA_X], layer[LAYER_ALPHA_Y]
        s_a, s_b, s_c = cov_rotated_diag(ax * ax, ay * ay, layer[LAYER_COS_PHI],
                                         layer[LAYER_SIN_PHI])
        kp, kq = rec[:, j, REFR_KPAR], rec[:, j, REFR_KPERP]
        j11 = kp * cp * cp + kq * sp * sp
        j12 = (kp - kq) * cp * sp
        j22 = kp * sp * sp + kq * cp * cp
        m11 = j11 * (j11 * s_a + j12 * s_b) + j12 * (j11 * s_b + j12 * s_c)
        m12 = j11 * (j12 * s_a + j22 * s_b) + j12 * (j12 * s_b + j22 * s_c)
        m22 = j12 * (j12 * s_a + j22 * s_b) + j22 * (j12 * s_b + j22 * s_c)
        f = rec[:, k, REFR_P] * rec[:, j, REFR_Q]
        a, b, c = a + f * m11, b + f * m12, c + f * m22
    return np.stack([a, b, c], -1)


def spread_to_h(s):
    """A roughness² covariance (N, 3) as an h-space covariance: h(√λ) along each of its
    principal axes (Belcour 2018's h, in which the model adds spreads)."""
    l1, l2, c, sn = cov_principal(s)
    return cov_rotated_diag(roughness_to_variance(np.sqrt(l1)),
                            roughness_to_variance(np.sqrt(l2)), c, sn)


def refracted_lobe_dg(wi_k, wo_k, cov_h, scale):
    """D G2 / (4 cos cos) (N,) and the half vector of the GGX lobe with h-space covariance
    scale · cov_h (N, 3), α clamped to [REFR_ALPHA_MIN, REFR_ALPHA_MAX] (brdfgen's own
    α range, conventions.py), at refracted directions."""
    l1, l2, c, s = cov_principal(np.asarray(cov_h) * scale)
    au = np.clip(variance_to_roughness(l1), REFR_ALPHA_MIN, REFR_ALPHA_MAX)
    av = np.clip(variance_to_roughness(l2), REFR_ALPHA_MIN, REFR_ALPHA_MAX)
    dg, _ = microfacet_reflection_dg(to_layer_frame(wi_k, c, s), to_layer_frame(wo_k, c, s),
                                     au, av)
    return dg


def refracted_lobe_terms(wi, wo, layers, n_layers, k, rec_i, rec_o):
    """(ok, wi_k, wo_k, F (N, 3), cov_h (N, 3), n_k) of interface k for pairs (wi, wo):
    the refracted directions, the interface's Fresnel at their half vector (relative to
    the medium above), and Σ = own + spread(wi) + spread(wo) in h-space."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    layer = layers[interface_row(layers, n_layers, k)]
    n_k = medium_ior_above(layers, n_layers, k)
    ok_i, wi_k = refract_into(wi, n_k)
    ok_o, wo_k = refract_into(wo, n_k)
    own = cov_rotated_diag(roughness_to_variance(layer[LAYER_ALPHA_X]),
                           roughness_to_variance(layer[LAYER_ALPHA_Y]), layer[LAYER_COS_PHI],
                           layer[LAYER_SIN_PHI])
    cov_h = own + spread_to_h(spread_covariance(rec_i, layers, layers.shape[0], k, wi)) \
        + spread_to_h(spread_covariance(rec_o, layers, layers.shape[0], k, wo))
    f = interface_fresnel_rgb(dot(wi_k, half_vector(wi_k, wo_k)), layer_eta(layer) / n_k,
                              layer_k(layer) / n_k)
    return ok_i & ok_o, wi_k, wo_k, f, cov_h, n_k


def refracted_ms_weight(ms, mu, k):
    """(b, a) (N, 3) each: the balanced weights of interface slot k in the weight table ms
    (REFR_MS_NODES, MAX_INTERFACES, REFR_MS_RECORD) at cosines μ (N,), linear in μ."""
    ms = np.asarray(ms, np.float64).ravel()[:REFR_MS_SIZE].reshape(
        REFR_MS_NODES, MAX_INTERFACES, REFR_MS_RECORD)
    t = np.clip(np.asarray(mu, np.float64), 0.0, 1.0) * (REFR_MS_NODES - 1)
    j = np.minimum(t.astype(np.int64), REFR_MS_NODES - 2)
    w = (t - j)[:, None]
    v = ms[j, k] + (ms[j + 1, k] - ms[j, k]) * w
    return v[:, 0:3], v[:, 3:6]


def refracted_cap_top(ms, w):
    """The bound on the top lobe's directional albedo A_top (N, 3) at directions w (N, 3)
    from the cap table after the weight table in ms (energy_cap.energy_cap_top)."""
    return energy_cap_top(np.asarray(ms, np.float64).ravel()[REFR_MS_SIZE:], w)


def refracted_cap_deep(ms, w):
    """The bound on the deeper lobes' directional albedo A_deep (N, 3) at directions w
    (N, 3) from the cap table (energy_cap.energy_cap_lobes)."""
    return energy_cap_lobes(np.asarray(ms, np.float64).ravel()[REFR_MS_SIZE:], w)


def refracted_cap(ms, w):
    """The energy cap c(w) (N, 3) at directions w (N, 3): min(1, max(0, 1 − A_top) /
    A_deep) from the bounds refracted_cap_top and refracted_cap_deep (energy_cap.energy_cap);
    1 where ms holds no cap table."""
    ms = np.asarray(ms, np.float64).ravel()
    w = np.asarray(w, np.float64)
    if ms.size == REFR_MS_SIZE:
        return np.ones(w.shape[:-1] + (3,))
    return energy_cap(ms[REFR_MS_SIZE:], w)


def refracted_deeper_brdf(wi, wo, layers, n_layers, cache, n_nodes, ms, options):
    """The deeper interfaces' part of f(wi, wo) (N, 3): for every interface k ≥ 1 its
    first-order lobe b(μi) b(μo) t(wi) t(wo) F D G2 / (4 cos cos n_k²) at the refracted
    directions and (OPT_TRAPPED) its trapped-light lobe a(μi) a(μo) t t F D₂ G2₂ / (…)
    of twice the h-space covariance; b, a from the weight table (refracted_ms_table);
    all times min(c(wi), c(wo)) (refracted_cap; the directional albedo is then at most
    A_top + c(wi) A_deep(wi) ≤ 1 and f stays reciprocal); 0 below the horizon."""
    wi, wo = np.asarray(wi, np.float64), np.asarray(wo, np.float64)
    layers = np.asarray(layers, np.float64)[:n_layers]
    above = (wi[..., 2] > 0.0) & (wo[..., 2] > 0.0)
    f = np.zeros(np.broadcast_shapes(wi.shape, wo.shape))
    n_if = len(refracted_interfaces(layers))
    if n_if < 2:
        return np.where(above[..., None], f, 0.0)
    rec_i = refracted_record(cache, n_nodes, wi[:, 2], n_if)
    rec_o = refracted_record(cache, n_nodes, wo[:, 2], n_if)
    for k in range(1, n_if):
        b_i, a_i = refracted_ms_weight(ms, wi[:, 2], k)
        b_o, a_o = refracted_ms_weight(ms, wo[:, 2], k)
        ok, wi_k, wo_k, fr, cov_h, n_k = refracted_lobe_terms(wi, wo, layers, n_layers, k,
                                                              rec_i, rec_o)
        t = rec_i[:, k, REFR_T:REFR_T + 3] * rec_o[:, k, REFR_T:REFR_T + 3] / (n_k * n_k)
        lobe = b_i * b_o * t * fr * refracted_lobe_dg(wi_k, wo_k, cov_h, 1.0)[:, None]
        if options & OPT_TRAPPED:
            lobe = lobe + a_i * a_o * t * fr \
                * refracted_lobe_dg(wi_k, wo_k, cov_h, 2.0)[:, None]
        f = f + np.where(ok[:, None], lobe, 0.0)
    f = f * np.minimum(refracted_cap(ms, wi), refracted_cap(ms, wo))
    return np.where(above[..., None], f, 0.0)


def refracted_brdf(wi, wo, layers, n_layers, cache, n_nodes, ms, options):
    """f(wi, wo) (N, 3): the exact top interface plus the deeper lobes
    (refracted_deeper_brdf)."""
    wi, wo = np.asarray(wi, np.float64), np.asarray(wo, np.float64)
    layers = np.asarray(layers, np.float64)[:n_layers]
    above = (wi[..., 2] > 0.0) & (wo[..., 2] > 0.0)
    f = top_interface_brdf(wi, wo, layers) \
        + refracted_deeper_brdf(wi, wo, layers, n_layers, cache, n_nodes, ms, options)
    return np.where(above[..., None], f, 0.0)


def _lattice(n):
    t = (np.arange(n) + 0.5) / n
    u1, u2 = np.meshgrid(t, t, indexing="ij")
    return u1.ravel(), u2.ravel()


def _lobe_lattice(wi_k, cov_h, scale, n):
    """Reflections (M, 3) of an n × n midpoint lattice of visible normals of the GGX lobe
    of h-space covariance scale · cov_h (3,) lit from wi_k (3,), their solid-angle pdf
    D_wi(m) / (4 wi·m) (Heitz 2014 eq. 2, the reflection Jacobian), and the single-lobe
    weight G2/G1 of each; for wi_k, cov_h (K, 3): (K, M, 3), (K, M), (K, M)."""
    from .microfacet_ggx import smith_g1, smith_g2
    single = np.ndim(wi_k) == 1
    wk = np.atleast_2d(np.asarray(wi_k, np.float64))
    l1, l2, c, s = cov_principal(np.atleast_2d(np.asarray(cov_h, np.float64)) * scale)
    au = np.clip(variance_to_roughness(l1), ALPHA_MIN, ALPHA_MAX)
    av = np.clip(variance_to_roughness(l2), ALPHA_MIN, ALPHA_MAX)
    wl = to_layer_frame(wk, c, s)
    u1, u2 = _lattice(n)
    wb = np.broadcast_to(wl[:, None, :], (wl.shape[0], u1.size, 3))
    a_u, a_v = au[:, None], av[:, None]
    m = sample_ggx_vndf(wb, a_u, a_v, u1[None], u2[None])
    wo_l = reflect(wb, m)
    with np.errstate(divide="ignore", invalid="ignore"):
        pdf = ggx_vndf_pdf(wb, m, a_u, a_v) / (4.0 * dot(wb, m))
        g21 = smith_g2(wb, wo_l, a_u, a_v) / smith_g1(wl, au, av)[:, None]
    up = wo_l[..., 2] > 0.0
    out = (from_layer_frame(wo_l, c[:, None], s[:, None]),
           np.where(np.isfinite(pdf) & up, pdf, 0.0), np.where(np.isfinite(g21) & up, g21, 0.0))
    return tuple(x[0] for x in out) if single else out


def _inner_albedo(mu, layer, n_k, options, lut_fgd, lut_fgt):
    """Reflected energy (…, 3) of interface k's own roughness at inner cosines μ."""
    eta, kk = layer_eta(layer) / n_k, layer_k(layer) / n_k
    r, _ = interface_energies(mu, eta, kk, np.full(np.shape(mu), _own_h_mean(layer)),
                              int(layer[LAYER_KIND]) == LAYER_KIND_CONDUCTOR, options,
                              lut_fgd, lut_fgt)
    return r


def _hat(mu, nodes):
    """Weights (M, nodes) of the linear interpolation in μ on nodes j / (nodes − 1)."""
    x = np.clip(np.asarray(mu, np.float64), 0.0, 1.0) * (nodes - 1)
    return np.maximum(0.0, 1.0 - np.abs(x[:, None] - np.arange(nodes)[None, :]))


def refracted_ms_node(layers, cache, options, lut_fgd, lut_fgt, mu, k, nodes=REFR_MS_NODES):
    """The energies and couplings of interface k at outer cosine μ (φ = 0) from which the
    weight table balances its lobes: (E1 (3,), M1 (nodes, 3), E2 (3,), M2 (nodes, 3)).

    M1[l] = ∫ t(wi) t(wo) F D G2 / (4 cos cos n_k²) cos θo hat_l(μo) dωo: the energy the
    first-order lobe with unit weights sends to the cosines of node l; E1 its target,
    the same integral with the exit's in-lobe round trips g(wo) instead of hat_l (the light
    the stack above reflects back down at wo returns along wo, Σ g = 1/(1 − r R↑)); both on
    a REFR_MS_LATTICE² lattice of visible normals of the lobe at its specular covariance
    (own + 2 spread(wi)) over the directions that leave the escape cone.  M2 and E2 for the
    trapped-light lobe (2Σ): E2 = t(wi) · trapped · X, trapped = E[F G2/G1 τ · 1(beyond
    the escape cone)] the first bounce's light that the stack above reflects totally (τ
    the media between; the in-cone reflection is g's), re-emitted after diffuse round
    trips, X = q P / (1 − q (1 − P)),
    q = r̄ τ̄², from the inner-hemisphere averages (REFR_MS_RULE-point midpoint rule in the
    inner cosine) of the escaping share P = t/τ, of τ and of the interface's r̄."""
    layers = np.asarray(layers, np.float64)
    layer = layers[refracted_interfaces(layers)[k]]
    n_k = medium_ior_above(layers, layers.shape[0], k)
    n_if = len(refracted_interfaces(layers))
    wi = np.array([[np.sqrt(max(1.0 - mu * mu, 0.0)), 0.0, mu]])
    rec_i = refracted_record(cache, cache.shape[0], wi[:, 2], n_if)
    _, wi_k = refract_into(wi, n_k)
    own = cov_rotated_diag(roughness_to_variance(layer[LAYER_ALPHA_X]),
                           roughness_to_variance(layer[LAYER_ALPHA_Y]), layer[LAYER_COS_PHI],
                           layer[LAYER_SIN_PHI])
    cov0 = (own + 2.0 * spread_to_h(spread_covariance(rec_i, layers, layers.shape[0], k, wi)))[0]
    n = REFR_MS_LATTICE
    t_i = rec_i[0, k, REFR_T:REFR_T + 3]
    out = []
    for scale in (1.0, 2.0):
        wo_k, pdf, g21 = _lobe_lattice(wi_k[0], cov0, scale, n)
        x2 = (wo_k[:, 0] ** 2 + wo_k[:, 1] ** 2) * n_k * n_k
        esc = (pdf > 0.0) & (x2 < 1.0)
        wo = np.stack([wo_k[:, 0] * n_k, wo_k[:, 1] * n_k, np.sqrt(np.maximum(1.0 - x2, 0.0))],
                      -1)
        rec_o = refracted_record(cache, cache.shape[0], wo[:, 2], n_if)
        _, _, _, fr, cov_h, _ = refracted_lobe_terms(np.broadcast_to(wi, wo.shape), wo, layers,
                                                     layers.shape[0], k, np.broadcast_to(rec_i, rec_o.shape),
                                                     rec_o)
        dg = refracted_lobe_dg(np.broadcast_to(wi_k, wo_k.shape), wo_k, cov_h, scale)
        with np.errstate(divide="ignore", invalid="ignore"):
            e = t_i * rec_o[:, k, REFR_T:REFR_T + 3] * fr * (dg * wo_k[:, 2] / pdf)[:, None]
        e = np.where(esc[:, None] & np.isfinite(e), e, 0.0) / (n * n)
        couple = np.einsum("sc,sl->lc", e, _hat(wo[:, 2], nodes))
        if scale == 1.0:
            e1 = np.sum(e * rec_o[:, k, REFR_G:REFR_G + 3], 0)
            f_h = interface_fresnel_rgb(dot(np.broadcast_to(wi_k, wo_k.shape),
                                            half_vector(np.broadcast_to(wi_k, wo_k.shape),
                                                        wo_k)),
                                        layer_eta(layer) / n_k, layer_k(layer) / n_k)
            tau_o = region_transmittance(layers, k, wo_k[:, 2])
            outside = (pdf > 0.0) & (x2 >= 1.0)
            trapped = np.sum(np.where(outside[:, None], f_h * g21[:, None] * tau_o, 0.0),
                             0) / (n * n)
            out += [e1, couple]
        else:
            out += [couple]
    e1, m1, m2 = out
    m = REFR_MS_RULE
    mu_in = (np.arange(m) + 0.5) / m
    s_out2 = n_k * n_k * (1.0 - mu_in * mu_in)
    escape = s_out2 < 1.0
    rec_e = refracted_record(cache, cache.shape[0], np.sqrt(np.maximum(1.0 - s_out2, 0.0)), n_if)
    share = np.where(escape[:, None], rec_e[:, k, REFR_T:REFR_T + 3]
                     / np.maximum(rec_e[:, k, REFR_TMED:REFR_TMED + 3], 1e-300), 0.0)
    wts = (2.0 * mu_in / m)[:, None]
    p_bar = np.sum(share * wts, 0)
    tau_bar = np.sum(region_transmittance(layers, k, mu_in) * wts, 0)
    r_bar = np.sum(_inner_albedo(mu_in, layer, n_k, options, lut_fgd, lut_fgt) * wts, 0)
    q = r_bar * tau_bar * tau_bar
    den = 1.0 - q * (1.0 - p_bar)
    x = np.where(den > 0.0, q * p_bar / np.where(den > 0.0, den, 1.0), 0.0)
    e2 = t_i * trapped * x if options & OPT_TRAPPED else np.zeros(3)
    return e1, m1, e2, m2


def refracted_balance(energy, couple, iterations=REFR_BALANCE_ITERATIONS):
    """Weights w (nodes, 3) ≥ 0 with w_j Σ_l couple[j, l] w_l = energy[j] per channel: the
    separable weight w(μi) w(μo) whose lobe has, at every node's cosine, the target energy
    (symmetric Sinkhorn scaling, w ← sqrt(w E / (C w)), from w = 1); 0 where the target or
    the coupling is 0."""
    w = np.ones(energy.shape)
    for _ in range(iterations):
        cw = np.einsum("jlc,lc->jc", couple, w)
        ok = (cw > 0.0) & (energy > 0.0)
        w = np.where(ok, np.sqrt(w * energy / np.where(ok, cw, 1.0)), 0.0)
    return w


def refracted_ms_table(layers, n_layers, cache, options, lut_fgd, lut_fgt,
                       nodes=REFR_MS_NODES):
    """The weight table (nodes, MAX_INTERFACES, REFR_MS_RECORD): per deeper interface the
    balanced first-order weights b (3) and trapped-light weights a (3) at μ_j = j /
    (nodes − 1) (refracted_ms_node's targets, refracted_balance; the first node evaluated
    at REFR_MS_MU_MIN, exactly grazing light entering nothing); slot 0 unused."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    out = np.zeros((nodes, MAX_INTERFACES, REFR_MS_RECORD))
    for k in range(1, len(refracted_interfaces(layers))):
        e1, m1, e2, m2 = (np.array(x) for x in zip(*[
            refracted_ms_node(layers, cache, options, lut_fgd, lut_fgt,
                              max(j / (nodes - 1), REFR_MS_MU_MIN), k, nodes)
            for j in range(nodes)]))
        out[:, k, 0:3] = refracted_balance(e1, m1)
        out[:, k, 3:6] = refracted_balance(e2, m2)
    return out


def refracted_lobe_energies(layers, n_layers, cache, ms, options, w, lattice=64):
    """The lobes the refracted model renders for incidence w (3,): (energy (K, 3) -- each
    lobe's directional albedo ∫ f_k cos θo dωo, the top interface's exact one for k = 0 --,
    h-space covariance (K, 3) at the specular configuration, own + 2 spread(w), and the
    IOR (K,) of the medium each is rendered in), by lattice² visible normals per lobe.
    For w (D, 3) every result gets a leading axis of D directions."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    single = np.ndim(w) == 1
    w = np.atleast_2d(np.asarray(w, np.float64))
    nd, m2 = w.shape[0], lattice * lattice
    rows = refracted_interfaces(layers)
    n_if = len(rows)
    energy, covs, iors = np.zeros((nd, n_if, 3)), np.zeros((nd, n_if, 3)), np.ones(n_if)

    def own_cov(layer):
        return cov_rotated_diag(roughness_to_variance(layer[LAYER_ALPHA_X]),
                                roughness_to_variance(layer[LAYER_ALPHA_Y]),
                                layer[LAYER_COS_PHI], layer[LAYER_SIN_PHI])
    top = layers[rows[0]]
    own0 = np.broadcast_to(own_cov(top), (nd, 3))
    wo_t, pdf_t, g21 = _lobe_lattice(w, own0, 1.0, lattice)
    wb = np.broadcast_to(w[:, None, :], wo_t.shape)
    f_t = interface_fresnel_rgb(dot(wb, half_vector(wb, wo_t)), layer_eta(top), layer_k(top))
    energy[:, 0] = np.sum(f_t * g21[..., None], 1) / m2
    covs[:, 0] = own0
    if n_if >= 2:
        rec_i = refracted_record(cache, cache.shape[0], w[:, 2], n_if)
        for k in range(1, n_if):
            n_k = medium_ior_above(layers, n_layers, k)
            covs[:, k], iors[k] = _deep_lobe_covariance(layers, n_layers, rec_i, w, k), n_k
            for _, e in _deep_lobe_exits(layers, n_layers, cache, ms, options, w, k,
                                          lattice, rec_i):
                energy[:, k] += e.sum(axis=1) / m2
    if single:
        return energy[0], covs[0], iors
    return energy, covs, iors


#: safety factor on the curvature margin of the cap's bounds (refracted_curvature_bound)
REFR_CAP_CURVATURE_SAFETY = 2.0


def refracted_neighbour_max(table):
    """Each node (M, P, 3) of a table replaced by the largest of it and its neighbours
    along the second axis (clamped at its ends)."""
    p = table.shape[1]
    out = table.copy()
    for dj in (-1, 1):
        out = np.maximum(out, table[:, np.clip(np.arange(p) + dj, 0, p - 1)])
    return out


def refracted_curvature_bound(table, axis, periodic):
    """table (M, P, 3) raised so that its linear interpolation along ``axis`` stays above
    the function it samples between the nodes: where the function is concave, the chord
    of a cell falls below it by up to h² |f''| / 8 (at the cell's middle), h² f'' estimated
    by the second differences at the cell's two nodes; both nodes of a cell are raised by
    REFR_CAP_CURVATURE_SAFETY times that, a node by the largest of its cells' margins."""
    t = np.moveaxis(table, axis, 0)
    n = t.shape[0]
    if n < 3:
        return table.copy()
    if periodic:
        d2 = np.roll(t, 1, 0) - 2.0 * t + np.roll(t, -1, 0)
        cell = np.maximum(0.0, -np.minimum(d2, np.roll(d2, -1, 0))) / 8.0   # cell j, j+1
        node = np.maximum(cell, np.roll(cell, 1, 0))
    else:
        d2 = np.zeros_like(t)
        d2[1:-1] = t[:-2] - 2.0 * t[1:-1] + t[2:]
        d2[0], d2[-1] = d2[1], d2[-2]
        cell = np.maximum(0.0, -np.minimum(d2[:-1], d2[1:])) / 8.0           # n − 1 cells
        node = np.zeros_like(t)
        node[:-1] = cell
        node[1:] = np.maximum(node[1:], cell)
    return np.moveaxis(t + REFR_CAP_CURVATURE_SAFETY * node, 0, axis)


def _cap_frame(layer):
    """The top interface's frame in the cap table (REFR_CAP_FRAME reals): cos φ, sin φ,
    α_x², α_y², ln α_y and 1 / (ln α_x − ln α_y) (0 for an isotropic interface)."""
    ax, ay = (float(np.clip(layer[c], ALPHA_MIN, ALPHA_MAX)) for c in (LAYER_ALPHA_X,
                                                                        LAYER_ALPHA_Y))
    span = np.log(ax) - np.log(ay)
    return np.array([layer[LAYER_COS_PHI], layer[LAYER_SIN_PHI], ax * ax, ay * ay, np.log(ay),
                     1.0 / span if span != 0.0 else 0.0])


def refracted_cap_directions(mu, phi, c=1.0, s=0.0):
    """Unit directions (M·P, 3) at cosines mu (M,) × azimuths phi (P,) (cosine-major) in
    the frame turned by (c, s) from the surface's."""
    mu, phi = (x.ravel() for x in np.meshgrid(mu, phi, indexing="ij"))
    sn = np.sqrt(np.maximum(1.0 - mu * mu, 0.0))
    return from_layer_frame(np.stack([sn * np.cos(phi), sn * np.sin(phi), mu], -1), c, s)


def refracted_cap_cosines():
    """The cosines (REFR_CAP_MU,) of the cap tables' node rows: u_i², the first raised to
    REFR_CAP_MU_MIN."""
    return np.maximum((np.arange(REFR_CAP_MU) / (REFR_CAP_MU - 1)) ** 2, REFR_CAP_MU_MIN)


def refracted_cap_top_table(top, top_lattice=REFR_CAP_TOP_LATTICE):
    """The top interface's part of an energy cap table: its frame (_cap_frame) and the
    upper bound (REFR_CAP_MU, REFR_CAP_T, 3) of its exact lobe's directional albedo A_top
    at cos θ = u_i² and the log-roughness coordinates t_j of the azimuth in its frame
    (refracted_cap_top), each node the largest of it and its neighbours in t and raised by
    the curvature margins (refracted_curvature_bound) in u and t; by refracted_lobe_energies on
    top_lattice² visible normals.  top: the top interface's packed row (LAYER_STRIDE,).
    Shared by the refracted lobes' cap (refracted_cap_table) and the statistical lobes'
    (brdfgen/reference/statistical_cap.py): the same exact top lobe."""
    top = np.asarray(top, np.float64)[None]
    frame = _cap_frame(top[0])
    u_mu = refracted_cap_cosines()
    # A_top at the t nodes: α(φ') = exp(ln α_y + t / inv), cos² φ' from it
    n_t = REFR_CAP_T if frame[5] != 0.0 else 1
    t = np.arange(n_t) / (REFR_CAP_T - 1)
    a2 = np.exp(2.0 * (frame[4] + t / frame[5])) if frame[5] != 0.0 else frame[3:4]
    c2 = np.clip((a2 - frame[3]) / (frame[2] - frame[3]), 0.0, 1.0) if frame[5] != 0.0 \
        else np.ones(1)
    w_top = refracted_cap_directions(u_mu, np.arccos(np.sqrt(c2)), frame[0], frame[1])
    # one interface: refracted_lobe_energies reads neither a direction cache nor weights
    e_top, _, _ = refracted_lobe_energies(top, 1, None, None, 0, w_top, top_lattice)
    a_top = np.broadcast_to(e_top[:, 0].reshape(REFR_CAP_MU, n_t, 3),
                            (REFR_CAP_MU, REFR_CAP_T, 3))
    return frame, refracted_curvature_bound(refracted_neighbour_max(refracted_curvature_bound(a_top, 0, False)), 1, False)


def refracted_cap_table(layers, n_layers, cache, ms, options, lattice=REFR_CAP_LATTICE,
                        top_lattice=REFR_CAP_TOP_LATTICE):
    """The energy cap table (REFR_CAP_SIZE,): the top interface's frame (_cap_frame), then
    upper bounds of A_top (REFR_CAP_MU, REFR_CAP_T, 3) -- the exact top lobe's directional
    albedo at cos θ = u_i², the log-roughness coordinates t_j of the azimuth in its frame
    (refracted_cap_top; refracted_cap_top_table) -- and of A_deep (REFR_CAP_MU,
    REFR_CAP_PHI, 3) -- the deeper lobes' at cos θ = u_i², φ_j = π j / REFR_CAP_PHI --,
    each node the largest of it and its neighbours, so that the bilinear bounds between
    nodes stay above the albedos there.
    By refracted_lobe_energies on top_lattice² (top) and lattice² (deeper lobes) visible
    normals, ms the weight table without a cap.  The first node row is evaluated at
    cos θ = REFR_CAP_MU_MIN; an isotropic stack does not depend on φ (one azimuth is
    evaluated, and one t for an isotropic top).

    Why: the energies the deeper lobes are balanced to come from the channel-mean,
    isotropic LUTs along the central path, the top lobe is exact and anisotropic; where
    the two disagree (rough, anisotropic coats at grazing light) their sum could exceed 1
    -- the cap (refracted_cap) gives the deeper lobes no more than the light the exact top
    interface leaves (docs/accuracy.md "Energy and limits").  Why two tables and not their
    ratio: the top lobe's albedo of a strongly anisotropic coat at grazing light peaks
    within a fraction of a degree of its smooth axis (width ~ cos θ / α_x in φ'), which no
    azimuth grid resolves, while it is smooth in ln α(φ'); the deeper lobes' albedo is
    smooth in φ but follows the whole stack's frames."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    ms = np.asarray(ms, np.float64).ravel()[:REFR_MS_SIZE]
    rows = refracted_interfaces(layers)
    frame, top_bound = refracted_cap_top_table(layers[rows[0]], top_lattice)
    u_mu = refracted_cap_cosines()
    # A_deep at the (u, φ) nodes
    iso = all(layers[r, LAYER_ALPHA_X] == layers[r, LAYER_ALPHA_Y] for r in rows)
    n_phi = 1 if iso else REFR_CAP_PHI
    e, _, _ = refracted_lobe_energies(layers, n_layers, cache, ms, options,
                                      refracted_cap_directions(u_mu, np.pi * np.arange(n_phi)
                                                      / REFR_CAP_PHI), lattice)
    a_deep = np.broadcast_to(np.sum(e[:, 1:], axis=1).reshape(REFR_CAP_MU, n_phi, 3),
                             (REFR_CAP_MU, REFR_CAP_PHI, 3))
    deep_bound = refracted_curvature_bound(refracted_curvature_bound(a_deep, 0, False), 1, True)
    return np.concatenate([frame, top_bound.ravel(), deep_bound.ravel()])


def _deep_lobe_covariance(layers, n_layers, rec_i, w, k):
    """The h-space covariance (N, 3) deeper lobe k is rendered with at w's (N, 3) specular
    configuration: its interface's own plus twice the spread along w (records rec_i)."""
    layer = layers[refracted_interfaces(layers)[k]]
    own = cov_rotated_diag(roughness_to_variance(layer[LAYER_ALPHA_X]),
                           roughness_to_variance(layer[LAYER_ALPHA_Y]), layer[LAYER_COS_PHI],
                           layer[LAYER_SIN_PHI])
    return own + 2.0 * spread_to_h(spread_covariance(rec_i, layers, n_layers, k, w))


def _deep_lobe_exits(layers, n_layers, cache, ms, options, w, k, lattice, rec_i=None):
    """Per rendered lobe of deeper interface k (f1_k and, with OPT_TRAPPED, f2_k) lit from
    directions w (N, 3): (exit directions wo (N, M, 3) above the surface, weights (N, M, 3)
    f_k(w, wo) cos θo / pdf(wo)), M = lattice² visible normals of the lobe in medium k at
    w's specular configuration (the rendered covariance then varies along wo), reflected,
    refracted out (the disc scaled by n_k; directions beyond the escape cone have no wo
    and weight 0).  The weights are the terms refracted_deeper_brdf multiplies, by the
    functions it calls, so that their mean over M is the lobe's directional albedo and
    their moments its shape.  rec_i: w's direction records (computed when None)."""
    w = np.atleast_2d(np.asarray(w, np.float64))
    nd, m2 = w.shape[0], lattice * lattice
    n_if = len(refracted_interfaces(layers))
    if rec_i is None:
        rec_i = refracted_record(cache, cache.shape[0], w[:, 2], n_if)
    rep = lambda x: np.repeat(x, m2, axis=0)   # noqa: E731  per direction -> per point
    n_k = medium_ior_above(layers, n_layers, k)
    _, wi_k = refract_into(w, n_k)
    cov0 = _deep_lobe_covariance(layers, n_layers, rec_i, w, k)
    b_i, a_i = refracted_ms_weight(ms, w[:, 2], k)
    out = []
    for scale, wt_i in ((1.0, b_i), (2.0, a_i)):
        if scale == 2.0 and not options & OPT_TRAPPED:
            continue
        wo_k, pdf, _ = (x.reshape((nd * m2,) + x.shape[2:])
                        for x in _lobe_lattice(wi_k, cov0, scale, lattice))
        x2 = (wo_k[:, 0] ** 2 + wo_k[:, 1] ** 2) * n_k * n_k
        esc = (pdf > 0.0) & (x2 < 1.0)
        wo = np.stack([wo_k[:, 0] * n_k, wo_k[:, 1] * n_k,
                       np.sqrt(np.maximum(1.0 - x2, 0.0))], -1)
        rec_o = refracted_record(cache, cache.shape[0], wo[:, 2], n_if)
        b_o, a_o = refracted_ms_weight(ms, wo[:, 2], k)
        wt_o = b_o if scale == 1.0 else a_o
        _, _, _, fr, cov_h, _ = refracted_lobe_terms(rep(w), wo, layers, n_layers, k,
                                                     rep(rec_i), rec_o)
        dg = refracted_lobe_dg(rep(wi_k), wo_k, cov_h, scale)
        cap = np.minimum(refracted_cap(ms, rep(w)), refracted_cap(ms, wo))
        with np.errstate(divide="ignore", invalid="ignore"):
            e = rep(wt_i * rec_i[:, k, REFR_T:REFR_T + 3]) * wt_o \
                * rec_o[:, k, REFR_T:REFR_T + 3] * cap * fr \
                * (dg * wo_k[:, 2] / pdf)[:, None]
        e = np.where(esc[:, None] & np.isfinite(e), e, 0.0)
        out.append((wo.reshape(nd, m2, 3), e.reshape(nd, m2, 3)))
    return out


def refracted_lobe_moments(layers, n_layers, cache, ms, options, w, lattice=64):
    """The deeper lobes as they leave the surface, for incidence w (3,): (weight (K,), mean
    (K, 2), covariance (K, 2, 2)) of the exit directions' projected-disc coordinates
    (ωx, ωy) of each lobe k ≥ 1 (entries 0 for the top lobe and for lobes that carry
    nothing), weighted by the channel-mean f_k(w, wo) cos θo -- the quantity mc_lobe
    measures per depth class (docs/montecarlo.md), by lattice² visible normals per lobe
    (_deep_lobe_exits).  The lobe is rendered in medium k, but what leaves is its disc
    scaled by n_k and cut to the escape cone, weighted by the transmittance out, so its
    shape outside is not the shape of its GGX lobe in the medium (docs/accuracy.md)."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    n_if = len(refracted_interfaces(layers))
    weight, mean, cov = np.zeros(n_if), np.zeros((n_if, 2)), np.zeros((n_if, 2, 2))
    m2 = lattice * lattice
    for k in range(1, n_if):
        lobes = _deep_lobe_exits(layers, n_layers, cache, ms, options, w, k, lattice)
        wo = np.concatenate([x[0] for x, _ in lobes])
        e = np.concatenate([x[0] for _, x in lobes]) / m2
        g = np.mean(e, axis=-1)
        total = float(np.sum(g))
        if not total > 0.0:
            continue
        xy = wo[:, :2]
        mean[k] = (g[:, None] * xy).sum(0) / total
        d = xy - mean[k]
        cov[k] = (g[:, None, None] * d[:, :, None] * d[:, None, :]).sum(0) / total
        weight[k] = total
    return weight, mean, cov
