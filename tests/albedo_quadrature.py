"""Directional albedo ∫ f(wi, wo) cos θo dωo of any stack by a deterministic multiple-
importance quadrature (for the energy tests).

The top interface's own lobe f_top (the exact microfacet BRDF in every option set with the
exact top lobe) is integrated on a stratified lattice of its own visible normals reflected
about wi (Heitz 2018 sampling; pdf D_wi(m) / (4 wi·m), Heitz 2014 eq. 2), where
f_top cos / pdf = F G2/G1 is smooth.  The rest, f − f_top (the deeper lobes, all centred on
wi's mirror direction: parallel interfaces keep it), on the union of such lattices with
every interface's anisotropic roughness widened by SCALES, isotropic roughnesses on LADDER
and a cosine-weighted lattice, combined by Veach's balance heuristic -- lobes of any width from
2.5e-4 to 1 and diffuse-like ones are resolved.  Vectorised over incident directions: one
device evaluation per material for all of them."""

from __future__ import annotations

import numpy as np

import brdfgen
from brdfgen.material import Material
from brdfgen.options import ModelOptions
from brdfgen.reference.frame import from_layer_frame, reflect, to_layer_frame
from brdfgen.reference.layered import lobe_to_ggx
from brdfgen.reference.microfacet_ggx import ggx_vndf_pdf, sample_ggx_vndf

#: isotropic roughness ladder of the mixture's lobe components (factor 4 apart)
LADDER = (2.5e-4, 1e-3, 4e-3, 1.6e-2, 6.4e-2, 0.256, 1.0)
#: widening factors of the per-interface anisotropic components
SCALES = (1.0, 2.0, 4.0)


def _lattice(n):
    t = (np.arange(n) + 0.5) / n
    u1, u2 = np.meshgrid(t, t, indexing="ij")
    return u1.ravel(), u2.ravel()


class _GGX:
    """Reflected-VNDF lattice (K, M, 3) of roughness (ax, ay) along axes turned by (c, s)
    for incident directions wi (K, 3), and its pdf at any directions (K, P, 3)."""

    def __init__(self, wi, ax, ay, c, s, n):
        self.ax, self.ay, self.c, self.s = ax, ay, c, s
        self.wl = to_layer_frame(wi, c, s)[:, None, :]
        u1, u2 = _lattice(n)
        shape = (wi.shape[0], u1.size, 3)
        wl = np.broadcast_to(self.wl, shape)
        m = sample_ggx_vndf(wl, ax, ay, u1[None], u2[None])
        self.points = from_layer_frame(reflect(wl, m), c, s)

    def pdf(self, x):
        xl = to_layer_frame(x, self.c, self.s)
        wl = np.broadcast_to(self.wl, xl.shape)
        h = xl + wl
        with np.errstate(divide="ignore", invalid="ignore"):
            h = h / np.linalg.norm(h, axis=-1, keepdims=True)
            p = ggx_vndf_pdf(wl, h, self.ax, self.ay) / (4.0 * np.sum(h * wl, -1))
        return np.where(np.isfinite(p) & (x[..., 2] > 0), p, 0.0)


class _Lobes(_GGX):
    """A _GGX lattice per incident direction with that direction's lobe (brdfgen.Lobe: its
    h-space covariance in the medium) widened by f times its medium's IOR."""

    def __init__(self, wi, lobes, f, n):
        shapes = [lobe_to_ggx(np.asarray(lb.covariance, np.float64)) for lb in lobes]
        parts = [_GGX(w[None], min(max(float(au) * f * lb.ior, 1e-4), 1.0),
                      min(max(float(av) * f * lb.ior, 1e-4), 1.0), float(c), float(s), n)
                 for w, lb, (au, av, c, s) in zip(wi, lobes, shapes)]
        self.parts = parts
        self.points = np.concatenate([p.points for p in parts])

    def pdf(self, x):
        return np.concatenate([p.pdf(x[i:i + 1]) for i, p in enumerate(self.parts)])


