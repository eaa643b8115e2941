"""Microfacet statistics of a material for the adaptive parameterisation: the NDF D(m)
and the projected area σ(ω) = ∫ D(m) ⟨ω·m⟩ dm (Dupuy & Jakob 2018, §3-4).

In the ``.bsdf`` format, D and σ fix where the samples go (the VNDF warp D_ω(m) =
D(m) ⟨ω·m⟩ / σ(ω), Heitz 2014) and the stored colour data is the BRDF divided by
D(m) / (4 σ(ωi)): any positive D gives exact values at the nodes, and the closer D is to
the material's own reflection, the smoother the stored ratio and the smaller the error
between nodes.  Three sources:

``model``
    a single interface: its anisotropic GGX D (rotated into the surface frame) and the
    closed-form σ(ω) = (cos θ + sqrt(cos²θ + α_x² ω_x² + α_y² ω_y²)) / 2 in the layer
    frame (cos θ (1 + Λ(ω)), Heitz 2014 eq. 72, rewritten without the division at the
    horizon).
``retro``
    the power iteration of Dupuy, Heitz, Iehl, Poulin & Ostromoukhov 2015 ("Extracting
    microfacet-based BRDF parameters from arbitrary materials with power iterations"):
    with G(ω, ω) = G1(ω) = cos θ / σ(ω), the retro-reflection f(ω, ω) = F D(ω) /
    (4 cos θ σ(ω)), so D is the leading eigenvector of D ↦ 4 cos θ f(ω, ω) σ[D](ω)
    (their eq. 9); iterated on a coarse grid from D₀ = 1/π, normalised each step so
    ∫ D cos θ dω = 1, then evaluated on the fine grid with the coarse σ.  It uses only
    ``brdfgen.evaluate``, so it works for every stack.
``lobes``
    the layered model's own lobes (:func:`brdfgen.lobes`): the mixture
    Σ_k Y(ē_k) D_k(m) / Σ_k Y(ē_k) of their anisotropic GGX NDFs (roughness and
    orientation at normal incidence), each weighted by its energy averaged over the
    recursion cosines :data:`LOBE_MU`.  The default for layered stacks: the file spans
    every θd, and a coat's share of the reflection grows with θd (Fresnel), which the
    retro-reflection — and the lobes at μ0 = 1 — see at θd = 0 only; with the averaged
    weights the stored ratio varies less between a coat's peak and the base lobe
    (95th-percentile error 12 % vs 18 % for the car-paint stack, 4.9 % vs 6.7 % for the
    lacquered gold, docs/formats.md).  In the default half-vector recursion the
    retro-reflection of ``retro`` *is* the θd = 0 configuration, and the two measured
    alike (18.5 % / 6.7 %).

σ of a tabulated D is integrated numerically (:func:`projected_area`) with the
trapezoidal rule on the (u_θ, u_φ) node grid of the format, dω = 2π² u_θ sin θ du_θ du_φ.
"""

from __future__ import annotations

import math

import numpy as np

from ..material import Interface, Material
from ..reference.frame import to_layer_frame
from ..reference.microfacet_ggx import ggx_d
from .warp import u_to_phi, u_to_theta

__all__ = ["NDF_METHODS", "node_directions", "ggx_ndf", "ggx_projected_area",
           "projected_area", "normalize_ndf", "retro_ndf", "lobe_ndf", "luminance"]

NDF_METHODS = ("model", "retro", "lobes")
#: Rec.709 luminance weights of linear RGB (ITU-R BT.709; the file's colours are linear
#: Rec.709 as everywhere in brdfgen, docs/design.md §1).
REC709_Y = np.array([0.2126, 0.7152, 0.0722])
#: Coarse grid (u_θ nodes, u_φ nodes) of the power iteration and its iteration count;
#: D changes by < 1e-6 (relative, max) between the last two iterations on the example
#: stacks (tests/test_rgl.py).
RETRO_GRID = (48, 48)
RETRO_ITERATIONS = 40
#: Recursion cosines μ0 over which the ``lobes`` mixture averages each lobe's energy.
LOBE_MU = (1.0, 0.8, 0.6, 0.4, 0.2)
#: φ nodes of the projected-area quadrature of an isotropic (2-node) D table.
ISOTROPIC_PHI_NODES = 257
#: D is floored at this fraction of its largest value: the stored colour data divides
#: by it.
NDF_FLOOR = 1e-9


