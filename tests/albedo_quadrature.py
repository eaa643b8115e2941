"""Directional albedo ∫ f(wi, wo) cos θo dωo of any stack by a deterministic multiple-
importance quadrature (for the energy tests).

The top interface's own lobe f_top (the exact microfacet BRDF in every option set with the
exact top lobe) is integrated on a stratified lattice of its own visible normals reflected
about wi (Heitz 2018 sampling; pdf D_wi(m) / (4 wi·m), Heitz 2014 eq. 2), where
f_top cos / pdf = F G2/G1 is smooth.  The rest, f − f_top (the deeper lobes, all centred on
wi's mirror direction: parallel interfaces keep it), on the union of such lattices with
the model's own deeper lobes at wi (brdfgen.lobes) and every interface's anisotropic
roughness widened by SCALES, isotropic roughnesses on LADDER and a cosine-weighted
lattice, combined by Veach's balance heuristic -- lobes of any width from 2.5e-4 to 1, of
any orientation, and diffuse-like ones are resolved.  Vectorised over incident
directions: one device evaluation per material for all of them.

:func:`escalating_albedos` chains such quadratures of increasing n (the slow energy
draw's rule, tests/test_energy.py SLOW_LEVELS): a cheap one for every direction, finer
ones only where the cheap value is not clearly below the bound.
"""

from __future__ import annotations

import numpy as np

import brdfgen
from brdfgen.material import Material
from brdfgen.options import ModelOptions
from brdfgen.reference.frame import from_layer_frame, reflect, to_layer_frame
from brdfgen.reference.layered import lobe_to_ggx
from brdfgen.reference.microfacet_ggx import sample_ggx_vndf, smith_g1

#: isotropic roughness ladder of the mixture's lobe components (factor 4 apart)
LADDER = (2.5e-4, 1e-3, 4e-3, 1.6e-2, 6.4e-2, 0.256, 1.0)
#: widening factors of the per-interface anisotropic components
SCALES = (1.0, 2.0, 4.0)
#: incident directions per block of the mixture pdf (its temporaries stay within the cache)
PDF_ROWS = 2


def _lattice(n):
    t = (np.arange(n) + 0.5) / n
    u1, u2 = np.meshgrid(t, t, indexing="ij")
    return u1.ravel(), u2.ravel()


class _GGX:
    """Reflected-VNDF lattice (K, M, 3) of roughness (ax, ay) along axes turned by (c, s)
    -- scalars, or (K,) arrays: one shape per incident direction -- for incident
    directions wi (K, 3), and its pdf at any directions (K, P, 3)."""

    def __init__(self, wi, ax, ay, c, s, n):
        k = wi.shape[0]
        ax, ay, c, s = (np.broadcast_to(np.asarray(v, np.float64), (k,))[:, None]
                        for v in (ax, ay, c, s))
        self.ax, self.ay, self.c, self.s = ax, ay, c, s
        self.wl = to_layer_frame(wi[:, None, :], c, s)
        u1, u2 = _lattice(n)
        wl = np.broadcast_to(self.wl, (k, u1.size, 3))
        m = sample_ggx_vndf(wl, ax, ay, u1[None], u2[None])
        self.points = from_layer_frame(reflect(wl, m), c, s)
        # the reflected VNDF's pdf D_wi(m) / (4 wi·m) (Heitz 2014 eq. 2; Walter et al. 2007
        # eq. 14) = G1(wi) D(m) / (4 cos θi) wherever wi·m > 0: with h = x + wi unnormalised,
        # D(h/|h|) = |h|⁴ / (π ax ay t²), t = (hx/ax)² + (hy/ay)² + hz² -- no square root
        wz = self.wl[..., 2]
        self.scale = smith_g1(self.wl, ax, ay) / (4.0 * np.pi * ax * ay * wz)

    def pdf(self, x, rows=slice(None)):
        """The pdf (R, P) at x (R, P, 3) for the incident directions wi[rows]."""
        x0, x1, z = x[..., 0], x[..., 1], x[..., 2]
        wl, c, s = self.wl[rows], self.c[rows], self.s[rows]
        hx = c * x0 + s * x1 + wl[..., 0]
        hy = c * x1 - s * x0 + wl[..., 1]
        hz = z + wl[..., 2]
        h2 = hx * hx + hy * hy + hz * hz
        hx /= self.ax[rows]
        hy /= self.ay[rows]
        t = hx * hx + hy * hy + hz * hz
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            p = self.scale[rows] * (h2 / t) ** 2
        # wi·h > 0 holds for every x above the horizon (wi·x > −1 there)
        return np.where((z > 0) & np.isfinite(p), p, 0.0)


