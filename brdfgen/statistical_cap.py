"""The statistical lobes' energy cap table (kernels/statistical_cap.h), per material:
computed in float64 on the host and read by the kernels and the twin alike.

c(w) = min(1, max(0, 1 − A_top(w)) / A_stat(w)) needs upper bounds of two directional
albedos over the incident direction: A_top, the exact top lobe's (0 without the exact top
lobe), is the refracted lobes' own bound table of the same top interface
(reference/refracted.py refracted_cap_top_table); A_stat, the statistical lobes', has no
closed form -- their energies and shapes change with wo through μ0 (|wi·h| or cos θo) --
so it is integrated per node by a deterministic balance-heuristic quadrature
(:func:`statistical_albedo`) and raised by a margin and the curvature margins of the
refracted cap's bounds.  The tables are cached in memory and on disk like the refracted
lobes' (brdfgen.host_tables), the A_top bound per top interface in memory (the same for
every option set with the exact top lobe).
"""

from __future__ import annotations

import functools

import numpy as np

from .conventions import ALPHA_MAX, ALPHA_MIN
from .host_tables import HOST_TABLES_KEPT, cached_host_tables
from .material import Material
from .options import ModelOptions
from .reference.energy_cap import REFR_CAP_MU, REFR_CAP_PHI, REFR_CAP_T
from .reference.frame import from_layer_frame, reflect, to_layer_frame
from .reference.layer_layout import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_KIND, \
    LAYER_KIND_MEDIUM, LAYER_SIN_PHI
from .reference.layered import layered_cached_lobes, layered_lobe_records, layered_lobes, \
    lobe_to_ggx
from .reference.lobe_cache import first_statistical_lobe, sum_statistical_lobes
from .reference.microfacet_ggx import sample_ggx_vndf, smith_g1
from .reference.refracted import refracted_cap_cosines, refracted_cap_directions, \
    refracted_cap_top_table, refracted_curvature_bound
from .reference.statistical_cap import STAT_CAP_LATTICE, STAT_CAP_MARGIN

__all__ = ["statistical_albedo", "statistical_cap_threshold", "statistical_cap_table",
           "material_statistical_cap", "STATISTICAL_CAPS_KEPT"]

#: A_top tables (one per top interface) kept in memory; the cap tables themselves are kept
#: by brdfgen.host_tables (memory and disk).
STATISTICAL_CAPS_KEPT = HOST_TABLES_KEPT

#: isotropic roughness ladder of the quadrature's lobe components (factor 4 apart: any lobe
#: width from 2.5e-4 to 1 lies within a factor 2 of one) and the widening factors of the
#: components shaped like the statistical lobes themselves
LADDER = (2.5e-4, 1e-3, 4e-3, 1.6e-2, 6.4e-2, 0.256, 1.0)
LOBE_SCALES = (1.0, 2.0)
#: lobe-cache nodes the quadrature renders the lobes from (layered.h "Lobe cache")
LOBE_NODES = 1024
#: the bounds of a node row above the threshold sum to at most 1 − this (statistical_cap.h)
THRESHOLD_SLACK = 1e-6


def _lattice(n):
    t = (np.arange(n) + 0.5) / n
    u1, u2 = np.meshgrid(t, t, indexing="ij")
    return u1.ravel(), u2.ravel()


def _ggx_points(w, ax, ay, c, s, n):
    """Reflections (D, n², 3) of an n × n midpoint lattice of the visible normals of the
    GGX (ax, ay) (D,) along axes turned by (c, s) (D,), lit from w (D, 3) (Heitz 2018)."""
    wl = to_layer_frame(w, c, s)
    u1, u2 = _lattice(n)
    wb = np.broadcast_to(wl[:, None, :], (w.shape[0], u1.size, 3))
    m = sample_ggx_vndf(wb, ax[:, None], ay[:, None], u1[None], u2[None])
    return from_layer_frame(reflect(wb, m), c[:, None], s[:, None])