def luminance(rgb) -> np.ndarray:
    return np.asarray(rgb, np.float64) @ REC709_Y


def node_directions(n_theta: int, n_phi: int, phi_offset: float = 0.0) -> np.ndarray:
    """Unit vectors (n_phi, n_theta, 3) at the nodes u = (i/(n_theta − 1),
    j/(n_phi − 1)) of the format's square: θ = u_θ² π/2, φ = (2u_φ − 1)π + phi_offset."""
    theta = u_to_theta(np.linspace(0.0, 1.0, n_theta))
    phi = u_to_phi(np.linspace(0.0, 1.0, n_phi)) + phi_offset
    st, ct = np.sin(theta), np.cos(theta)
    return np.stack(np.broadcast_arrays(st[None, :] * np.cos(phi)[:, None],
                                        st[None, :] * np.sin(phi)[:, None],
                                        ct[None, :]), -1)


def _layer_frame(w, interface: Interface):
    phi = math.radians(interface.rotation_deg)
    return to_layer_frame(w, math.cos(phi), math.sin(phi))


def ggx_ndf(interface: Interface, m) -> np.ndarray:
    """The interface's GGX D(m) (1/sr) at surface-frame normals m (..., 3)."""
    return ggx_d(_layer_frame(m, interface), interface.alpha_x, interface.alpha_y)


def ggx_projected_area(interface: Interface, w) -> np.ndarray:
    """σ(ω) = ∫ D(m) ⟨ω·m⟩ dm of the interface's GGX for ω (..., 3) with ω_z ≥ 0."""
    wl = _layer_frame(w, interface)
    z = np.maximum(wl[..., 2], 0.0)
    q = (interface.alpha_x * wl[..., 0]) ** 2 + (interface.alpha_y * wl[..., 1]) ** 2
    return 0.5 * (z + np.sqrt(z * z + q))


def _trapezoid(n: int) -> np.ndarray:
    w = np.full(n, 1.0 / (n - 1))
    w[[0, -1]] *= 0.5
    return w


def quadrature_weights(n_theta: int, n_phi: int) -> np.ndarray:
    """Solid-angle weights (n_phi, n_theta) of the trapezoidal rule on the node grid
    (the u_φ = 0 and 1 nodes are the same azimuth; each gets half its column's weight)."""
    ut = np.linspace(0.0, 1.0, n_theta)
    jac = 2.0 * np.pi ** 2 * ut * np.sin(u_to_theta(ut))
    return _trapezoid(n_phi)[:, None] * (_trapezoid(n_theta) * jac)[None, :]


def normalize_ndf(d: np.ndarray) -> np.ndarray:
    """D (n_phi, n_theta) on the node grid scaled so ∫ D cos θ dω = 1 (quadrature)."""
    n_phi, n_theta = d.shape
    cos_t = np.cos(u_to_theta(np.linspace(0.0, 1.0, n_theta)))
    total = float(np.sum(d * cos_t[None, :] * quadrature_weights(n_theta, n_phi)))
    return d / total