class _Lobes(_GGX):
    """A _GGX lattice per incident direction with that direction's lobe (brdfgen.Lobe: its
    h-space covariance in the medium) widened by f times its medium's IOR."""

    def __init__(self, wi, lobes, f, n):
        au, av, c, s = (np.array(v, np.float64).ravel() for v in zip(
            *[lobe_to_ggx(np.asarray(lb.covariance, np.float64)) for lb in lobes]))
        ior = np.array([lb.ior for lb in lobes], np.float64)
        super().__init__(wi, np.clip(au * f * ior, 1e-4, 1.0), np.clip(av * f * ior, 1e-4, 1.0),
                         c, s, n)


class _Cosine:
    def __init__(self, k, n):
        u1, u2 = _lattice(n)
        r, phi = np.sqrt(u1), 2 * np.pi * u2
        w = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1 - u1, 0.0))], -1)
        self.points = np.broadcast_to(w, (k,) + w.shape)

    def pdf(self, x, rows=slice(None)):
        return np.maximum(x[..., 2], 0.0) / np.pi


def top_only(material: Material) -> Material:
    """The stack's top interface alone."""
    return Material.from_dict({"layers": [material.to_dict()["layers"][0]]})


def lobe_sets(material, wi, options=None):
    """The model's deeper lobes (brdfgen.lobes without the top one) at each incident
    direction wi (K, 3)'s specular configuration: one list per direction (the quadrature
    follows their shapes); None for a single interface.  The refracted lobes are driven by
    wi; the statistical ones by the viewer (cosine "view") or |wi·h| ("half"), both wi's
    mirror direction's cosine there (~0.2 s a direction for the refracted sets, ~3 ms for
    the statistical ones)."""
    options = ModelOptions.coerce(options)
    if len(material.interfaces) == 1:
        return None
    wi = np.atleast_2d(wi)
    if options.lobes != "refracted":
        wi = wi * np.array([-1.0, -1.0, 1.0])
    return [brdfgen.lobes(material, w, options)[1:] for w in wi]


def directional_albedos(material, wi, options=None, n=32, precision="float64",
                        lobes=None, follow_lobes=True):
    """∫ f(wi, ·) cos θo dωo (K, 3) of ``material`` (brdfgen.evaluate under ``options``,
    in ``precision``) for unit incident directions wi (K, 3); n² points per component.
    lobes: :func:`lobe_sets` of wi when already computed; follow_lobes=False leaves the
    per-direction lobe components out (cheaper by brdfgen.lobes' cost for the refracted
    sets)."""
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
    if follow_lobes and not single:
        # the model's own deeper lobes at each incidence (brdfgen.lobes: covariance at the
        # specular configuration, in the medium above the interface -- the outside for the
        # statistical lobes; the projected disc scales by its IOR on the way out), one
        # component per lobe, its shape per direction: an anisotropic coat over an
        # anisotropic base makes deeper lobes along neither interface's axes
        if lobes is None:
            lobes = lobe_sets(material, wi, options)
        for lb_set in zip(*lobes):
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
    q = np.empty(x.shape[:2])
    for i in range(0, k, PDF_ROWS):     # a few directions at a time: arrays stay in cache
        rows = slice(i, i + PDF_ROWS)
        q[rows] = sum(cp.pdf(x[rows], rows) for cp in comps) / len(comps)  # balance heuristic
    return albedo_top + integral(f_rest(x), x, q, n * n * len(comps))


def directional_albedo(material, wi, options=None, n=32, precision="float64"):
    """:func:`directional_albedos` of one incident direction wi (3,) → (3,)."""
    return directional_albedos(material, np.asarray(wi)[None], options, n, precision)[0]


def escalating_albedos(material, wi, options, levels):
    """Largest channel of the directional albedo (K,) for incident directions wi (K, 3) by
    a chain of quadratures, and the level that judged each direction (K,) (0, 1, ...).

    levels: ((n, follow_lobes, precision, threshold), ...): every direction gets level 0
    (:func:`directional_albedos` at n, with or without the lobe components, f in
    precision); a direction whose albedo at level i exceeds threshold i (the bound less a
    measured margin of that level's error) goes on to level i + 1, whose value replaces
    it; the last level's threshold is not used.  The lobes are computed once per
    direction."""
    wi = np.atleast_2d(np.asarray(wi, np.float64))
    albedo = np.zeros(wi.shape[0])
    level = np.zeros(wi.shape[0], np.int64)
    todo = np.arange(wi.shape[0])
    known = {}
    for i, (n, follow, precision, threshold) in enumerate(levels):
        lobes = None
        if follow and len(material.interfaces) > 1:
            new = [j for j in todo if j not in known]
            known.update(zip(new, lobe_sets(material, wi[new], options) if new else []))
            lobes = [known[j] for j in todo]
        albedo[todo] = directional_albedos(material, wi[todo], options, n, precision, lobes,
                                           follow_lobes=follow).max(axis=-1)
        level[todo] = i
        if i == len(levels) - 1:
            break
        todo = todo[albedo[todo] > threshold]
        if todo.size == 0:
            break
    return albedo, level
