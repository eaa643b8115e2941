"""Lobe width and orientation from projected-disc covariances (docs/accuracy.md, "What is
compared"): the (α_u, α_v, ψ) of the single GGX reflection lobe lit from w whose exit
directions have a given disc covariance.  The accuracy benchmark inverts the Monte Carlo
lobes with it (brdfgen/accuracy/roughness.py re-exports it), and ``brdfgen.lobes`` reports
the refracted model's deeper lobes with it as they leave the surface, so that both sides
of the comparison are the same quantity.

The model's lobe variances live in Belcour's h-space, not in the true variance of the
exit directions' projected-disc coordinates (ωx, ωy) that :func:`mc_lobe` measures, so
widths are compared as roughness: the true disc covariance of a *single* GGX reflection
lobe is computed with the same estimator as the Monte Carlo walk on one interface
(sample a visible normal from the incident direction, reflect, weight G2/G1 — F ≡ 1, the
shape of a GGX lobe of the model, which carries its energy separately; exits below the
horizon dropped) and inverted at the measured covariance Σ_k of each lobe.

Two departures from a literal "MC-tabulate V(α, μ) and invert each eigenvalue", both
measured in the tests:

- the single-lobe estimator runs on a stratified grid of the two uniforms instead of
  Philox numbers (:func:`single_lobe_moments`): the same estimand without noise, checked
  against mc_lobe on single interfaces;
- anisotropic lobes are not separable: the disc variance along one principal axis of an
  anisotropic GGX lobe depends on the other α too (the reflection mapping divides by
  1 + |slope|², Weier & Belcour 2020 tabulate σx over (αx, αy) for this reason).
  Inverting each eigenvalue against the isotropic table V(α, μ) alone is 30 % off
  for (α_u, α_v) = (0.3, 0.08), so the table inversion is only the start: a fixed-point
  iteration then matches the full 2×2 covariance of an anisotropic lobe with
  (α_u, α_v, ψ) (:func:`lobe_roughness`).

At oblique incidence a lobe is narrower across the plane of incidence than in it, so the
isotropic table holds both V∥ (along the incidence azimuth) and V⊥ (across it); an axis at
angle β from the plane of incidence is looked up in cos²β V∥ + sin²β V⊥.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .reference.frame import dot, from_layer_frame, reflect, to_layer_frame
from .reference.microfacet_ggx import sample_ggx_vndf, smith_g1, smith_g2

__all__ = ["ALPHA_GRID", "DiscVarianceTable", "tabulate_disc_variance", "single_lobe_moments",
           "lobe_roughness", "LobeRoughness", "incident_direction", "GRID",
           "exit_lobe_roughness", "EXIT_ALPHA_GRID", "EXIT_THETA_GRID"]

#: Roughness nodes of the table, log-spaced over 0.005 … 1 (the benchmark's lobes come out
#: between the smoothest coat, 0.01, and a rough base seen through a coat).
ALPHA_GRID = np.array([0.003, 0.005, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3,
                       0.4, 0.55, 0.7, 0.85, 1.0])
#: Strata per axis of the (u1, u2) grid of the single-lobe estimator (GRID² normals).
GRID = 160
#: Warp exponent of the first uniform toward the tail (p = 4: the moments converge to
#: 0.3 % on 160² strata for α = 0.01 … 0.3, measured against 640²).
TAIL_POWER = 4
#: Fixed-point iterations of the anisotropic inversion and its stopping tolerance, and the
#: largest whitened covariance residual accepted as a match (0.2 %).
ITERATIONS, TOLERANCE, MATCH = 12, 1e-4, 2e-3


def incident_direction(theta_deg: float, phi_deg: float = 0.0) -> np.ndarray:
    """Unit vector (3,) at polar angle θ and azimuth φ (degrees)."""
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


def single_lobe_moments(w, alpha_u, alpha_v, orientation_deg=0.0, grid: int = GRID,
                        fresnel=None):
    """Energy, mean (2,) and covariance (2, 2) of the disc coordinates (ωx, ωy) of one
    GGX reflection lobe lit from w (3,), weighted like mc_lobe's class 0: the forward
    walk's step on one interface (visible normal from w, reflect, weight G2/G1 times
    ``fresnel(cos θd)`` if given, else 1; exits below the horizon dropped), on a
    grid × grid stratified (midpoint) lattice of its two uniforms, the first warped
    toward the GGX tail.  orientation_deg: the
    lobe's u axis from x.  Returns (energy, mean, cov)."""
    w = np.asarray(w, np.float64)
    phi = np.radians(orientation_deg)
    c, s = np.cos(phi), np.sin(phi)
    t = (np.arange(grid) + 0.5) / grid
    # u1 → 1 are the steepest visible normals, GGX's heavy tail (the disc variance of an
    # α = 0.05 lobe is 6 % too large on a uniform 160² grid): strata crowd there through
    # u1 = 1 − (1 − t)^p, each weighted by du1/dt
    u1, u2 = (a.ravel() for a in np.meshgrid(1.0 - (1.0 - t) ** TAIL_POWER, t, indexing="ij"))
    jac = np.repeat(TAIL_POWER * (1.0 - t) ** (TAIL_POWER - 1), grid)
    wl = to_layer_frame(w, c, s)
    wm = sample_ggx_vndf(np.broadcast_to(wl, (u1.size, 3)), alpha_u, alpha_v, u1, u2)
    wo = reflect(wl, wm)
    up = wo[:, 2] > 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        wt = np.where(up, smith_g2(wl, wo, alpha_u, alpha_v)
                      / smith_g1(wl, alpha_u, alpha_v), 0.0)
    if fresnel is not None:
        wt = wt * fresnel(np.clip(dot(wl, wm), 0.0, 1.0))
    wt = np.where(up & np.isfinite(wt), wt * jac, 0.0)
    xy = from_layer_frame(wo, c, s)[:, :2]
    e = wt.sum()
    mean = (wt[:, None] * xy).sum(0) / e
    d = xy - mean
    cov = (wt[:, None, None] * d[:, :, None] * d[:, None, :]).sum(0) / e
    return e / u1.size, mean, cov