def projected_area(d: np.ndarray, w, chunk: int = 1 << 22) -> np.ndarray:
    """σ(ω) = Σ_m D(m) max(0, ω·m) Δω_m for the node-grid D (n_phi, n_theta) at
    directions w (..., 3)."""
    if d.shape[0] == 2:
        # a φ-independent (isotropic) table is stored on 2 φ nodes; ⟨ω·m⟩ is not, so the
        # φ integral needs a real grid
        d = np.repeat(d[:1], ISOTROPIC_PHI_NODES, axis=0)
    n_phi, n_theta = d.shape
    m = node_directions(n_theta, n_phi).reshape(-1, 3)
    dw = (d * quadrature_weights(n_theta, n_phi)).ravel()
    keep = dw > 0
    m, dw = m[keep], dw[keep]
    w = np.asarray(w, np.float64)
    flat = w.reshape(-1, 3)
    out = np.empty(flat.shape[0])
    step = max(1, chunk // max(1, m.shape[0]))
    for s in range(0, flat.shape[0], step):
        out[s:s + step] = np.maximum(flat[s:s + step] @ m.T, 0.0) @ dw
    return out.reshape(w.shape[:-1])


def _retro(material: Material, w, options, device) -> np.ndarray:
    """Luminance of the retro-reflection f(ω, ω) (1/sr) at directions w (..., 3)."""
    from ..evaluate import evaluate
    w = np.asarray(w, np.float64)
    flat = w.reshape(-1, 3).copy()
    flat[:, 2] = np.maximum(flat[:, 2], 0.0)
    flat /= np.linalg.norm(flat, axis=1)[:, None]
    f = evaluate(material, flat, flat, device=device, options=options)
    return luminance(f).reshape(w.shape[:-1])


def retro_ndf(material: Material, n_theta: int, n_phi: int, options=None, device=None,
              grid=RETRO_GRID, iterations: int = RETRO_ITERATIONS) -> np.ndarray:
    """D (n_phi, n_theta) from the retro-reflection by Dupuy et al. 2015's power
    iteration (module docstring), normalised."""
    gt, gp = grid
    if material.is_isotropic:
        gp = 2
    wc = node_directions(gt, gp)
    cos_c = np.maximum(wc[..., 2], 0.0)
    retro_c = 4.0 * cos_c * _retro(material, wc, options, device)
    d = normalize_ndf(np.full((gp, gt), 1.0 / np.pi))
    for _ in range(iterations):
        d = normalize_ndf(np.maximum(retro_c * projected_area(d, wc), 0.0) + 1e-300)
    # the fine table: D(ω) = 4 cos θ f(ω, ω) σ(ω), σ from the converged coarse D
    # (σ is smooth; interpolating it bilinearly in u costs nothing measurable)
    wf = node_directions(n_theta, n_phi)
    sig_c = projected_area(d, wc)
    sig_f = _bilinear_nodes(sig_c, n_theta, n_phi)
    fine = 4.0 * np.maximum(wf[..., 2], 0.0) * _retro(material, wf, options, device) * sig_f
    return _floored(normalize_ndf(fine))


def _bilinear_nodes(table: np.ndarray, n_theta: int, n_phi: int) -> np.ndarray:
    """A node table (h, w) over [0, 1]² resampled at the nodes of an n_phi × n_theta
    grid (bilinear)."""
    h, w = table.shape
    x = np.linspace(0.0, 1.0, n_theta) * (w - 1)
    y = np.linspace(0.0, 1.0, n_phi) * (h - 1)
    x0 = np.minimum(x.astype(np.int64), w - 2)
    y0 = np.minimum(y.astype(np.int64), h - 2)
    fx, fy = (x - x0)[None, :], (y - y0)[:, None]
    t = table
    return ((t[y0][:, x0] * (1 - fx) + t[y0][:, x0 + 1] * fx) * (1 - fy)
            + (t[y0 + 1][:, x0] * (1 - fx) + t[y0 + 1][:, x0 + 1] * fx) * fy)


def lobe_ndf(material: Material, n_theta: int, n_phi: int, options=None) -> np.ndarray:
    """D (n_phi, n_theta): the luminance-weighted mixture of the layered model's lobes at
    normal incidence (module docstring), normalised."""
    from ..layered import lobes
    m = node_directions(n_theta, n_phi)
    total = np.zeros(m.shape[:-1])
    weight = 0.0
    energy = {}
    for mu in LOBE_MU:
        w = np.array([math.sqrt(1.0 - mu * mu), 0.0, mu])
        for k, lobe in enumerate(lobes(material, w, options)):
            energy.setdefault(k, []).append(float(luminance(lobe.energy)))
    for k, lobe in enumerate(lobes(material, np.array([0.0, 0.0, 1.0]), options)):
        y = float(np.mean(energy[k]))
        if not y > 0:
            continue
        ggx = Interface("dielectric", (1.0,) * 3, alpha_x=lobe.alpha_u, alpha_y=lobe.alpha_v,
                        rotation_deg=lobe.orientation_deg)
        total += y * ggx_ndf(ggx, m)
        weight += y
    if not weight > 0:
        total = np.full(m.shape[:-1], 1.0 / np.pi)
    return _floored(normalize_ndf(total))


def model_ndf(interface: Interface, n_theta: int, n_phi: int) -> np.ndarray:
    """The interface's own GGX D on the node grid (n_phi, n_theta), 1/sr."""
    return _floored(ggx_ndf(interface, node_directions(n_theta, n_phi)))


def _floored(d: np.ndarray) -> np.ndarray:
    return np.maximum(d, NDF_FLOOR * float(np.max(d)))
