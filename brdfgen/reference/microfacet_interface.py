"""Twin of ``kernels/microfacet_interface.h``: one rough interface as a BSDF.

f in 1/sr without the cosine; wi toward the light, wo toward the viewer, both in the
layer's own frame.  Walter et al. 2007 for the transmission BTDF (eq. 21).
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from .frame import dot, half_vector, to_layer_frame
from .fresnel import fresnel_conductor, fresnel_dielectric
from .microfacet_ggx import ggx_d, smith_g2_over_cos

__all__ = ["microfacet_reflection_dg_xyz", "microfacet_reflection_dg",
           "microfacet_reflection_brdf", "dielectric_btdf", "fresnel_case",
           "interface_fresnel_rgb_case", "interface_fresnel_rgb", "interface_reflection_rgb_xyz",
           "interface_reflection_rgb", "FRESNEL_CASE_DIELECTRIC", "FRESNEL_CASE_CONDUCTOR",
           "FRESNEL_CASE_DIELECTRIC_RGB"]

_H = header_defines("microfacet_interface.h")
#: The cases of interface_fresnel_rgb (microfacet_interface.h FRESNEL_CASE_*).
FRESNEL_CASE_DIELECTRIC = _H["FRESNEL_CASE_DIELECTRIC"]
FRESNEL_CASE_CONDUCTOR = _H["FRESNEL_CASE_CONDUCTOR"]
FRESNEL_CASE_DIELECTRIC_RGB = _H["FRESNEL_CASE_DIELECTRIC_RGB"]


def microfacet_reflection_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_x, alpha_y,
                                 cos_phi, sin_phi):
    """D G2 / (4 cos θi cos θo) for directions and their unit half vector given by
    components in a frame in which the GGX axes are turned by φ (cos_phi, sin_phi) about
    z; 0 unless both directions and the half vector are above the horizon."""
    wi = np.stack(np.broadcast_arrays(xi, yi, zi), -1).astype(np.float64)
    wo = np.stack(np.broadcast_arrays(xo, yo, zo), -1).astype(np.float64)
    wm = np.stack(np.broadcast_arrays(hx, hy, hz), -1).astype(np.float64)
    ok = (wi[..., 2] > 0.0) & (wo[..., 2] > 0.0) & (wm[..., 2] > 0.0)
    dg = 0.25 * ggx_d(to_layer_frame(wm, cos_phi, sin_phi), alpha_x, alpha_y) \
        * smith_g2_over_cos(to_layer_frame(wi, cos_phi, sin_phi),
                            to_layer_frame(wo, cos_phi, sin_phi), alpha_x, alpha_y)
    return np.where(ok, dg, 0.0)


def microfacet_reflection_dg(wi, wo, alpha_x, alpha_y):
    """D(wm) G2(wi, wo) / (4 cos θi cos θo) and the half vector wm, as ``(dg, wm)``.

    dg is 0 unless both directions are strictly above the horizon.
    """
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    wm = half_vector(wi, wo)
    ok = (wi[..., 2] > 0.0) & (wo[..., 2] > 0.0) & (wm[..., 2] > 0.0)
    dg = 0.25 * ggx_d(wm, alpha_x, alpha_y) * smith_g2_over_cos(wi, wo, alpha_x, alpha_y)
    return np.where(ok, dg, 0.0), wm


def microfacet_reflection_brdf(wi, wo, alpha_x, alpha_y, eta, k):
    """F(wi·wm; eta, k) D G2 / (4 cos θi cos θo) for one channel (k = 0: dielectric)."""
    dg, wm = microfacet_reflection_dg(wi, wo, alpha_x, alpha_y)
    cos_theta_d = dot(wi, wm)
    k = np.asarray(k, np.float64)
    f = np.where(k > 0.0, fresnel_conductor(cos_theta_d, eta, k),
                 fresnel_dielectric(cos_theta_d, eta))
    return np.where(dg > 0.0, f * dg, 0.0)


def dielectric_btdf(wi, wo, alpha_x, alpha_y, eta):
    """Rough dielectric transmission (Walter eq. 21, height-correlated G2), radiance form.

    eta = η_below/η_above; wi and wo on opposite sides.  Includes (η_o/η_i)², η_o the IOR on
    the side of wo (the viewer): multiply by (η_i/η_o)² for importance transport.
    """
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    eta = np.asarray(eta, np.float64)
    opposite = wi[..., 2] * wo[..., 2] < 0.0
    eta_p = np.where(wi[..., 2] < 0.0, eta, 1.0 / eta)
    wm = wi * eta_p[..., None] + wo
    len2 = dot(wm, wm)
    ok = opposite & (len2 > 0.0)
    wm = wm / np.sqrt(np.where(len2 > 0.0, len2, 1.0))[..., None]
    wm = np.where((wm[..., 2] < 0.0)[..., None], -wm, wm)
    wi_m = dot(wi, wm)
    wo_m = dot(wo, wm)
    ok &= (wi_m * wi[..., 2] > 0.0) & (wo_m * wo[..., 2] > 0.0)
    f = fresnel_dielectric(wo_m, eta)
    denom = (wi_m * eta_p + wo_m) ** 2
    ok &= denom > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ft = ggx_d(wm, alpha_x, alpha_y) * (1.0 - f) * smith_g2_over_cos(
            wi, wo, alpha_x, alpha_y) * np.abs(wi_m * wo_m / denom)
    return np.where(ok, ft, 0.0)


def fresnel_case(eta, k) -> int:
    """Which FRESNEL_CASE_* an interface of relative IOR eta + i k (3,) each is."""
    eta = np.asarray(eta, np.float64)
    if np.any(np.asarray(k, np.float64) > 0.0):
        return FRESNEL_CASE_CONDUCTOR
    if eta[0] == eta[1] == eta[2]:
        return FRESNEL_CASE_DIELECTRIC
    return FRESNEL_CASE_DIELECTRIC_RGB


def interface_fresnel_rgb_case(c, eta, k, fresnel_case_):
    """RGB Fresnel reflectance (..., 3) at cos θd = c for one interface (eta, k (3,)) whose
    FRESNEL_CASE_* is given: conductor Fresnel per channel, or dielectric (one IOR or one
    per channel)."""
    c = np.asarray(c, np.float64)[..., None]
    eta = np.asarray(eta, np.float64)
    if fresnel_case_ == FRESNEL_CASE_CONDUCTOR:
        return fresnel_conductor(c, eta, np.asarray(k, np.float64))
    if fresnel_case_ == FRESNEL_CASE_DIELECTRIC:
        return np.repeat(fresnel_dielectric(c, eta[..., :1]), 3, axis=-1)
    return fresnel_dielectric(c, eta)


def interface_fresnel_rgb(c, eta, k):
    """RGB Fresnel reflectance (..., 3) at cos θd = c (..., ) to the microfacet normal;
    eta, k (..., 3) or (3,) relative to the medium above (all k = 0: dielectric)."""
    c = np.asarray(c, np.float64)[..., None]
    eta = np.asarray(eta, np.float64)
    k = np.asarray(k, np.float64)
    conductor = np.any(k > 0.0, axis=-1, keepdims=True)
    return np.where(conductor, fresnel_conductor(c, eta, k), fresnel_dielectric(c, eta))


def interface_reflection_rgb_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_x, alpha_y,
                                 cos_phi, sin_phi, eta_r, eta_g, eta_b, k_r, k_g, k_b,
                                 fresnel_case_):
    """interface_reflection_rgb by components, the half vector given, with the Fresnel case
    given (one case for every pair); returns ``(f_r, f_g, f_b)``."""
    dg = microfacet_reflection_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_x, alpha_y,
                                      cos_phi, sin_phi)
    c = xi * hx + yi * hy + zi * hz
    eta = np.stack(np.broadcast_arrays(eta_r, eta_g, eta_b, c)[:3], -1)
    k = np.stack(np.broadcast_arrays(k_r, k_g, k_b, c)[:3], -1)
    f = interface_fresnel_rgb_case(c, eta, k, fresnel_case_)
    return tuple(np.where(dg > 0.0, f[..., j] * dg, 0.0) for j in range(3))


def interface_reflection_rgb(wi, wo, alpha_x, alpha_y, cos_phi, sin_phi, eta, k):
    """RGB reflection BRDF (..., 3) of an interface turned by φ about z.

    wi, wo in the surface frame; eta, k arrays (..., 3) or (3,) relative to the medium above
    (all k = 0: dielectric Fresnel on every channel, else conductor Fresnel).
    """
    wi_l = to_layer_frame(wi, cos_phi, sin_phi)
    wo_l = to_layer_frame(wo, cos_phi, sin_phi)
    dg, wm = microfacet_reflection_dg(wi_l, wo_l, alpha_x, alpha_y)
    f = interface_fresnel_rgb(dot(wi_l, wm), eta, k)
    return np.where((dg > 0.0)[..., None], f * dg[..., None], 0.0)