@dataclass
class DiscVarianceTable:
    """V∥, V⊥ (n_theta, n_alpha): disc variances of a single isotropic GGX reflection lobe
    lit from polar angle ``theta_deg`` (degrees) along / across the plane of incidence;
    ``alpha`` the roughness nodes (increasing)."""

    theta_deg: np.ndarray
    alpha: np.ndarray
    v_par: np.ndarray
    v_perp: np.ndarray

    def variance_curve(self, theta_deg: float, beta: float) -> np.ndarray:
        """V(α) on the nodes (n_alpha,) for an axis at β radians from the plane of
        incidence, linear in cos θ between the tabulated angles (clamped at the ends),
        made strictly increasing in α so the inversion is single-valued."""
        mu_nodes = np.cos(np.radians(self.theta_deg))
        order = np.argsort(mu_nodes)
        mu = np.cos(np.radians(theta_deg))
        vp = np.array([np.interp(mu, mu_nodes[order], self.v_par[order, j])
                       for j in range(self.alpha.size)])
        vq = np.array([np.interp(mu, mu_nodes[order], self.v_perp[order, j])
                       for j in range(self.alpha.size)])
        v = np.cos(beta) ** 2 * vp + np.sin(beta) ** 2 * vq
        v = np.maximum.accumulate(np.maximum(v, 1e-300))
        return v * (1.0 + 1e-9 * np.arange(v.size))

    def invert(self, variance: float, theta_deg: float, beta: float = 0.0):
        """(α, in_range): the roughness whose single isotropic lobe has disc variance
        ``variance`` along an axis at β from the plane of incidence (log α interpolated
        against log V); outside the table α is clamped to its ends, in_range False."""
        v = self.variance_curve(theta_deg, beta)
        if not variance > 0.0:
            return float(self.alpha[0]), False
        lv, x = np.log(v), np.log(variance)
        return (float(np.exp(np.interp(x, lv, np.log(self.alpha)))),
                bool(lv[0] <= x <= lv[-1]))

    def to_json(self) -> dict:
        return {"theta_deg": self.theta_deg.tolist(), "alpha": self.alpha.tolist(),
                "v_par": self.v_par.tolist(), "v_perp": self.v_perp.tolist()}