def _ggx_pdf(w, ax, ay, c, s, h):
    """The solid-angle pdf (D, P) of _ggx_points at the directions whose half vectors with
    w (D, 3) are h (D, P, 3): G1(w) D(h) / (4 cos θ) -- the visible normals' D_w(h) =
    G1(w) (w·h) D(h) / cos θ times the reflection's Jacobian 1 / (4 w·h) (Heitz 2014
    eq. 2) --, D and G1 in the frame turned by (c, s) (D,)."""
    cc, ss, a_x, a_y = c[:, None], s[:, None], ax[:, None], ay[:, None]
    hx, hy = (cc * h[..., 0] + ss * h[..., 1]) / a_x, (cc * h[..., 1] - ss * h[..., 0]) / a_y
    t = hx * hx + hy * hy + h[..., 2] * h[..., 2]
    g1 = smith_g1(to_layer_frame(w, c, s), ax, ay)
    scale = (g1 / (4.0 * np.pi * w[:, 2] * ax * ay))[:, None]
    return np.where(h[..., 2] > 0.0, scale / (t * t), 0.0)


def statistical_albedo(layers, n_layers, lut_fgd, lut_tir, options, w,
                       lattice=STAT_CAP_LATTICE):
    """∫ Σ_statistical lobes f(w, wo) cos θo dωo (D, 3) for unit directions w (D, 3): the
    statistical lobes' directional albedo (without the cap), by a deterministic
    balance-heuristic (Veach 1997) quadrature over lattice² visible normals of each of the
    components: isotropic GGX lobes on LADDER, a cosine lattice, and every statistical lobe
    at the specular configuration (μ0 = cos θ in both recursion modes) widened by
    LOBE_SCALES, all about w's mirror direction; the lobes rendered from a lobe cache of
    LOBE_NODES nodes (layered_cached_lobes)."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    w = np.atleast_2d(np.asarray(w, np.float64))
    d = w.shape[0]
    first = first_statistical_lobe(options)
    cache = layered_lobe_records(layers, np.linspace(0.0, 1.0, LOBE_NODES), options, lut_fgd,
                                 lut_tir)
    one, zero = np.ones(d), np.zeros(d)
    comps = [(np.full(d, a), np.full(d, a), one, zero) for a in LADDER]
    _, cov = layered_lobes(layers, w[:, 2], options, lut_fgd, lut_tir)
    for k in range(first, cov.shape[1]):
        au, av, c, s = lobe_to_ggx(cov[:, k])
        for f in LOBE_SCALES:
            comps.append((np.clip(au * f, ALPHA_MIN, ALPHA_MAX),
                          np.clip(av * f, ALPHA_MIN, ALPHA_MAX), c, s))
    u1, u2 = _lattice(lattice)
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    cosine = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1.0 - u1, 0.0))],
                      -1)
    x = np.concatenate([_ggx_points(w, *cp, lattice) for cp in comps]
                       + [np.broadcast_to(cosine, (d,) + cosine.shape)], axis=1)
    h = x + w[:, None, :]
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    q = (sum(_ggx_pdf(w, *cp, h) for cp in comps)
         + np.maximum(x[..., 2], 0.0) / np.pi) / (len(comps) + 1)
    wi = np.broadcast_to(w[:, None, :], x.shape).reshape(-1, 3)
    wo = x.reshape(-1, 3)
    lobes, n = layered_cached_lobes(wi, wo, options, cache)
    f = sum_statistical_lobes(wi, wo, options, lobes, n).reshape(x.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        weight = np.where((q > 0) & (x[..., 2] > 0), x[..., 2] / q, 0.0)
    f = np.where(np.isfinite(f), f, 0.0)
    return np.sum(f * weight[..., None], axis=1) / x.shape[1]


def statistical_cap_threshold(top_bound, stat_bound) -> float:
    """The cosine above which the cap is 1 in every direction: (i0 / (REFR_CAP_MU − 1))²
    (a hair above) for the lowest node row i0 from which on every row's largest A_top and
    A_stat bounds sum to at most 1 − THRESHOLD_SLACK in every channel (then the bilinear
    bounds between those rows do too); 0 if that is every row, 2 (never) if none."""
    s = top_bound.max(axis=1) + stat_bound.max(axis=1)            # (REFR_CAP_MU, 3)
    ok = np.all(s <= 1.0 - THRESHOLD_SLACK, axis=-1)
    tail = np.flip(np.logical_and.accumulate(np.flip(ok)))        # ok from row i on
    if not tail[-1]:
        return 2.0
    i0 = int(np.argmax(tail))
    return 0.0 if i0 == 0 else ((i0 + 1e-3) / (REFR_CAP_MU - 1)) ** 2


def _turned_back(layers, rows, c, s):
    """The packed stack with every interface (rows) turned by minus the angle (c, s)."""
    out = np.array(layers, np.float64)
    cp, sp = out[rows, LAYER_COS_PHI].copy(), out[rows, LAYER_SIN_PHI].copy()
    out[rows, LAYER_COS_PHI] = cp * c + sp * s
    out[rows, LAYER_SIN_PHI] = sp * c - cp * s
    return out


@functools.lru_cache(maxsize=STATISTICAL_CAPS_KEPT)
def _top_table(top: bytes):
    """refracted_cap_top_table of the packed top interface (bytes of its row): the same for
    every statistical option set with the exact top lobe, so computed once per top."""
    return refracted_cap_top_table(np.frombuffer(top, np.float64))


def statistical_cap_table(layers, n_layers, lut_fgd, lut_tir, options,
                          lattice=STAT_CAP_LATTICE) -> np.ndarray:
    """The cap table (STAT_CAP_SIZE,) of kernels/statistical_cap.h for the packed stack
    ``layers`` under option bits ``options``, over directions in the top interface's frame:
    that frame's cap entry (the identity)
    and the bound of A_top (refracted_cap_top_table; zeros without OPT_EXACT_TOP: then
    every lobe is statistical and capped); the bound of A_stat (REFR_CAP_MU, REFR_CAP_PHI,
    3) -- statistical_albedo at cos θ = u_i², φ_j = π j / REFR_CAP_PHI (one azimuth for a
    stack of isotropic interfaces, whose lobes are isotropic) times 1 + STAT_CAP_MARGIN,
    raised by the curvature margins in u and φ (refracted_curvature_bound) --; the
    threshold cosine (statistical_cap_threshold); the top interface's (cos φ, sin φ)."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    turn = layers[0, LAYER_COS_PHI], layers[0, LAYER_SIN_PHI]
    if first_statistical_lobe(options):
        frame, top_bound = _top_table(layers[0].tobytes())
        frame = np.concatenate([[1.0, 0.0], frame[2:]])     # directions come turned
    else:
        frame = np.array([1.0, 0.0, 1.0, 1.0, 0.0, 0.0])
        top_bound = np.zeros((REFR_CAP_MU, REFR_CAP_T, 3))
    rows = [r for r in range(n_layers) if int(layers[r, LAYER_KIND]) != LAYER_KIND_MEDIUM]
    iso = all(layers[r, LAYER_ALPHA_X] == layers[r, LAYER_ALPHA_Y] for r in rows)
    n_phi = 1 if iso else REFR_CAP_PHI
    # in the top interface's frame (statistical_cap turns w into it): the stack turned by
    # minus the top's angle, so that turning every layer leaves the table as it is
    phis = np.pi * np.arange(n_phi) / REFR_CAP_PHI
    w = refracted_cap_directions(refracted_cap_cosines(), phis)
    a = statistical_albedo(_turned_back(layers, rows, *turn), n_layers, lut_fgd, lut_tir,
                           options, w, lattice)
    a = np.broadcast_to(a.reshape(REFR_CAP_MU, n_phi, 3), (REFR_CAP_MU, REFR_CAP_PHI, 3))
    stat_bound = refracted_curvature_bound(
        refracted_curvature_bound(a * (1.0 + STAT_CAP_MARGIN), 0, False), 1, True)
    return np.concatenate([frame, top_bound.ravel(), stat_bound.ravel(),
                           [statistical_cap_threshold(top_bound, stat_bound)], turn])


def material_statistical_cap(material: Material, options: ModelOptions,
                             luts: dict | None = None) -> np.ndarray:
    """The cap table (STAT_CAP_SIZE,) float64, read-only, of ``material`` under the
    statistical ``options`` (statistical_cap_table), kept in memory and on disk like the
    refracted lobes' tables (brdfgen.host_tables); luts: name -> packed model LUT (None:
    the model's own)."""
    from .lut.model import model_luts
    if luts is None:
        luts = model_luts(options)
    dummy = np.zeros(1)
    fgd, tir = (np.asarray(luts.get(n, dummy), np.float64) for n in ("fgd", "tir"))
    packed = material.pack()

    def compute():
        return (statistical_cap_table(packed, len(material.layers), fgd, tir, options.bits()),)

    return cached_host_tables("statistical-cap", (packed, options.bits(), fgd, tir),
                              ("cap",), compute, __file__)[0]
