"""Twin of ``kernels/mc_layered.h``: the Monte Carlo reference walks in float64 NumPy.

Same function names, argument order and random-number consumption as the kernel, so for a
given seed the twin and the device compute the same samples (to rounding).  The walks
(:func:`mc_eval_sample`, :func:`mc_forward_sample`) are vectorised over lanes (one lane =
one sample of one direction); each lane draws from its own Philox counter exactly as one
work item does, so masking lanes never shifts anyone's random numbers.  Meant for small
sample counts; :mod:`brdfgen.montecarlo` is the user-facing API.

Directions are (n, 3) arrays in the surface frame; ``iface`` arguments are mc_stack rows,
one per lane (n, MC_STRIDE) or one shared (MC_STRIDE,).  See the kernel header for the
physics and the references.

Why one module of ~650 lines: a twin mirrors its header function for function
(kernels/mc_layered.h is one concept, the walk), so it is as long as the header.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from .frame import dot, from_layer_frame, half_vector, reflect, refract, safe_sqrt, \
    to_layer_frame
from .fresnel import fresnel_dielectric
from .layer_layout import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_HG_G, \
    LAYER_KIND, LAYER_KIND_CONDUCTOR, LAYER_KIND_MEDIUM, LAYER_SIGMA_S, LAYER_SIN_PHI, \
    LAYER_THICKNESS, layer_eta, layer_k, layer_sigma_a
from .microfacet_ggx import ggx_vndf_pdf, sample_ggx_vndf, smith_g1, smith_g2
from .microfacet_interface import dielectric_btdf, interface_fresnel_rgb, \
    interface_reflection_rgb
from .mc_rng import McRng, mc_rng_next4

__all__ = [
    "MC_AX", "MC_AY", "MC_COS_PHI", "MC_SIN_PHI", "MC_CONDUCTOR", "MC_ETA", "MC_ETA_RGB",
    "MC_K_RGB", "MC_ETA_BELOW", "MC_THICKNESS", "MC_SIGMA_A", "MC_SIGMA_S", "MC_HG_G",
    "MC_STRIDE", "MC_REFLECT", "MC_TRANSMIT", "MC_BOTH", "MC_RADIANCE", "MC_IMPORTANCE",
    "MC_MAX_DEPTH", "MC_RR_DEPTH", "MC_MIN_COS", "MC_INDEX_MATCH_TOL", "McSample",
    "mc_stack", "mc_zero3", "mc_mirror_z", "mc_nonzero3", "mc_eta_rgb", "mc_k_rgb",
    "mc_sigma_a", "mc_index_matched", "mc_transmittance", "mc_power_heuristic",
    "mc_interface_f", "mc_interface_pdf", "mc_sample_interface", "hg_phase", "mc_onb",
    "sample_hg", "mc_free_flight", "mc_russian_roulette", "mc_exit_connection",
    "mc_light_transmittance", "mc_eval_sample", "mc_forward_sample",
]

# mc_stack row layout, sampling flags, modes and limits: read from kernels/mc_layered.h.
_H = header_defines("mc_layered.h")
MC_AX, MC_AY = _H["MC_AX"], _H["MC_AY"]
MC_COS_PHI, MC_SIN_PHI = _H["MC_COS_PHI"], _H["MC_SIN_PHI"]
MC_CONDUCTOR, MC_ETA = _H["MC_CONDUCTOR"], _H["MC_ETA"]
MC_ETA_RGB, MC_K_RGB = _H["MC_ETA_RGB"], _H["MC_K_RGB"]
MC_ETA_BELOW, MC_THICKNESS = _H["MC_ETA_BELOW"], _H["MC_THICKNESS"]
MC_SIGMA_A, MC_SIGMA_S = _H["MC_SIGMA_A"], _H["MC_SIGMA_S"]
MC_HG_G, MC_STRIDE = _H["MC_HG_G"], _H["MC_STRIDE"]
MC_REFLECT, MC_TRANSMIT, MC_BOTH = _H["MC_REFLECT"], _H["MC_TRANSMIT"], _H["MC_BOTH"]
MC_RADIANCE, MC_IMPORTANCE = _H["MC_RADIANCE"], _H["MC_IMPORTANCE"]
MC_MAX_DEPTH, MC_RR_DEPTH = _H["MC_MAX_DEPTH"], _H["MC_RR_DEPTH"]
MC_MIN_COS = _H["MC_MIN_COS"]
MC_INDEX_MATCH_TOL = _H["MC_INDEX_MATCH_TOL"]


def mc_stack(packed) -> np.ndarray:
    """mc_stack rows (n_interfaces, MC_STRIDE) float64 from ``Material.pack()``.

    IORs become relative to the region above (the outside is air, a medium takes the IOR
    of the dielectric above it, docs/design.md §2); a medium's parameters go into the row of the
    interface above it."""
    packed = np.asarray(packed, np.float64)
    rows = []
    eta_above = 1.0
    for layer in packed:
        if layer[LAYER_KIND] == LAYER_KIND_MEDIUM:
            row = rows[-1]
            row[MC_THICKNESS] = layer[LAYER_THICKNESS]
            row[MC_SIGMA_A:MC_SIGMA_A + 3] = layer_sigma_a(layer)
            row[MC_SIGMA_S] = layer[LAYER_SIGMA_S]
            row[MC_HG_G] = layer[LAYER_HG_G]
            continue
        row = np.zeros(MC_STRIDE)
        eta = layer_eta(layer)
        conductor = layer[LAYER_KIND] == LAYER_KIND_CONDUCTOR
        row[MC_AX], row[MC_AY] = layer[LAYER_ALPHA_X], layer[LAYER_ALPHA_Y]
        row[MC_COS_PHI], row[MC_SIN_PHI] = layer[LAYER_COS_PHI], layer[LAYER_SIN_PHI]
        row[MC_CONDUCTOR] = 1.0 if conductor else 0.0
        row[MC_ETA_RGB:MC_ETA_RGB + 3] = eta / eta_above
        row[MC_K_RGB:MC_K_RGB + 3] = layer_k(layer) / eta_above
        row[MC_ETA] = np.mean(eta) / eta_above
        row[MC_ETA_BELOW] = np.mean(eta)
        eta_above = float(np.mean(eta))
        rows.append(row)
    return np.array(rows).reshape(-1, MC_STRIDE)


class McSample:
    """Result of :func:`mc_sample_interface` (arrays over lanes): w (n, 3), weight (n, 3)
    = f |cos w| / pdf, pdf (n,), ok, transmitted, delta (n,) bool."""

    def __init__(self, w, weight, pdf, ok, transmitted, delta):
        self.w, self.weight, self.pdf = w, weight, pdf
        self.ok, self.transmitted, self.delta = ok, transmitted, delta


def _col(iface, i):
    return np.asarray(iface, np.float64)[..., i]


def mc_zero3():
    """(0, 0, 0)."""
    return np.zeros(3)


def mc_mirror_z(w):
    """(x, y, -z)."""
    w = np.asarray(w, np.float64)
    return np.stack([w[..., 0], w[..., 1], -w[..., 2]], -1)


def mc_nonzero3(b):
    """True where some channel of b (..., 3) is positive."""
    return np.any(np.asarray(b) > 0.0, axis=-1)


def mc_eta_rgb(iface):
    """Relative η per channel (..., 3) of mc_stack rows."""
    return np.asarray(iface, np.float64)[..., MC_ETA_RGB:MC_ETA_RGB + 3]


def mc_k_rgb(iface):
    """Relative κ per channel (..., 3) of mc_stack rows (dielectric: 0)."""
    return np.asarray(iface, np.float64)[..., MC_K_RGB:MC_K_RGB + 3]


def mc_sigma_a(iface):
    """Absorption per unit length (..., 3) of the medium below mc_stack rows."""
    return np.asarray(iface, np.float64)[..., MC_SIGMA_A:MC_SIGMA_A + 3]


def mc_index_matched(iface):
    """True for an index-matched dielectric (|η_rel - 1| ≤ MC_INDEX_MATCH_TOL)."""
    return (_col(iface, MC_CONDUCTOR) == 0.0) & (np.abs(_col(iface, MC_ETA) - 1.0)
                                                 <= MC_INDEX_MATCH_TOL)


def mc_transmittance(sigma, d, abs_cos):
    """exp(-σ d/|cos|) per channel (..., 3); 1 where d = 0."""
    sigma = np.asarray(sigma, np.float64)
    d = np.asarray(d, np.float64)
    abs_cos = np.asarray(abs_cos, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.exp(-sigma * (d / abs_cos)[..., None])
    return np.where((d > 0.0)[..., None], t, 1.0)


def mc_power_heuristic(p_this, p_other):
    """p_this² / (p_this² + p_other²) as 1/(1 + (p_other/p_this)²); 0 where p_this ≤ 0."""
    p_this = np.asarray(p_this, np.float64)
    p_other = np.asarray(p_other, np.float64)
    ok = p_this > 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r = p_other / np.where(ok, p_this, 1.0)
        h = 1.0 / (1.0 + r * r)
    return np.where(ok, h, 0.0)


def mc_interface_f(iface, wl, wv):
    """f(wl, wv) (n, 3) in 1/sr, radiance form: wl light side, wv viewer side."""
    wl = np.asarray(wl, np.float64)
    wv = np.asarray(wv, np.float64)
    ax, ay = _col(iface, MC_AX), _col(iface, MC_AY)
    c, s = _col(iface, MC_COS_PHI), _col(iface, MC_SIN_PHI)
    eta = _col(iface, MC_ETA)
    conductor = _col(iface, MC_CONDUCTOR) != 0.0
    up = (wl[..., 2] > 0.0) & (wv[..., 2] > 0.0)
    down = (wl[..., 2] < 0.0) & (wv[..., 2] < 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f_up = interface_reflection_rgb(wl, wv, ax, ay, c, s, mc_eta_rgb(iface),
                                        mc_k_rgb(iface))
        e = np.broadcast_to((1.0 / eta)[..., None], f_up.shape)
        f_down = interface_reflection_rgb(mc_mirror_z(wl), mc_mirror_z(wv), ax, ay, c, s, e,
                                          np.zeros_like(f_up))
        t = dielectric_btdf(to_layer_frame(wl, c, s), to_layer_frame(wv, c, s), ax, ay, eta)
    out = np.where(up[..., None], f_up,
                   np.where(conductor[..., None], 0.0,
                            np.where(down[..., None], f_down, t[..., None])))
    return np.where(mc_index_matched(iface)[..., None], 0.0, out)


def mc_interface_pdf(iface, v, l, flags):
    """Solid-angle pdf (n,) with which :func:`mc_sample_interface` from v returns l."""
    v = np.asarray(v, np.float64)
    l = np.asarray(l, np.float64)
    flags = np.asarray(flags)
    ax, ay = _col(iface, MC_AX), _col(iface, MC_AY)
    c, s = _col(iface, MC_COS_PHI), _col(iface, MC_SIN_PHI)
    vl, ll = to_layer_frame(v, c, s), to_layer_frame(l, c, s)
    below = vl[..., 2] < 0.0
    eta = _col(iface, MC_ETA)
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = np.where(below, 1.0 / eta, eta)
        vl = np.where(below[..., None], mc_mirror_z(vl), vl)
        ll = np.where(below[..., None], mc_mirror_z(ll), ll)
        conductor = _col(iface, MC_CONDUCTOR) != 0.0
        # reflection
        m = half_vector(vl, ll)
        vm = dot(vl, m)
        p_r = ggx_vndf_pdf(vl, m, ax, ay) / (4.0 * vm)
        p_r = np.where((flags == MC_BOTH) & ~conductor, p_r * fresnel_dielectric(vm, eta), p_r)
        ok_r = ((flags & MC_REFLECT) != 0) & (m[..., 2] > 0.0) & (vm > 0.0)
        # transmission
        mt = vl + eta[..., None] * ll
        len2 = dot(mt, mt)
        mt = mt / np.sqrt(np.where(len2 > 0.0, len2, 1.0))[..., None]
        mt = np.where((mt[..., 2] < 0.0)[..., None], -mt, mt)
        vmt, lmt = dot(vl, mt), dot(ll, mt)
        denom = (vmt + eta * lmt) ** 2
        p_t = ggx_vndf_pdf(vl, mt, ax, ay) * eta * eta * np.abs(lmt) / denom
        p_t = np.where(flags == MC_BOTH, p_t * (1.0 - fresnel_dielectric(vmt, eta)), p_t)
        ok_t = ((flags & MC_TRANSMIT) != 0) & ~conductor & (len2 > 0.0) & (vmt > 0.0) & \
            (lmt < 0.0) & (denom > 0.0)
    refl = ll[..., 2] > 0.0
    trans = ll[..., 2] < 0.0
    p = np.where(refl & ok_r, p_r, np.where(trans & ok_t, p_t, 0.0))
    return np.where(mc_index_matched(iface) | (vl[..., 2] == 0.0), 0.0, p)


def mc_sample_interface(iface, v, flags, mode, uc, u1, u2) -> McSample:
    """Sample the interface from v (either side); see the kernel for the weights."""
    v = np.asarray(v, np.float64)
    n = v.shape[:-1]
    flags = np.broadcast_to(np.asarray(flags), n)
    mode = np.broadcast_to(np.asarray(mode), n)
    uc, u1, u2 = (np.broadcast_to(np.asarray(x, np.float64), n) for x in (uc, u1, u2))
    matched = np.broadcast_to(mc_index_matched(iface), n)
    conductor = np.broadcast_to(_col(iface, MC_CONDUCTOR) != 0.0, n)
    ax, ay = _col(iface, MC_AX), _col(iface, MC_AY)
    c, sn = _col(iface, MC_COS_PHI), _col(iface, MC_SIN_PHI)
    vl = to_layer_frame(v, c, sn)
    below = vl[..., 2] < 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        eta = np.broadcast_to(_col(iface, MC_ETA), n)
        eta = np.where(below, 1.0 / eta, eta)
        vl = np.where(below[..., None], mc_mirror_z(vl), vl)
        m = sample_ggx_vndf(vl, ax, ay, u1, u2)
        vm = dot(vl, m)
        g1 = smith_g1(vl, ax, ay)
        # the Fresnel factor of mc_interface_f's reflection, at the sampled normal
        cond = conductor[..., None]
        fr = interface_fresnel_rgb(vm, np.where(cond, mc_eta_rgb(iface), eta[..., None]),
                                   np.where(cond, mc_k_rgb(iface), mc_zero3()))
        force_r = conductor | (flags == MC_REFLECT)
        force_t = ~force_r & (flags == MC_TRANSMIT)
        choose = ~force_r & ~force_t
        do_reflect = force_r | (choose & (uc < fr[..., 0]))
        factor = np.where(force_r[..., None], fr, np.where(force_t[..., None], 1.0 - fr, 1.0))
        pchoice = np.where(choose, np.where(do_reflect, fr[..., 0], 1.0 - fr[..., 0]), 1.0)
        vndf = ggx_vndf_pdf(vl, m, ax, ay)
        lr = reflect(vl, m)
        w_r = factor * (smith_g2(vl, lr, ax, ay) / g1)[..., None]
        p_r = pchoice * vndf / (4.0 * vm)
        ok_r = lr[..., 2] > MC_MIN_COS
        ok_t, lt = refract(vl, m, eta)
        ok_t &= lt[..., 2] < -MC_MIN_COS
        radiance = np.where(mode == MC_RADIANCE, 1.0 / (eta * eta), 1.0)
        w_t = factor * (smith_g2(vl, lt, ax, ay) / g1 * radiance)[..., None]
        lm = dot(lt, m)
        denom = (vm + eta * lm) ** 2
        ok_t &= denom > 0.0
        p_t = pchoice * vndf * eta * eta * np.abs(lm) / denom
        l = np.where(do_reflect[..., None], lr, lt)
        weight = np.where(do_reflect[..., None], w_r, w_t)
        pdf = np.where(do_reflect, p_r, p_t)
        ok = ~matched & ~(conductor & (((flags & MC_REFLECT) == 0) | below)) & \
            (vl[..., 2] != 0.0) & \
            (vm > 0.0) & (g1 > 0.0) & np.where(do_reflect, ok_r, ok_t)
        l = np.where(below[..., None], mc_mirror_z(l), l)
        l = l / np.sqrt(dot(l, l))[..., None]
        w = from_layer_frame(l, c, sn)
    ok &= np.any(weight > 0.0, axis=-1)
    pass_through = matched & ((flags & MC_TRANSMIT) != 0)
    w = np.where(pass_through[..., None], -v, np.where(ok[..., None], w, 0.0))
    weight = np.where(pass_through[..., None], 1.0, np.where(ok[..., None], weight, 0.0))
    pdf = np.where(ok & ~matched, pdf, 0.0)
    return McSample(w, weight, pdf, ok | pass_through, np.where(pass_through, True,
                    ok & ~do_reflect), pass_through)


def hg_phase(cos_theta, g):
    """Henyey-Greenstein phase function (1/sr) of the angle between travel directions."""
    cos_theta = np.asarray(cos_theta, np.float64)
    g = np.asarray(g, np.float64)
    denom = 1.0 + g * g - 2.0 * g * cos_theta
    return 0.25 / np.pi * (1.0 - g * g) / (denom * np.sqrt(denom))


def mc_onb(n):
    """(t1, t2) completing unit vectors n (..., 3) to an orthonormal basis (Duff et al. 2017)."""
    n = np.asarray(n, np.float64)
    sign = np.copysign(1.0, n[..., 2])
    a = -1.0 / (sign + n[..., 2])
    b = n[..., 0] * n[..., 1] * a
    t1 = np.stack([1.0 + sign * n[..., 0] * n[..., 0] * a, sign * b, -sign * n[..., 0]], -1)
    t2 = np.stack([b, sign + n[..., 1] * n[..., 1] * a, -n[..., 1]], -1)
    return t1, t2


def sample_hg(w, g, u1, u2):
    """New unit travel directions (..., 3) distributed as hg_phase(w·w', g)."""
    w = np.asarray(w, np.float64)
    g = np.asarray(g, np.float64)
    u1 = np.asarray(u1, np.float64)
    u2 = np.asarray(u2, np.float64)
    small = np.abs(g) < 1e-3
    gs = np.where(small, 0.5, g)
    sq = (1.0 - gs * gs) / (1.0 - gs + 2.0 * gs * u1)
    cos_t = np.where(small, 1.0 - 2.0 * u1, (1.0 + gs * gs - sq * sq) / (2.0 * gs))
    cos_t = np.minimum(np.maximum(cos_t, -1.0), 1.0)
    sin_t = safe_sqrt(1.0 - cos_t * cos_t)
    phi = 2.0 * np.pi * u2
    t1, t2 = mc_onb(w)
    wn = (sin_t * np.cos(phi))[..., None] * t1 + (sin_t * np.sin(phi))[..., None] * t2 + \
        cos_t[..., None] * w
    return wn / np.sqrt(dot(wn, wn))[..., None]


def mc_free_flight(region, w, u, z, beta):
    """The free flight of walks travelling along w (n, 3) through the media of ``region``
    (mc_stack rows (n, MC_STRIDE)) from depths z (n,), u (n,) uniform: see the kernel.
    Returns (scattered (n,) bool, z (n,), beta (n, 3)): scattered lanes with their new depth
    and beta times exp(−σa ℓ), the others with z unchanged and beta times the absorption
    to the slab's boundary."""
    region = np.asarray(region, np.float64)
    w = np.asarray(w, np.float64)
    d = region[:, MC_THICKNESS]
    sa = mc_sigma_a(region)
    ss = region[:, MC_SIGMA_S]
    medium = (ss > 0.0) & (d > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ell = -np.log(1.0 - u) / ss
        zn = np.where(w[:, 2] < 0.0, z + ell * np.abs(w[:, 2]), z - ell * np.abs(w[:, 2]))
        scatter = medium & (zn > 0.0) & (zn < d)
        to_edge = np.where(w[:, 2] < 0.0, d - z, z) / np.abs(w[:, 2])
        beta = np.where(scatter[:, None], beta * np.exp(-sa * ell[:, None]),
                        np.where(medium[:, None], beta * np.exp(-sa * to_edge[:, None]),
                                 beta * mc_transmittance(sa, d, np.abs(w[:, 2]))))
    return scatter, np.where(scatter, zn, z), beta


def mc_russian_roulette(beta, flux_scale, depth, g: McRng, lanes):
    """Russian roulette on lanes (indices into g); returns (survive (m,), beta (m, 3)).

    Draws only for the lanes that are tested (depth > MC_RR_DEPTH and max flux < 1/4)."""
    beta = np.asarray(beta, np.float64)
    bmax = np.max(beta, axis=-1) * flux_scale
    tested = (depth > MC_RR_DEPTH) & (bmax < 0.25)
    survive = np.ones(beta.shape[0], bool)
    if np.any(tested):
        t = np.nonzero(tested)[0]
        q = np.maximum(0.0, 1.0 - bmax[t])
        u = mc_rng_next4(g, np.asarray(lanes)[t])[:, 0]
        die = u < q
        survive[t[die]] = False
        keep = t[~die]
        beta = beta.copy()
        beta[keep] = beta[keep] / (1.0 - q[~die])[:, None]
    return survive, beta


class _Walk:
    """Vectorised walk state: lanes (indices into the RNG), w, beta, region r, depth z."""

    def __init__(self, lanes, w, beta):
        self.lanes = lanes
        self.w = w
        self.beta = beta
        self.r = np.ones(len(lanes), np.intp)
        self.z = np.zeros(len(lanes))
        self.alive = np.ones(len(lanes), bool)


def mc_exit_connection(top, wi, w, beta, pdf, delta, tr):
    """Exit connection (n, 3): beta · f_top(wi, -w) · tr · MIS weight (see the kernel)."""
    fo = mc_interface_f(top, wi, -np.asarray(w, np.float64))
    wmis = np.where(delta, 1.0, mc_power_heuristic(pdf, mc_interface_pdf(top, wi, -w,
                                                                         MC_TRANSMIT)))
    return beta * fo * tr * wmis[..., None]


def mc_light_transmittance(stack, r, abs_cos):
    """Unscattered transmittance (n, 3) across regions 1 .. r-1 along directions with
    |cos| = abs_cos (n,); r (n,) or scalar.  1 for r = 1."""
    stack = np.asarray(stack, np.float64)
    abs_cos = np.asarray(abs_cos, np.float64)
    r = np.broadcast_to(np.asarray(r), abs_cos.shape)
    t = np.ones(abs_cos.shape + (3,))
    for q in range(1, int(np.max(r, initial=1))):
        row = stack[q - 1]
        tq = mc_transmittance(mc_sigma_a(row) + row[MC_SIGMA_S],
                              np.full(abs_cos.shape, row[MC_THICKNESS]), abs_cos)
        t = np.where((q < r)[..., None], t * tq, t)
    return t


def mc_eval_sample(stack, n_if, wi, wo, max_depth, g: McRng):
    """One sample per lane of f(wi, wo) - f_top,R(wi, wo), (n, 3) in 1/sr.

    stack: mc_stack rows; wi, wo (n, 3); max_depth: events per walk; g: lane RNG states
    (n lanes, fresh)."""
    stack = np.asarray(stack, np.float64)
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    n = wi.shape[0]
    f = np.zeros((n, 3))
    top = stack[0]
    if n_if < 2 or top[MC_CONDUCTOR] != 0.0:
        return f
    lanes = np.nonzero((wi[:, 2] > 0.0) & (wo[:, 2] > 0.0))[0]
    if lanes.size == 0:
        return f
    wi_l = wi[lanes]
    u = mc_rng_next4(g, lanes)
    ls = mc_sample_interface(top, wi_l, MC_TRANSMIT, MC_IMPORTANCE, u[:, 0], u[:, 1], u[:, 2])
    top_delta = bool(mc_index_matched(top))
    light_ok = ls.ok
    wl = ls.w
    with np.errstate(divide="ignore", invalid="ignore"):
        light_fpdf = np.where(light_ok, ls.weight[:, 0] / np.abs(wl[:, 2]), 0.0)
    light_pdf = np.where(light_ok & (not top_delta),
                         mc_interface_pdf(top, wi_l, wl, MC_TRANSMIT), 0.0)
    r_nee = 1
    if top_delta:
        while r_nee <= n_if - 2 and bool(mc_index_matched(stack[r_nee])):
            r_nee += 1
    d1 = top[MC_THICKNESS]
    ext1 = mc_sigma_a(top) + top[MC_SIGMA_S]
    u = mc_rng_next4(g, lanes)
    es = mc_sample_interface(top, wo[lanes], MC_TRANSMIT, MC_RADIANCE, u[:, 0], u[:, 1],
                             u[:, 2])
    keep = np.nonzero(es.ok)[0]
    st = _Walk(lanes[keep], es.w[keep], es.weight[keep])
    wi_l, wl = wi_l[keep], wl[keep]
    ua_all = -wl
    light_ok, light_fpdf, light_pdf = light_ok[keep], light_fpdf[keep], light_pdf[keep]
    fl = np.zeros((len(keep), 3))

    def exit_through_top(idx, pdf_sampled, delta):
        """B strategy: connect the upward directions st.w[idx] (region 1) to wi."""
        if top_delta or idx.size == 0:
            return
        w = st.w[idx]
        fl[idx] += mc_exit_connection(top, wi_l[idx], w, st.beta[idx], pdf_sampled, delta,
                                      mc_transmittance(ext1, np.full(idx.size, d1), w[:, 2]))

    def nee_interface(idx, iface, v, flags, r_light, ext=None, d=None):
        """A strategy at an interface vertex: the light along -wl, crossing the current
        region (ext, d; reflection from above) and the regions 1 .. r_light-1."""
        sel = light_ok[idx]
        j = idx[sel]
        if j.size == 0 or bool(mc_index_matched(iface)):
            return
        ua = ua_all[j]
        fr = mc_interface_f(iface, ua, v[sel])
        wmis = np.ones(j.size) if top_delta else mc_power_heuristic(
            light_pdf[j], mc_interface_pdf(iface, v[sel], ua, flags))
        contrib = st.beta[j] * fr
        if ext is not None:
            contrib = contrib * mc_transmittance(ext[sel], d[sel], np.abs(ua[:, 2]))
        fl[j] += contrib * mc_light_transmittance(stack, r_light, np.abs(ua[:, 2])) * \
            (np.abs(ua[:, 2]) * light_fpdf[j] * wmis)[:, None]

    for depth in range(max_depth):
        a = np.nonzero(st.alive)[0]
        if a.size == 0:
            break
        eta_r = stack[st.r[a] - 1, MC_ETA_BELOW]
        survive, st.beta[a] = mc_russian_roulette(st.beta[a], eta_r * eta_r, depth, g,
                                                  st.lanes[a])
        st.alive[a[~survive]] = False
        a = a[survive]
        if a.size == 0:
            break
        u = mc_rng_next4(g, st.lanes[a])
        above = stack[st.r[a] - 1]
        scatter, st.z[a], st.beta[a] = mc_free_flight(above, st.w[a], u[:, 0], st.z[a],
                                                      st.beta[a])
        live = mc_nonzero3(st.beta[a])
        st.alive[a[~live]] = False
        a, u, scatter, above = a[live], u[live], scatter[live], above[live]
        ext_a = mc_sigma_a(above) + above[:, MC_SIGMA_S][:, None]
        # -- scattering events -------------------------------------------------------------
        s_idx = a[scatter]
        if s_idx.size:
            us = u[scatter]
            hg = above[scatter, MC_HG_G]
            ext = ext_a[scatter]
            w_old = st.w[s_idx]
            wn = sample_hg(w_old, hg, us[:, 2], us[:, 3])
            r_s, z_s = st.r[s_idx], st.z[s_idx]
            nee = (r_s <= r_nee) & light_ok[s_idx]
            if np.any(nee):
                j = s_idx[nee]
                ua = ua_all[j]
                p = hg_phase(dot(w_old[nee], ua), hg[nee])
                wmis = np.ones(j.size) if top_delta else mc_power_heuristic(light_pdf[j], p)
                fl[j] += st.beta[j] * mc_transmittance(ext[nee], z_s[nee], np.abs(ua[:, 2])) \
                    * mc_light_transmittance(stack, r_s[nee], np.abs(ua[:, 2])) \
                    * (p * light_fpdf[j] * wmis)[:, None]
            out = (r_s == 1) & (wn[:, 2] > MC_MIN_COS)
            if not top_delta and np.any(out):
                j = s_idx[out]
                wu = wn[out]
                fl[j] += mc_exit_connection(top, wi_l[j], wu, st.beta[j],
                                            hg_phase(dot(w_old[out], wu), hg[out]), False,
                                            mc_transmittance(ext[out], z_s[out], wu[:, 2]))
            st.w[s_idx] = wn
            st.alive[s_idx[~(np.abs(wn[:, 2]) > MC_MIN_COS)]] = False
        # -- interfaces ---------------------------------------------------------------------
        b = ~scatter
        down = b & (st.w[a][:, 2] < 0.0)
        upm = b & ~down
        if np.any(down):
            i = a[down]
            ub = u[down]
            d = above[down, MC_THICKNESS]
            ext = ext_a[down]
            rows = stack[st.r[i]]
            v = -st.w[i]
            flags = np.where(st.r[i] == n_if - 1, MC_REFLECT, MC_BOTH)
            for rr in range(1, r_nee + 1):
                at = st.r[i] == rr
                if np.any(at):
                    nee_interface(i[at], stack[rr], v[at], flags[at], rr, ext[at], d[at])
            s = mc_sample_interface(rows, v, flags, MC_RADIANCE, ub[:, 1], ub[:, 2], ub[:, 3])
            st.alive[i[~s.ok]] = False
            ok = s.ok
            i, d, s_t, s_pdf, s_delta = i[ok], d[ok], s.transmitted[ok], s.pdf[ok], s.delta[ok]
            st.beta[i] = st.beta[i] * s.weight[ok]
            st.w[i] = s.w[ok]
            r_old = st.r[i].copy()
            st.r[i] = np.where(s_t, r_old + 1, r_old)
            st.z[i] = np.where(s_t, 0.0, d)
            ex = ~s_t & (r_old == 1)
            exit_through_top(i[ex], s_pdf[ex], s_delta[ex])
        if np.any(upm):
            i = a[upm]
            ub = u[upm]
            k = st.r[i] - 1
            rows = stack[k]
            v = -st.w[i]
            flags = np.where(k == 0, MC_REFLECT, MC_BOTH)
            for kk in range(1, r_nee + 1):
                at = k == kk
                if np.any(at):
                    nee_interface(i[at], stack[kk], v[at], flags[at], kk + 1)
            s = mc_sample_interface(rows, v, flags, MC_RADIANCE, ub[:, 1], ub[:, 2], ub[:, 3])
            st.alive[i[~s.ok]] = False
            ok = s.ok
            i, s_t, s_pdf, s_delta = i[ok], s.transmitted[ok], s.pdf[ok], s.delta[ok]
            st.beta[i] = st.beta[i] * s.weight[ok]
            st.w[i] = s.w[ok]
            r_new = np.where(s_t, st.r[i] - 1, st.r[i])
            st.r[i] = r_new
            st.z[i] = np.where(s_t, stack[r_new - 1, MC_THICKNESS], 0.0)
            ex = s_t & (r_new == 1)
            exit_through_top(i[ex], s_pdf[ex], s_delta[ex])
    f[st.lanes] = fl
    return f


def mc_forward_sample(stack, n_if, wi, max_depth, g: McRng):
    """Forward walks from wi (n, 3) of at most max_depth events, one per lane.

    Returns (depth (n,) int, -1 = no exit; w_exit (n, 3); weight (n, 3) = f cos θo / pdf
    of the exit direction)."""
    stack = np.asarray(stack, np.float64)
    wi = np.asarray(wi, np.float64)
    n = wi.shape[0]
    depth_out = np.full(n, -1, np.int64)
    w_out = np.zeros((n, 3))
    wt_out = np.zeros((n, 3))
    lanes = np.nonzero(wi[:, 2] > 0.0)[0]
    if n_if < 1 or lanes.size == 0:
        return depth_out, w_out, wt_out
    u = mc_rng_next4(g, lanes)
    s = mc_sample_interface(stack[0], wi[lanes], MC_BOTH if n_if > 1 else MC_REFLECT,
                            MC_IMPORTANCE, u[:, 0], u[:, 1], u[:, 2])
    refl = s.ok & ~s.transmitted
    depth_out[lanes[refl]] = 0
    w_out[lanes[refl]] = s.w[refl]
    wt_out[lanes[refl]] = s.weight[refl]
    go = s.ok & s.transmitted
    st = _Walk(lanes[go], s.w[go], s.weight[go])
    deepest = np.zeros(len(st.lanes), np.intp)
    for depth in range(max_depth):
        a = np.nonzero(st.alive)[0]
        if a.size == 0:
            break
        survive, st.beta[a] = mc_russian_roulette(st.beta[a], 1.0, depth, g, st.lanes[a])
        st.alive[a[~survive]] = False
        a = a[survive]
        if a.size == 0:
            break
        u = mc_rng_next4(g, st.lanes[a])
        above = stack[st.r[a] - 1]
        scatter, st.z[a], st.beta[a] = mc_free_flight(above, st.w[a], u[:, 0], st.z[a],
                                                      st.beta[a])
        live = mc_nonzero3(st.beta[a])
        st.alive[a[~live]] = False
        a, u, scatter, above = a[live], u[live], scatter[live], above[live]
        s_idx = a[scatter]
        if s_idx.size:
            us = u[scatter]
            wn = sample_hg(st.w[s_idx], above[scatter, MC_HG_G], us[:, 2], us[:, 3])
            st.w[s_idx] = wn
            st.alive[s_idx[~(np.abs(wn[:, 2]) > MC_MIN_COS)]] = False
        b = ~scatter
        down = b & (st.w[a][:, 2] < 0.0)
        upm = b & ~down
        if np.any(down):
            i = a[down]
            ub = u[down]
            d = above[down, MC_THICKNESS]
            deepest[i] = np.maximum(deepest[i], st.r[i])
            flags = np.where(st.r[i] == n_if - 1, MC_REFLECT, MC_BOTH)
            s = mc_sample_interface(stack[st.r[i]], -st.w[i], flags, MC_IMPORTANCE,
                                    ub[:, 1], ub[:, 2], ub[:, 3])
            st.alive[i[~s.ok]] = False
            ok = s.ok
            i, d, s_t = i[ok], d[ok], s.transmitted[ok]
            st.beta[i] = st.beta[i] * s.weight[ok]
            st.w[i] = s.w[ok]
            st.r[i] = np.where(s_t, st.r[i] + 1, st.r[i])
            st.z[i] = np.where(s_t, 0.0, d)
        if np.any(upm):
            i = a[upm]
            ub = u[upm]
            s = mc_sample_interface(stack[st.r[i] - 1], -st.w[i], MC_BOTH, MC_IMPORTANCE,
                                    ub[:, 1], ub[:, 2], ub[:, 3])
            st.alive[i[~s.ok]] = False
            ok = s.ok
            i, s_t = i[ok], s.transmitted[ok]
            st.beta[i] = st.beta[i] * s.weight[ok]
            st.w[i] = s.w[ok]
            out = s_t & (st.r[i] == 1)
            j = i[out]
            depth_out[st.lanes[j]] = deepest[j]
            w_out[st.lanes[j]] = st.w[j]
            wt_out[st.lanes[j]] = st.beta[j]
            st.alive[j] = False
            inner = s_t & ~out
            jj = i[inner]
            st.r[jj] = st.r[jj] - 1
            st.z[jj] = stack[st.r[jj] - 1, MC_THICKNESS]
            st.z[i[~s_t]] = 0.0
    return depth_out, w_out, wt_out
