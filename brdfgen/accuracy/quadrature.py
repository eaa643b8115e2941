"""Bin averages of an analytic cosine-weighted lobe on the bins of ``mc_lobe``.

:func:`brdfgen.montecarlo.mc_lobe` reports the average of f cos θ over bins uniform in
θ ∈ [0, π/2] and φ ∈ [0, 2π).  The analytic model is compared on the same bins, so its
values must be bin *averages* too, not samples at bin centres: a GGX lobe of α = 0.01 is
about 1.5° wide (FWHM ≈ 2.6 α in-plane, see :func:`lobe_fwhm`), narrower than one bin.

The quadrature is the midpoint rule on a sub-grid of each bin, uniform in θ and φ, each
sub-cell weighted by its exact solid angle, with a sub-cell size chosen per bin: an eighth
of the narrowest lobe's width at the specular peak, growing with the distance d from the
peak as d/8 (a GGX lobe's tails fall like a power of the distance, so their relative
curvature scale is the distance itself).  The tests check it against the exact single
interface albedo and against its own refinement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BinQuadrature", "bin_edges", "lobe_quadrature", "lobe_fwhm", "LOBE_GRID",
           "LOBE_GRID_BIAS", "needs_lobe_component"]

#: Sub-cells per bin axis: at least 2 (a bin is never a single sample), at most 48.
N_SUB_MIN, N_SUB_MAX = 2, 48
#: Sub-cell size per radian of distance from the peak (the tails are resolved at a fixed
#: relative step).
D_STEP = 0.125
#: Sub-cell size at the peak per FWHM of the narrowest lobe (midpoint rule: 1.7 % low on
#: the pole bin of an α = 0.01 lobe at 1/4, 0.4 % at 1/8).
PEAK_STEP = 0.125
#: Visible-normal lattice per lobe component (G × G points) and the factor by which the
#: grid's density is counted in the MIS weight: with G = 128 and K = 4 the stripe of a
#: (0.2, 0.01) lobe at 80° integrates to 0.06 % (albedo) and 1 % (bins, rRMSE against
#: G = 384 with a 4× denser grid), a (0.5, 0.01) lobe to 0.03 % and 2 %.
LOBE_GRID = 128
LOBE_GRID_BIAS = 4.0
#: A lobe needs its own component when it is anisotropic (α_u/α_v above this) with a
#: narrow axis (α_v below LOBE_NARROW): isotropic lobes are resolved by the grid's peak
#: refinement, and broad lobes gain nothing (their lattice points would only add the
#: lattice's own bin-boundary error, 3-6 % measured for α = 0.3).
LOBE_ANISOTROPY, LOBE_NARROW = 1.5, 0.1


def needs_lobe_component(alpha_u, alpha_v) -> bool:
    """Whether a reflection lobe of (α_u, α_v) needs a lobe component of its own."""
    lo, hi = min(alpha_u, alpha_v), max(alpha_u, alpha_v)
    return lo < LOBE_NARROW and hi > LOBE_ANISOTROPY * lo


def bin_edges(n_theta: int, n_phi: int):
    """θ edges (n_theta + 1,) over [0, π/2], φ edges (n_phi + 1,) over [0, 2π] and the
    bins' solid angles (n_theta, n_phi) in sr -- exactly mc_lobe's."""
    theta = np.linspace(0.0, 0.5 * np.pi, n_theta + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, n_phi + 1)
    solid = (np.cos(theta[:-1]) - np.cos(theta[1:]))[:, None] * np.diff(phi)[None, :]
    return theta, phi, solid


def lobe_fwhm(alpha, cos_theta):
    """Angular full widths at half maximum (radians) of a GGX reflection lobe of roughness
    α lit at cos θ: (in the plane of incidence, across it).  D falls to half at
    tan θh = α sqrt(√2 − 1) ≈ 0.64 α; the reflected direction moves by 2 θh in the plane
    of incidence and by 2 cos θ θh across it."""
    w = 2.0 * 2.0 * 0.6436 * np.asarray(alpha, np.float64)
    return w, w * max(float(cos_theta), 0.05)


@dataclass
class BinQuadrature:
    """Points ``directions`` (P, 3) of the bins, each with its ``weight`` and its flat
    ``bin`` index (θ-major, like mc_lobe's ``values``): a bin's average of g is
    Σ weight · g over its points.  On the sub-cell grid alone a weight is the sub-cell's
    share of its bin's solid angle (the weights of one bin sum to 1); with lobe
    components it is the point's MIS weight over its density and the bin's solid angle."""

    n_theta: int
    n_phi: int
    theta_edges: np.ndarray
    phi_edges: np.ndarray
    solid_angle: np.ndarray
    directions: np.ndarray
    weight: np.ndarray
    bin: np.ndarray

    @property
    def size(self) -> int:
        return self.directions.shape[0]

    def bin_average(self, g) -> np.ndarray:
        """Bin averages (n_theta, n_phi, C) of point values g (P, C)."""
        g = np.asarray(g, np.float64)
        n = self.n_theta * self.n_phi
        out = np.stack([np.bincount(self.bin, self.weight * g[:, c], minlength=n)
                        for c in range(g.shape[1])], -1)
        return out.reshape(self.n_theta, self.n_phi, g.shape[1])

    def integral(self, g) -> np.ndarray:
        """∫ g dω over the hemisphere (C,) from point values g (P, C)."""
        return np.sum(self.bin_average(g) * self.solid_angle[..., None], axis=(0, 1))


def _angle_to(theta, phi, peak):
    """Great-circle angle (radians) from (θ, φ) to the unit vector ``peak``."""
    c = (np.sin(theta) * (np.cos(phi) * peak[0] + np.sin(phi) * peak[1])
         + np.cos(theta) * peak[2])
    return np.arccos(np.clip(c, -1.0, 1.0))


def lobe_quadrature(w, alpha_min: float, n_theta: int = 32, n_phi: int = 64,
                    refine: float = 1.0, lobes=(), lobe_grid: int = LOBE_GRID
                    ) -> BinQuadrature:
    """Quadrature points for bin averages of a lobe around the mirror direction of w.

    w: unit vector (3,) above the horizon (the fixed direction of the lobe); alpha_min:
    the narrowest GGX α among the lobes (≥ 1e-4); refine: scales the number of sub-cells
    per axis (1 = the default density, 2 = twice as many per axis); lobes: sharp
    anisotropic reflection lobes lit from w as (α_u, α_v, orientation in radians from x),
    each added as a lobe component of lobe_grid² visible normals (module docstring)."""
    w = np.asarray(w, np.float64)
    peak = np.array([-w[0], -w[1], w[2]])
    theta, phi, solid = bin_edges(n_theta, n_phi)
    width_theta, width_phi = lobe_fwhm(max(alpha_min, 1e-4), w[2])
    tc = 0.5 * (theta[:-1] + theta[1:])
    pc = 0.5 * (phi[:-1] + phi[1:])
    dt, dp = theta[1] - theta[0], phi[1] - phi[0]
    T, P = np.meshgrid(tc, pc, indexing="ij")
    # distance from the peak to the nearest point of the bin, at most: centre distance
    # minus the bin's half diagonal (in angle)
    half_diag = 0.5 * np.hypot(dt, np.sin(np.minimum(T + 0.5 * dt, 0.5 * np.pi)) * dp)
    d = np.maximum(_angle_to(T, P, peak) - half_diag, 0.0)
    # at the peak the θ direction is the plane of incidence, the φ direction across it
    step_t = np.maximum(PEAK_STEP * width_theta, D_STEP * d) / refine
    step_p = np.maximum(PEAK_STEP * width_phi, D_STEP * d) / refine
    arc_phi = np.sin(np.minimum(T + 0.5 * dt, 0.5 * np.pi)) * dp
    nt = np.clip(np.ceil(dt / step_t), N_SUB_MIN, N_SUB_MAX).astype(np.int64)
    nphi = np.clip(np.ceil(arc_phi / step_p), N_SUB_MIN, N_SUB_MAX).astype(np.int64)
    dirs, wts, bins = [], [], []
    for (i, j), a, b in zip(np.ndindex(n_theta, n_phi), nt.ravel(), nphi.ravel()):
        # sub-cells uniform in θ (a peak at the pole is resolved; uniform cos θ cells
        # would make the first one as wide as sqrt(Δμ)), each evaluated at its cos θ
        # midpoint and weighted by its exact solid angle
        te = theta[i] + np.arange(a + 1) / a * dt
        mu_edge = np.cos(te)
        mu = 0.5 * (mu_edge[:-1] + mu_edge[1:])
        share = (mu_edge[:-1] - mu_edge[1:]) / (mu_edge[0] - mu_edge[-1])
        ph = phi[j] + (np.arange(b) + 0.5) / b * dp
        M, F = np.meshgrid(mu, ph, indexing="ij")
        s = np.sqrt(np.maximum(1.0 - M * M, 0.0))
        dirs.append(np.stack([s * np.cos(F), s * np.sin(F), M], -1).reshape(-1, 3))
        wts.append(np.repeat(share / b, b))
        bins.append(np.full(a * b, i * n_phi + j, np.int64))
    q = BinQuadrature(n_theta, n_phi, theta, phi, solid, np.concatenate(dirs),
                      np.concatenate(wts), np.concatenate(bins))
    if len(lobes):
        q = _with_lobe_components(q, w, nt, nphi, lobes, lobe_grid)
    return q


def _grid_density(q, x, nt, nphi):
    """Points per steradian of the sub-cell grid at directions x (M, 3) -- 1/Ω of the
    sub-cell holding x -- and the flat bin index of x."""
    th = np.arccos(np.clip(x[:, 2], -1.0, 1.0))
    ph = np.mod(np.arctan2(x[:, 1], x[:, 0]), 2.0 * np.pi)
    dt, dp = q.theta_edges[1] - q.theta_edges[0], q.phi_edges[1] - q.phi_edges[0]
    i = np.clip((th / dt).astype(np.int64), 0, q.n_theta - 1)
    j = np.clip((ph / dp).astype(np.int64), 0, q.n_phi - 1)
    a, b = nt[i, j], nphi[i, j]
    k = np.clip(((th - q.theta_edges[i]) / dt * a).astype(np.int64), 0, a - 1)
    t0 = q.theta_edges[i] + k / a * dt
    return b / ((np.cos(t0) - np.cos(t0 + dt / a)) * dp), i * q.n_phi + j


def _lobe_points(w, alpha_u, alpha_v, psi, grid):
    """Reflections of a grid × grid midpoint lattice of visible normals of the lobe lit
    from w (only those above the horizon) and the lattice's density there (points/sr):
    grid² · D_w(h) / (4 w·h) (Heitz 2014 eq. 2 with the reflection Jacobian)."""
    from ..reference.frame import from_layer_frame, reflect, to_layer_frame
    from ..reference.microfacet_ggx import sample_ggx_vndf
    c, s = np.cos(psi), np.sin(psi)
    t = (np.arange(grid) + 0.5) / grid
    u1, u2 = (a.ravel() for a in np.meshgrid(t, t, indexing="ij"))
    wl = to_layer_frame(np.asarray(w, np.float64), c, s)
    x = reflect(wl, sample_ggx_vndf(np.broadcast_to(wl, (u1.size, 3)), alpha_u, alpha_v,
                                    u1, u2))
    x = from_layer_frame(x[x[:, 2] > 1e-7], c, s)
    return x / np.linalg.norm(x, axis=1)[:, None]


def _lobe_density(w, alpha_u, alpha_v, psi, grid, x):
    from ..reference.frame import dot, half_vector, to_layer_frame
    from ..reference.microfacet_ggx import ggx_vndf_pdf
    c, s = np.cos(psi), np.sin(psi)
    wl = np.broadcast_to(to_layer_frame(np.asarray(w, np.float64), c, s), x.shape)
    xl = to_layer_frame(x, c, s)
    hm = half_vector(wl, xl)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = ggx_vndf_pdf(wl, hm, alpha_u, alpha_v) / (4.0 * dot(wl, hm))
    return grid * grid * np.where(np.isfinite(p) & (p > 0.0), p, 0.0)


def _with_lobe_components(q, w, nt, nphi, lobes, grid):
    """q with the lobe components of ``lobes`` added (module docstring): every point
    weighted by its power-heuristic share over its own density, per bin solid angle."""
    pts = [q.directions] + [_lobe_points(w, au, av, psi, grid) for au, av, psi in lobes]
    x = np.concatenate(pts)
    source = np.concatenate([np.full(len(p), k) for k, p in enumerate(pts)])
    d_grid, bins = _grid_density(q, x, nt, nphi)
    dens = np.stack([d_grid] + [_lobe_density(w, au, av, psi, grid, x)
                                for au, av, psi in lobes])
    biased = dens.copy()
    biased[0] *= LOBE_GRID_BIAS
    own = np.arange(x.shape[0])
    share = biased[source, own] ** 2 / np.sum(biased ** 2, axis=0)
    wt = share / dens[source, own] / q.solid_angle.ravel()[bins]
    keep = wt > 0.0
    return BinQuadrature(q.n_theta, q.n_phi, q.theta_edges, q.phi_edges, q.solid_angle,
                         x[keep], wt[keep], bins[keep])