def tabulate_disc_variance(theta_deg, alpha=ALPHA_GRID, grid: int = GRID) -> DiscVarianceTable:
    """Tabulate V∥, V⊥ of single isotropic lobes lit at azimuth 0 from each θ (degrees)
    for each α of ``alpha`` with :func:`single_lobe_moments` (x is the plane of
    incidence)."""
    theta_deg = np.atleast_1d(np.asarray(theta_deg, np.float64))
    alpha = np.asarray(alpha, np.float64)
    vp = np.zeros((theta_deg.size, alpha.size))
    vq = np.zeros_like(vp)
    for i, t in enumerate(theta_deg):
        w = incident_direction(t)
        for j, a in enumerate(alpha):
            _, _, cov = single_lobe_moments(w, a, a, grid=grid)
            vp[i, j], vq[i, j] = cov[0, 0], cov[1, 1]
    return DiscVarianceTable(theta_deg, alpha, vp, vq)


@dataclass
class LobeRoughness:
    """Roughness of a measured lobe: α_u ≥ α_v along its principal axes, the u axis at
    ``orientation_deg`` from x (in [−90, 90)); ``anisotropic`` when α_u/α_v > 1.25 and
    the covariance's principal axes are resolved beyond 3 standard errors (else the
    orientation is meaningless); ``in_range`` when the inversion stayed inside the table
    and converged."""

    alpha_u: float
    alpha_v: float
    orientation_deg: float
    anisotropic: bool
    in_range: bool


def fold_line_deg(psi):
    """An axis is a line: fold an angle in degrees to [−90, 90)."""
    return (np.asarray(psi, np.float64) + 90.0) % 180.0 - 90.0


def _table_guess(cov, w, table):
    """(α_u, α_v, ψ radians, in_range) from the isotropic table: each eigenvalue of cov
    inverted along its own eigenvector's angle to the plane of incidence."""
    lam, vec = np.linalg.eigh(0.5 * (cov + cov.T))
    e_max = vec[:, 1]
    theta = float(np.degrees(np.arccos(np.clip(w[2], -1.0, 1.0))))
    phi_w = float(np.arctan2(w[1], w[0])) if np.hypot(w[0], w[1]) > 1e-9 else 0.0
    psi = float(np.arctan2(e_max[1], e_max[0]))
    au, ok_u = table.invert(lam[1], theta, psi - phi_w)
    av, ok_v = table.invert(lam[0], theta, psi - phi_w + 0.5 * np.pi)
    return au, av, psi, ok_u and ok_v


def _whitened_residual(cov_target):
    """r(Σ) = the three entries (a, b, c) of L⁻¹ (Σ − Σ_target) L⁻ᵀ, L the Cholesky factor
    of Σ_target: relative errors along the target's own axes, dimensionless."""
    chol = np.linalg.cholesky(cov_target + 1e-30 * np.eye(2))
    inv = np.linalg.inv(chol)

    def residual(cov):
        d = inv @ (cov - cov_target) @ inv.T
        return np.array([d[0, 0], d[0, 1], d[1, 1]])
    return residual