class _Cosine:
    def __init__(self, k, n):
        u1, u2 = _lattice(n)
        r, phi = np.sqrt(u1), 2 * np.pi * u2
        w = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1 - u1, 0.0))], -1)
        self.points = np.broadcast_to(w, (k,) + w.shape)

    def pdf(self, x):
        return np.maximum(x[..., 2], 0.0) / np.pi


def top_only(material: Material) -> Material:
    """The stack's top interface alone."""
    return Material.from_dict({"layers": [material.to_dict()["layers"][0]]})


def directional_albedos(material, wi, options=None, n=32, precision="float64"):
    """∫ f(wi, ·) cos θo dωo (K, 3) of ``material`` (brdfgen.evaluate under ``options``)
    for unit incident directions wi (K, 3); n² points per component."""
    wi = np.atleast_2d(np.asarray(wi, np.float64))
    k = wi.shape[0]
    options = ModelOptions.coerce(options)
    top = material.interfaces[0]
    c, s = np.cos(np.radians(top.rotation_deg)), np.sin(np.radians(top.rotation_deg))
    ax, ay = max(top.alpha_x, 1e-4), max(top.alpha_y, 1e-4)
    m_top = top_only(material)

    def f_of(m, x):
        w_in = np.broadcast_to(wi[:, None, :], x.shape).reshape(-1, 3).copy()
        f = brdfgen.evaluate(m, w_in, x.reshape(-1, 3).copy(), options=options,
                             precision=precision)
        return np.asarray(f, np.float64).reshape(x.shape)

    def integral(f, x, q, count):
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where((q > 0) & (x[..., 2] > 0), x[..., 2] / q, 0.0)
        return np.sum(f * w[..., None], axis=1) / count

    single = len(material.interfaces) == 1
    if single and not options.exact_top:
        f_rest, albedo_top = (lambda x: f_of(material, x)), np.zeros((k, 3))
    else:
        own = _GGX(wi, ax, ay, c, s, 2 * n)
        x0 = own.points
        albedo_top = integral(f_of(m_top, x0), x0, own.pdf(x0), (2 * n) ** 2)
        if single:
            return albedo_top
        f_rest = lambda x: f_of(material, x) - f_of(m_top, x)   # noqa: E731
    comps = [_GGX(wi, a, a, 1.0, 0.0, n) for a in LADDER] + [_Cosine(k, n)]
    if options.lobes == "refracted":
        # the model's own deeper lobes at each incidence (brdfgen.lobes: covariance at the
        # specular configuration, in the medium above the interface; the projected disc
        # scales by its IOR on the way out), one component per direction and lobe
        for lb_set in zip(*[brdfgen.lobes(material, w, options)[1:] for w in wi]):
            for f in SCALES:
                comps.append(_Lobes(wi, lb_set, f, n))
    for itf in material.interfaces:
        # every interface's own anisotropic shape, widened as refraction and the spread
        # of the layers above widen a deeper lobe seen from outside
        ci, si = np.cos(np.radians(itf.rotation_deg)), np.sin(np.radians(itf.rotation_deg))
        for f in SCALES:
            comps.append(_GGX(wi, min(max(itf.alpha_x * f, 1e-4), 1.0),
                              min(max(itf.alpha_y * f, 1e-4), 1.0), ci, si, n))
    x = np.concatenate([cp.points for cp in comps], axis=1)
    q = sum(cp.pdf(x) for cp in comps) / len(comps)     # equal counts: balance heuristic
    return albedo_top + integral(f_rest(x), x, q, n * n * len(comps))


def directional_albedo(material, wi, options=None, n=32, precision="float64"):
    """:func:`directional_albedos` of one incident direction wi (3,) → (3,)."""
    return directional_albedos(material, np.asarray(wi)[None], options, n, precision)[0]
