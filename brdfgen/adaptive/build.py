"""The fields of an RGL ``.bsdf`` file made from a material (Dupuy & Jakob 2018, "An
adaptive parameterization for efficient material acquisition and rendering").

Directions: the file is conditioned on ω_c, the direction a renderer arrives from
(Mitsuba's ``si.wi``, pbrt-v4's ``wo``: toward the viewer), and tabulates the other one,
ω_s (toward the light).  In brdfgen's convention (docs/design.md §1) that is
f(wi = ω_s, wo = ω_c); for reciprocal materials the order does not matter.

The parameterisation, per incident slice (φ_c, θ_c) of the ``phi_i`` × ``theta_i`` grid:

1. ``vndf`` holds, at the n × n nodes u = (u_θ, u_φ) of the unit square (θ = u_θ² π/2,
   φ = (2u_φ − 1)π, relative to φ_c for isotropic files), a density in u of the normals
   m; the renderer turns it into the inverse-CDF warp T: s ∈ [0, 1]² → u
   (adaptive/warp.py) and, conditioned on the slice, inverts it at every lookup.
   Dupuy & Jakob 2018 put the visible normals there, D(m) ⟨ω_c·m⟩ / σ(ω_c).  brdfgen
   writes ((1 − ε) D(m) + ε/π) · 2π² u_θ sin θ_m (the last factor is dω_m/du) with
   ε = :data:`DEFENSIVE_SHARE` — the same table for every slice — for two measured
   reasons (docs/formats.md): between slices the renderer blends the slices' inverse
   CDFs, and with a slice-independent warp the blended s of a normal is the s of that
   normal in both slices, so the colour data is interpolated between slices at the
   same m (the visible-normal warp moves m under a fixed s from slice to slice, which
   costs 2-5× in the 95th-percentile error of layered stacks); and the uniform share
   gives the far tails of a peaked lobe samples at all (without it, 40 % of the
   hemisphere of a brushed metal lands in one column of cells).
2. The colour data is tabulated in s: at the n × n nodes s of the *sample* square, the
   writer runs the renderer's T (the float64 replica, on the float32 table the file
   holds) to the normal m = m(T(s)), reflects ω_c about it to ω_s and stores
   f(ω_s, ω_c) cos θ_s · 4 σ(ω_c) / D(m) — Mitsuba's ``eval`` multiplies the
   interpolated value by ndf(u_m) / (4 sigma(u_c)) (``jacobian`` = 1), so at every node
   the renderer returns f cos θ_s exactly, and between nodes it interpolates the smooth
   ratio (F G2/G1 for one interface) instead of the peaked BRDF.  Nodes whose ω_s is
   below the horizon hold 0 (the ratio goes to 0 there with G2).
3. ``luminance``: the renderer samples it first (a 2D warp in s), then T, then reflects;
   its density is then ∝ luminance × T's density / (4 ⟨ω_c·m⟩ dω_m/du), so the node
   values are Y(colour) · D/((1 − ε)D + ε/π) · ⟨ω_c·m⟩ (Rec.709 Y), which samples
   ∝ Y(f cos θ_s), and 0 where ω_s is below the horizon.  The renderer normalises every
   slice, blends the slices of the neighbouring incident directions and rejects a
   sample whose reflected direction is below the horizon (measured.cpp ``sample``), so
   its density integrates over the upper hemisphere to 1 minus the blended mass that
   lies beyond *that* direction's horizon.  In an anisotropic file the normals are
   absolute, so the horizon's boundary in m turns with φ_c, and a slice's mass next to
   its own boundary lies beyond the boundary of the directions between it and its φ
   neighbours: 3.1 % of the mass at 85° for a brushed conductor whose narrow roughness
   lies in the plane of incidence, against 0.3 % at the slices themselves
   (docs/formats.md); isotropic files (φ_m relative to φ_c) lose ~0.1 %.  So each node
   is scaled by its *horizon support* v ∈ [0, 1] (:func:`horizon_support`: over the
   incident directions the renderer blends the slice at, the least blend-weighted share
   at which m reflects above the horizon), as HORIZON_FLOOR + (1 − HORIZON_FLOOR) v^p.
   A node whose reflection crosses the horizon close to its own slice, the part of
   the slice that the neighbouring directions reject, keeps little; one that crosses
   near the neighbour, where the slice's blend weight is small, keeps most.  The floor
   keeps the density positive wherever f is (a renderer that samples the BSDF alone
   stays unbiased).

D and σ (``ndf``, ``sigma``) come from :mod:`brdfgen.adaptive.ndf`; they are looked up
as bilinear interpolants of the float32 tables, exactly as the renderer does, so the
stored ratio divides by what the renderer multiplies by.

Symmetry (``brdfgen.tables.table_symmetries``, checked numerically): an isotropic
material gets one φ slice (``phi_i`` = [0]; the renderer then measures φ_m from φ_c);
an anisotropic one φ_c over [−π, 0] (``reduction`` 2, the half-turn symmetry every
stack of GGX interfaces has; Mitsuba folds ω_c to y ≤ 0) or, on request, over [−π, π]
(``reduction`` 1, the only one pbrt-v4 accepts).  Reduction 4 (Mitsuba folds x and y
separately) would need the two mirror symmetries, which brdfgen does not claim for
anisotropic stacks.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..material import BrdfgenWarning, Material
from ..options import ModelOptions
from . import ndf as ndf_mod
from .warp import Marginal2D, ParamGrid, phi_to_u, theta_to_u, u_to_phi, u_to_theta

__all__ = ["RGLResolution", "DEFAULT_RESOLUTION", "THETA_I_MAX", "build_fields",
           "incident_grid", "check_resolution", "default_ndf_method", "horizon_support",
           "reflects_above", "RGLLayout", "plan_layout", "request_layout"]

#: Largest tabulated incident elevation; beyond it the renderer uses the last slice
#: (its parameter interpolation clamps).  brdfgen.evaluate gives 0 at the horizon
#: itself, which the stored ratio does not (F G2/G1 has a finite limit).
THETA_I_MAX = math.radians(89.0)
#: Share of the sample square given to a uniform NDF (1/π) in the warp: the tails of a
#: peaked lobe get ~20 % of the samples instead of almost none (module docstring).
DEFENSIVE_SHARE = 0.2
#: The sampling map at a sample node is scaled by HORIZON_FLOOR + (1 − HORIZON_FLOOR) ·
#: v^HORIZON_POWER, v the node's horizon support (:func:`horizon_support`; module
#: docstring, 3.).  The power trades the mass the renderer rejects against the variance
#: of its samples (docs/formats.md); the floor bounds the sample weights f/pdf it adds
#: to 1/HORIZON_FLOOR of the untapered ones.
HORIZON_POWER = 4
HORIZON_FLOOR = 0.05
#: Incident directions per neighbouring interval (slice to neighbour, endpoints
#: included: HORIZON_SUBSTEPS + 1) at which :func:`horizon_support` tests the reflection.
HORIZON_SUBSTEPS = 4


@dataclass(frozen=True)
class RGLResolution:
    """theta_i: incident elevation slices over [0, THETA_I_MAX]; phi_i: incident azimuth
    slices over the reduced range (both ends included; 1 for isotropic materials);
    grid: n of the n × n ``vndf``/``luminance``/colour tables; ndf: (u_θ, u_φ) nodes of
    ``ndf``; sigma: (u_θ, u_φ) nodes of ``sigma`` (the φ count is 2 for isotropic
    materials, whose tables do not depend on φ)."""

    theta_i: int
    phi_i: int
    grid: int
    ndf: tuple = (512, 512)
    sigma: tuple = (64, 64)

    def to_json(self) -> dict:
        return {"theta_i": self.theta_i, "phi_i": self.phi_i, "grid": self.grid,
                "ndf": list(self.ndf), "sigma": list(self.sigma)}


#: Work memory of :func:`build_fields` per sample node of the φ row it holds (bytes):
#: directions, ratios, the evaluation's inputs and outputs in float64.  Writing the
#: default rotated-conductor file raised the peak RSS by 211 MiB: 71 MiB of fields and
#: ~0.95 kB per node of its 24 × 80² row; 1.5 kB leaves margin.
ROW_BYTES_PER_NODE = 1536
#: (theta_i, phi_i, grid) when none is given (docs/formats.md gives the measured errors).
DEFAULT_RESOLUTION = (24, 24, 80)


def check_resolution(resolution, isotropic: bool, name: str = "resolution") -> RGLResolution:
    """[theta_i, phi_i, grid] (or [theta_i, grid] for an isotropic material; a 3-entry
    list then ignores phi_i) → :class:`RGLResolution`."""
    if resolution is None:
        resolution = DEFAULT_RESOLUTION
    if isinstance(resolution, RGLResolution):
        return resolution
    if isinstance(resolution, (str, bytes)) or not hasattr(resolution, "__len__"):
        raise InputError(name, f"expected [theta_i, phi_i, grid], got {resolution!r}")
    res = list(resolution)
    for i, n in enumerate(res):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
            raise InputError(f"{name}[{i}]", f"sample counts must be integers, got {n!r}")
    if len(res) == 2 and isotropic:
        res = [res[0], 1, res[1]]
    if len(res) != 3:
        raise InputError(name, "give [theta_i, phi_i, grid] (an isotropic material may "
                         f"give [theta_i, grid]), got {len(res)} entries")
    theta_i, phi_i, grid = (int(n) for n in res)
    if not 2 <= theta_i <= 256:
        raise InputError(f"{name}[0]", f"theta_i slices must be in [2, 256], got {theta_i}")
    if not isotropic and not 2 <= phi_i <= 512:
        raise InputError(f"{name}[1]", f"phi_i slices must be in [2, 512], got {phi_i}")
    if not 4 <= grid <= 512:
        raise InputError(f"{name}[2]", f"grid must be in [4, 512], got {grid}")
    return RGLResolution(theta_i, 1 if isotropic else phi_i, grid)


def default_ndf_method(material: Material, options: ModelOptions) -> str:
    """"model" for a single interface evaluated as the exact microfacet lobe; "lobes"
    otherwise (docs/formats.md compares it with "retro" for the example stacks)."""
    return "lobes" if options.runs_recursion(material) else "model"


def incident_grid(res: RGLResolution, isotropic: bool, reduction: int):
    """(theta_i, phi_i) node values (radians, float32 as stored)."""
    # θ_k = θ_max sin(π/2 · k/(n − 1)): slices crowd toward grazing incidence, where
    # Fresnel and masking change fastest (measured better than uniform θ, docs/formats.md)
    theta = THETA_I_MAX * np.sin(0.5 * np.pi * np.linspace(0.0, 1.0, res.theta_i))
    if isotropic:
        phi = np.zeros(1)
    else:
        phi = np.linspace(-math.pi, -math.pi + 2.0 * math.pi / reduction, res.phi_i)
    return theta.astype(np.float32), phi.astype(np.float32)


def _symmetries(material, options, device, verify):
    from ..tables.spec import SYMMETRY_TOLERANCE, table_symmetries, verify_symmetries
    claims = table_symmetries(material, options)
    if not verify:
        return claims
    from ..cl.runtime import get_runtime
    dev = verify_symmetries(material, options, claims, device)
    tol = SYMMETRY_TOLERANCE["float64" if get_runtime(device).has_fp64 else "float32"]
    kept = []
    for name in claims:
        if dev[name] <= tol:
            kept.append(name)
        else:
            warnings.warn(f"material {material.name!r}: the {name} symmetry fails "
                          f"numerically (deviation {dev[name]:.3g} > {tol:g}); the .bsdf is "
                          "written without it", BrdfgenWarning, stacklevel=4)
    return tuple(kept)


def _ndf_table(material, options, method, shape, device):
    n_theta, n_phi = shape
    if method == "model":
        return ndf_mod.model_ndf(material.interfaces[0], n_theta, n_phi)
    if method == "retro":
        return ndf_mod.retro_ndf(material, n_theta, n_phi, options, device)
    return ndf_mod.lobe_ndf(material, n_theta, n_phi, options)


def _sigma_table(material, options, method, ndf, shape):
    n_theta, n_phi = shape
    w = ndf_mod.node_directions(n_theta, n_phi)
    if method == "model":
        return ndf_mod.ggx_projected_area(material.interfaces[0], w)
    return ndf_mod.projected_area(ndf, w)


def _direction(theta, phi):
    st = np.sin(theta)
    return np.stack(np.broadcast_arrays(st * np.cos(phi), st * np.sin(phi), np.cos(theta)), -1)


def sample_density(d_nodes, u_theta) -> np.ndarray:
    """The warp's node values: ((1 − DEFENSIVE_SHARE) D + DEFENSIVE_SHARE/π) times
    dω/du = 2π² u_θ sin θ, a density in u of the normals (the incident direction left
    out; module docstring)."""
    jac = 2.0 * np.pi ** 2 * u_theta * np.sin(u_to_theta(u_theta))
    return ((1.0 - DEFENSIVE_SHARE) * d_nodes + DEFENSIVE_SHARE / np.pi) * jac


def sampling_correction(d_m) -> np.ndarray:
    """D / ((1 − share) D + share/π): with it, luminance × the warp's density ∝ the
    colour data × D, i.e. the renderer samples ∝ f cos θ_s."""
    return d_m / ((1.0 - DEFENSIVE_SHARE) * d_m + DEFENSIVE_SHARE / np.pi)


def _sides(values, k: int, substeps: int):
    """The intervals of parameter values whose lookups blend slice k — [values[k − 1],
    values[k]] and [values[k], values[k + 1]] where they exist — each as (values, the
    renderer's blend weight of slice k there: the tent 1 − |v − values[k]| / length),
    ``substeps`` + 1 points, endpoints included.  One parameter value: ([v], [1])."""
    if values.size == 1:
        return [(values[k:k + 1], np.ones(1))]
    t = np.linspace(0.0, 1.0, substeps + 1)
    return [(values[k] + (values[j] - values[k]) * t, 1.0 - t)
            for j in (k - 1, k + 1) if 0 <= j < values.size]


def reflects_above(m, w_c) -> np.ndarray:
    """Whether reflecting w_c (..., 3) about the unit normals m (N, 3) gives a direction
    above the horizon: ⟨w_c·m⟩ > 0 and 2⟨w_c·m⟩ m_z − w_c,z > 0 (…, N)."""
    # written out rather than ``w_c @ m.T``: a 3-long inner product gains nothing from
    # BLAS, whose threads stall on a busy machine
    d = w_c[..., 0:1] * m[:, 0] + w_c[..., 1:2] * m[:, 1] + w_c[..., 2:3] * m[:, 2]
    return (d > 0.0) & (2.0 * d * m[:, 2] - w_c[..., 2:3] > 0.0)


def horizon_support(m, theta_i, phi_i, iso: bool, substeps: int = HORIZON_SUBSTEPS,
                    rows=None) -> np.ndarray:
    """(phi_i, theta_i, N) in [0, 1] (only the φ rows ``rows``, indices, when given):
    for each slice and sample normal m (N, 3; φ relative
    to φ_c if ``iso``), the least over the cells of the incident grid next to the slice
    (the renderer blends the slice inside each) of the blend-weighted share of the
    cell's incident directions at which m reflects above the horizon (module docstring,
    3.).  1 where it does everywhere around the slice; about the crossing's distance
    from the slice, in cell widths, where the horizon crosses m inside a cell."""
    theta_i = np.asarray(theta_i, np.float64)
    phi_i = np.asarray(phi_i, np.float64)
    rows = range(phi_i.size) if rows is None else list(rows)
    out = np.empty((len(rows), theta_i.size, m.shape[0]))
    for r, a in enumerate(rows):
        phi_sides = [(np.zeros(1), np.ones(1))] if iso else _sides(phi_i, a, substeps)
        for b in range(theta_i.size):
            share = np.ones(m.shape[0])
            for thetas, wt in _sides(theta_i, b, substeps):
                for phis, wp in phi_sides:
                    w = _direction(thetas[:, None], phis[None, :]).reshape(-1, 3)
                    h = (wt[:, None] * wp[None, :]).reshape(-1)
                    ok = reflects_above(m, w)
                    share = np.minimum(share, (h[:, None] * ok).sum(axis=0) / h.sum())
            out[r, b] = share
    return out


def _stored_ratio(material, options, w_c, w_s, mask, ndf_lookup, sig_c, iso, device,
                  precision) -> np.ndarray:
    """f(w_s, w_c) cos θ_s · 4 σ(w_c) / D(m) (slices, n², 3) where ``mask`` (else 0), m
    the half vector of the pair (the renderer's lookup: bilinear D and σ tables)."""
    out = np.zeros(w_s.shape)
    if not mask.any():
        return out
    from ..evaluate import evaluate
    wc_b = np.broadcast_to(w_c[:, None, :], w_s.shape)[mask]
    ws = w_s[mask]
    f = evaluate(material, ws, wc_b, device=device, options=options, precision=precision)
    m = ws + wc_b
    m /= np.linalg.norm(m, axis=1)[:, None]
    phi_m = np.arctan2(m[:, 1], m[:, 0])
    if iso:     # the renderer measures φ_m from φ_c
        phi_m = phi_m - np.arctan2(wc_b[:, 1], wc_b[:, 0])
    u = np.stack([theta_to_u(np.arccos(np.clip(m[:, 2], -1.0, 1.0))), phi_to_u(phi_m)], -1)
    u[:, 1] -= np.floor(u[:, 1])
    d_m = ndf_lookup.eval(u)
    sig = np.broadcast_to(sig_c[:, None], mask.shape)[mask]
    ratio = ws[:, 2] * 4.0 * sig / np.maximum(d_m, 1e-30)
    out[mask] = np.maximum(f, 0.0) * ratio[:, None]
    return out


@dataclass(frozen=True)
class RGLLayout:
    """What a file's shape follows from: the resolution (isotropic: one φ slice, 2-node
    φ tables), whether the material is written as isotropic, the φ reduction (1 or 2)
    and the NDF source."""

    resolution: RGLResolution
    isotropic: bool
    reduction: int
    ndf_method: str

    def to_json(self) -> dict:
        return {"resolution": self.resolution.to_json(), "isotropic": self.isotropic,
                "reduction": self.reduction, "ndf_method": self.ndf_method}

    @property
    def nodes(self) -> int:
        """Sample nodes of the 4D fields: phi_i × theta_i × grid²."""
        r = self.resolution
        return r.theta_i * r.phi_i * r.grid * r.grid

    def memory_bytes(self, n_channels: int = 3) -> int:
        """Peak memory of :func:`build_fields` (bytes, about): the float32 fields whole
        plus the work arrays of one φ row of slices (:data:`ROW_BYTES_PER_NODE`)."""
        r = self.resolution
        return self.file_bytes(n_channels) + \
            ROW_BYTES_PER_NODE * r.theta_i * r.grid * r.grid + (16 << 20)

    def file_bytes(self, n_channels: int = 3) -> int:
        """Size of the file (bytes, to within the description and metadata text, 64 KiB
        allowed): its float32 fields plus the container's headers and alignment."""
        r = self.resolution
        floats = (r.theta_i + r.phi_i + math.prod(r.ndf) + math.prod(r.sigma)
                  + self.nodes * (2 + n_channels) + (n_channels if n_channels != 3 else 0))
        return 4 * floats + 64 * 12 + (64 << 10)


def plan_layout(material: Material, options: ModelOptions, symmetries, resolution=None,
                ndf: str = "auto", reduction: int | None = None) -> RGLLayout:
    """The :class:`RGLLayout` of a request for a material with ``symmetries`` (names of
    brdfgen.tables.spec.SYMMETRIES); InputError naming ``resolution``, ``reduction`` or
    ``ndf`` for a request that cannot be written."""
    iso = "isotropy" in symmetries
    res = check_resolution(resolution, iso)
    if iso:
        res = RGLResolution(res.theta_i, 1, res.grid, (res.ndf[0], 2), (res.sigma[0], 2))
    if reduction is None:
        reduction = 1 if iso or "half_turn" not in symmetries else 2
    if isinstance(reduction, bool) or reduction not in (1, 2):
        raise InputError("reduction", f"{reduction!r} is not one of 1, 2 (4 needs mirror "
                         "symmetries brdfgen does not claim)")
    if reduction == 2 and "half_turn" not in symmetries:
        raise InputError("reduction", f"2 folds by the half-turn symmetry, which "
                         f"{material.name!r} does not have numerically")
    if resolution is None and not iso and reduction == 1:
        # the default keeps its φ spacing over the full turn: the sampling map's loss
        # beyond the horizon grows with it (module docstring, 3.)
        res = RGLResolution(res.theta_i, 2 * res.phi_i - 1, res.grid)
    method = default_ndf_method(material, options) if ndf == "auto" else ndf
    if method not in ndf_mod.NDF_METHODS:
        raise InputError("ndf", f"{ndf!r} is not one of auto, {', '.join(ndf_mod.NDF_METHODS)}")
    if method == "model" and options.runs_recursion(material):
        raise InputError("ndf", f"'model' is the NDF of a single interface; "
                         f"{material.name!r} runs the layered recursion: use 'lobes' or "
                         "'retro'")
    return RGLLayout(res, iso, 1 if iso else reduction, method)


def request_layout(material, options=None, resolution=None, ndf: str = "auto",
                   reduction: int | None = None) -> RGLLayout:
    """:func:`plan_layout` with the symmetries the material claims by construction
    (brdfgen.tables.spec.table_symmetries; no device work): the layout of its file when
    they hold numerically, as they do for every stack of GGX interfaces brdfgen models."""
    from ..tables.spec import table_symmetries
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    return plan_layout(material, options, table_symmetries(material, options), resolution,
                       ndf, reduction)


def build_fields(material: Material, options=None, *, resolution=None, ndf: str = "auto",
                 reduction: int | None = None, device=None, verify: bool = True,
                 precision: str = "float64") -> dict:
    """Every array of the file except the colour form and the description: returns
    {"theta_i", "phi_i", "ndf", "sigma", "vndf", "luminance", "rgb" (float32 arrays,
    the file's shapes), "info": {...}}.

    resolution: [theta_i, phi_i, grid] (:func:`check_resolution`).  ndf: "auto"
    (:func:`default_ndf_method`), "model", "retro" or "lobes".  reduction: None (2 for
    anisotropic materials), 1 or 2.  verify: check the symmetries numerically first.
    """
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    syms = _symmetries(material, options, device, verify)
    layout = plan_layout(material, options, syms, resolution, ndf, reduction)
    res, iso, reduction, method = layout.resolution, layout.isotropic, layout.reduction, \
        layout.ndf_method

    ndf_t = _ndf_table(material, options, method, res.ndf, device).astype(np.float32)
    sigma_t = _sigma_table(material, options, method, ndf_t.astype(np.float64),
                           res.sigma).astype(np.float32)
    ndf_lookup = Marginal2D(ndf_t, normalize=False, sampling=False)
    sigma_lookup = Marginal2D(sigma_t, normalize=False, sampling=False)
    theta_i, phi_i = incident_grid(res, iso, reduction)

    n = res.grid
    un = np.linspace(0.0, 1.0, n)
    u_grid = np.stack(np.meshgrid(un, un), -1).reshape(-1, 2)      # (x = u_θ, y = u_φ)
    warp_nodes = sample_density(ndf_lookup.eval(u_grid), u_grid[:, 0]).astype(np.float32)
    # one warp for every slice (see the module docstring): the sample nodes s of the
    # colour tables are the same grid, mapped to u by the renderer's inverse CDF
    u_m = Marginal2D(warp_nodes.reshape(n, n)).sample(u_grid)[0]
    m = _direction(u_to_theta(u_m[:, 0]), u_to_phi(u_m[:, 1]))       # φ relative if iso
    d_m = ndf_lookup.eval(u_m)
    correction = sampling_correction(d_m)
    theta64 = theta_i.astype(np.float64)
    u_theta = theta_to_u(theta64)
    lum = np.empty((phi_i.size, theta_i.size, n * n), np.float32)
    rgb = np.empty((phi_i.size, theta_i.size, 3, n * n), np.float32)
    # one φ row of slices at a time: the work arrays stay ~200 B per node of one row
    for a, phi in enumerate(phi_i.astype(np.float64)):
        # isotropic: the slice's ω_c at φ = 0, so relative and absolute φ_m agree
        w_c = _direction(theta64, phi)                                # (theta_i, 3)
        sig_c = sigma_lookup.eval(np.stack([u_theta, np.full_like(u_theta, phi_to_u(phi))],
                                           -1))
        cos_cm = w_c @ m.T                                            # (theta_i, n²)
        w_s = 2.0 * cos_cm[..., None] * m[None] - w_c[:, None, :]
        w_s /= np.linalg.norm(w_s, axis=-1, keepdims=True)
        above = (cos_cm > 0.0) & (w_c[:, None, 2] > 0.0) & (w_s[..., 2] > 0.0)
        # nodes whose ω_s is below the horizon hold 0: the ratio vanishes there with G2
        # (an odd continuation across the horizon measured worse: it leaks negative
        # values into the cells that the renderer's slice blending mixes)
        weight = _stored_ratio(material, options, w_c, w_s, above, ndf_lookup, sig_c, iso,
                               device, precision)
        row = ndf_mod.luminance(np.where(above[..., None], np.maximum(weight, 0.0), 0.0)) \
            * correction[None, :] * np.maximum(cos_cm, 0.0)
        # full weight only where every blended incident direction reflects above the
        # horizon (module docstring, 3.): the renderer rejects what lands below it
        support = horizon_support(m, theta_i, phi_i, iso, HORIZON_SUBSTEPS, rows=[a])[0]
        row *= HORIZON_FLOOR + (1.0 - HORIZON_FLOOR) * support ** HORIZON_POWER
        # a slice that reflects nothing still needs a samplable luminance map
        row[~(row.max(axis=1) > 0.0)] = 1.0
        lum[a] = row
        rgb[a] = np.moveaxis(weight, -1, 1)
    shape4 = (phi_i.size, theta_i.size, n, n)
    info = {"symmetries": list(syms), "isotropic": iso,
            "reduction": 1 if iso else reduction, "ndf_method": method,
            "resolution": res.to_json(), "theta_i_max_deg": math.degrees(THETA_I_MAX),
            "conditioned_on": "the renderer's incident direction (Mitsuba si.wi, pbrt wo: "
                              "toward the viewer) = brdfgen's wo",
            "values": "f(wi, wo) cos(theta_wi) * 4 sigma(wo) / D(m) at the sample nodes "
                      "(jacobian = 1)"}
    vndf = np.broadcast_to(warp_nodes.reshape(1, 1, n, n), shape4)
    return {"theta_i": theta_i, "phi_i": phi_i, "ndf": ndf_t, "sigma": sigma_t,
            "vndf": np.ascontiguousarray(vndf), "luminance": lum.reshape(shape4),
            "rgb": rgb.reshape(phi_i.size, theta_i.size, 3, n, n), "info": info}