def lobe_roughness(cov, cov_se, w, table: DiscVarianceTable, grid: int = GRID // 2,
                   fresnel=None) -> LobeRoughness:
    """Invert a disc covariance cov (2, 2) with its standard errors cov_se (2, 2) (from
    mc_lobe) of a lobe lit from w (3,) into the (α_u, α_v, orientation) of the single GGX
    lobe with the same covariance.

    Start from the isotropic table (:meth:`DiscVarianceTable.invert` per eigenvalue),
    then iterate x ← x + T(Σ_target) − T(Σ(x)) on x = (log α_u, log α_v, ψ), with T the
    table inversion and Σ(x) the anisotropic lobe's covariance by
    :func:`single_lobe_moments`: T is a good approximate inverse of Σ, so this usually
    converges in a few steps.  Where it does not (grazing light clips a rotated lobe at the
    horizon), a least-squares solve on the whitened covariance residual finishes it.
    fresnel: optional weight of the single lobe as a function of cos θd (see
    :func:`single_lobe_moments`); None = a constant-weight GGX lobe.
    in_range is False when the match is worse than 0.2 % or α hits the table's ends."""
    from scipy.optimize import least_squares
    cov = 0.5 * (np.asarray(cov, np.float64) + np.asarray(cov, np.float64).T)
    w = np.asarray(w, np.float64)
    lo, hi = np.log(table.alpha[0]), np.log(table.alpha[-1])
    au0, av0, psi0, ok = _table_guess(cov, w, table)
    residual = _whitened_residual(cov)

    def forward(x):
        return single_lobe_moments(w, np.exp(x[0]), np.exp(x[1]), np.degrees(x[2]),
                                   grid=grid, fresnel=fresnel)[2]

    target = np.log([au0, av0])
    x = np.array([target[0], target[1], psi0])
    best, best_r = x.copy(), np.inf
    for _ in range(ITERATIONS):
        c_fwd = forward(x)
        r = float(np.max(np.abs(residual(c_fwd))))
        if r < best_r:
            best, best_r = x.copy(), r
        if r < TOLERANCE:
            break
        fu, fv, fpsi, _ = _table_guess(c_fwd, w, table)
        x[:2] = np.clip(x[:2] + target - np.log([fu, fv]), lo, hi)
        # an isotropic lobe has no axis: leave the angle where it is meaningless
        if abs(x[0] - x[1]) > 0.05:
            x[2] += np.angle(np.exp(2j * (psi0 - fpsi))) / 2.0     # lines: wrap to ±90°
    if best_r > MATCH:
        sol = least_squares(lambda y: residual(forward(y)), best,
                            bounds=([lo, lo, best[2] - np.pi], [hi, hi, best[2] + np.pi]),
                            diff_step=1e-3, max_nfev=80)
        r = float(np.max(np.abs(sol.fun)))
        if r < best_r:
            best, best_r = sol.x, r
    au, av, psi = float(np.exp(best[0])), float(np.exp(best[1])), float(best[2])
    at_end = min(best[0], best[1]) <= lo + 1e-6 or max(best[0], best[1]) >= hi - 1e-6
    if av > au:
        au, av, psi = av, au, psi + 0.5 * np.pi
    lam = np.linalg.eigvalsh(cov)
    se = float(np.sqrt(np.sum(np.asarray(cov_se, np.float64) ** 2)))
    aniso = bool(au > 1.25 * av and (lam[1] - lam[0]) > 3.0 * se)
    return LobeRoughness(au, av, float(fold_line_deg(np.degrees(psi))), aniso,
                         bool(best_r <= MATCH and not at_end))


#: Roughness nodes and polar angles (degrees) of the table :func:`exit_lobe_roughness`
#: starts from: the model's whole α range (brdfgen/conventions.py ALPHA_MIN … ALPHA_MAX),
#: log-spaced, and angles crowding toward grazing light, where the lobes change fastest.
#: The table is only the start of the inversion (which then matches the covariance at w
#: itself), so it is coarse: built once per process on GRID // 2 strata.
EXIT_ALPHA_GRID = np.geomspace(1e-4, 1.0, 25)
EXIT_THETA_GRID = np.array([0.0, 20.0, 40.0, 55.0, 65.0, 72.0, 78.0, 83.0, 87.0, 89.5])


@lru_cache(maxsize=1)
def _exit_table() -> DiscVarianceTable:
    return tabulate_disc_variance(EXIT_THETA_GRID, EXIT_ALPHA_GRID, grid=GRID // 2)


def exit_lobe_roughness(cov, w) -> LobeRoughness:
    """(α_u, α_v, orientation) of the single GGX reflection lobe lit from w (3,) whose exit
    directions have the disc covariance cov (2, 2) (:func:`lobe_roughness`, started from
    a table over :data:`EXIT_THETA_GRID` × :data:`EXIT_ALPHA_GRID`); ``anisotropic`` is
    α_u/α_v > 1.25 (an exact covariance has no standard error)."""
    return lobe_roughness(cov, np.zeros((2, 2)), np.asarray(w, np.float64).reshape(3),
                          _exit_table())
