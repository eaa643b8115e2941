"""float32 against float64 near the horizon, per angle range (issue 15), and the valid
inputs that overflow float32 (brdfgen/precision.py).

Error measure: |f32 − f64| / max(f64, 1e-3 · max f64 of the draw) over RGB, float32 and
float64 both through brdfgen.evaluate (the float64 kernels match the NumPy twin to 1e-9,
tests/test_eval_pairs.py, test_lobe_cache.py).  Per range of θ the pairs are drawn with
both directions in the range (the hardest case: both grazing), near and on the specular
peak, and with one direction in the range and the other anywhere (_pairs).  The bounds
are the measured worst (``-m slow``: 10⁶ pairs per range and material) with headroom; the
default suite draws 4096 pairs per range.  What bounds float32 at the horizon: a float32
direction with |x| ≈ 1 resolves angles of ~6e-8 rad, which against 90° − θ = 1.7e-5 rad
(θ = 89.999°) is a relative error of 4e-3 in the half vector's tilt before any arithmetic,
amplified by D's slope: float32 gave 0.57 relative at 89.9999° on the peak of a single Au
α = 0.05 interface, 3.7 at 89.99999°.  The per-pair kernels therefore take the half
vector formed from the caller's float64 directions (kernels/eval_pairs.cl load_pairs);
the other cancellations (G2 at grazing: written over 2 / (|zo| si + |zi| so); the
dielectric Fresnel near η = 1) add less than the bounds.
"""

import os

import numpy as np
import pytest

import brdfgen
from brdfgen.errors import InputError
from brdfgen.material import Material

#: (θ from, θ to) in degrees → the bound of the error measure above.  Measured worst over
#: 10⁶ pairs per range and material (-m slow): ≤ 1.3e-6 in every range; before the half
#: vector came from the float64 directions: 5.4e-5, 5.1e-4, 5.3e-3, 3.5e-2 and 0.75.
BOUNDS = {(0.0, 80.0): 1e-5, (80.0, 89.0): 1e-5, (89.0, 89.9): 1e-5, (89.9, 89.99): 1e-5,
          (89.99, 90.0): 1e-5}

MATERIALS = {
    "au_alpha_0.05": {"layers": [{"type": "conductor", "ior": "Au", "alpha": 0.05}]},
    "glass_alpha_0.01": {"layers": [{"type": "dielectric", "ior": 1.5, "alpha": [0.01, 0.03],
                                     "rotation_deg": 25}]},
    "coated_stack": {"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": 0.05},
        {"type": "medium", "thickness": 0.1, "sigma_a": [0.1, 0.2, 0.3]},
        {"type": "dielectric", "ior": 1.8, "alpha": [0.1, 0.04], "rotation_deg": 30},
        {"type": "medium", "thickness": 0.1, "sigma_a": [0.3, 0.2, 0.1]},
        {"type": "conductor", "ior": "Au", "alpha": [0.2, 0.05], "rotation_deg": -40}]},
}


def _direction(theta_deg, phi):
    t = np.radians(theta_deg)
    return np.stack([np.sin(t) * np.cos(phi), np.sin(t) * np.sin(phi), np.cos(t)], -1)


def _pairs(rng, n, lo, hi):
    """n pairs in three equal parts: both θ in [lo, hi) at azimuths near the mirror one
    (φo = φi + π + N(0, 0.2)); both θ in [lo, hi) on the specular peak itself (φo = φi + π
    + N(0, 1e-3), θo within 10 % of the range's width of θi); one θ in [lo, hi) and the
    other direction uniform on the hemisphere."""
    c = rng.uniform(np.cos(np.radians(hi)), np.cos(np.radians(lo)), (2, n))
    th = np.degrees(np.arccos(c))
    third = n // 3
    th[1, third:2 * third] = np.clip(th[0, third:2 * third] + rng.normal(
        0.0, 0.1 * (hi - lo), third), lo, np.nextafter(hi, lo))
    spread = np.where(np.arange(n) < third, 0.2, 1e-3)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    wi = _direction(th[0], phi)
    wo = _direction(th[1], phi + np.pi + rng.normal(0.0, 1.0, n) * spread)
    m = n - 2 * third
    u = rng.normal(size=(m, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    u[:, 2] = np.abs(u[:, 2])
    swap = rng.random(m) < 0.5
    wo[2 * third:] = np.where(swap[:, None], wi[2 * third:], u)
    wi[2 * third:] = np.where(swap[:, None], u, wi[2 * third:])
    return wi, wo


def float32_error(material, wi, wo) -> float:
    f64 = brdfgen.evaluate(material, wi, wo, precision="float64")
    f32 = brdfgen.evaluate(material, wi, wo, precision="float32").astype(np.float64)
    assert np.all(np.isfinite(f32)) and np.all(f32 >= 0)
    floor = 1e-3 * max(float(f64.max()), 1e-300)
    return float(np.max(np.abs(f32 - f64) / np.maximum(f64, floor)))


def _check(rng, n, report=None):
    for name, spec in MATERIALS.items():
        m = Material.from_dict(spec, name=name)
        for (lo, hi), bound in BOUNDS.items():
            err = max(float32_error(m, *_pairs(rng, min(n, 1 << 18), lo, hi))
                      for _ in range(max(1, n // (1 << 18))))
            if report is not None:
                report.append(f"{name} θ ∈ [{lo}, {hi})°: {err:.2e} (bound {bound:.0e})")
            assert err <= bound, (name, lo, hi, err)


def test01_short_draw(runtime, rng):
    _check(rng, 4096)


@pytest.mark.slow
def test02_one_million_pairs_per_range(runtime, rng):
    """≥ 10⁶ pairs per angle range and material; the measured worst errors are printed
    (and written to $BRDFGEN_F32_REPORT when set)."""
    report = []
    try:
        _check(rng, 1 << 20, report)
    finally:
        print("\n".join(report))
        if os.environ.get("BRDFGEN_F32_REPORT"):
            with open(os.environ["BRDFGEN_F32_REPORT"], "w") as f:
                f.write("\n".join(report) + "\n")


def test03_huge_medium_thickness_without_extinction(runtime, rng):
    """thickness 1e39 (inf in float32) with σa = σs = 0: the medium is clear whatever its
    thickness; float32 gives float64's value (it gave 0.0063 against 0.364)."""
    layers = [{"type": "dielectric", "ior": 1.5, "alpha": 0.1},
              {"type": "medium", "thickness": 1e39, "sigma_a": [0.0, 0.0, 0.0]},
              {"type": "conductor", "ior": "Au", "alpha": 0.3}]
    m = Material.from_dict({"layers": layers})
    wi, wo = _pairs(rng, 2000, 0.0, 80.0)
    f64 = brdfgen.evaluate(m, wi, wo)
    f32 = brdfgen.evaluate(m, wi, wo, precision="float32")
    np.testing.assert_allclose(f32, f64, rtol=1e-3, atol=1e-4 * f64.max())
    # absorbing and 1e39 thick: opaque in both precisions
    layers[1]["sigma_a"] = [1e-3, 0.0, 2.0]
    m = Material.from_dict({"layers": layers})
    np.testing.assert_allclose(brdfgen.evaluate(m, wi, wo, precision="float32"),
                               brdfgen.evaluate(m, wi, wo), rtol=1e-3,
                               atol=1e-4 * f64.max())


@pytest.mark.parametrize("layer, name", [
    ({"type": "dielectric", "ior": 1e30, "alpha": 0.2}, "layers[0].ior"),
    ({"type": "conductor", "ior": [0.2, 0.4, 1.4], "k": [3.0, 1e12, 2.0], "alpha": 0.2},
     "layers[0].k")])
def test04_float32_refuses_what_it_cannot_hold(runtime, layer, name):
    """top IOR 1e30 gave 0 against 0.20 in float32: refused, naming the parameter; float64
    evaluates it."""
    m = Material.from_dict({"layers": [layer]})
    w = np.array([[0.3, 0.0, np.sqrt(0.91)]])
    with pytest.raises(InputError, match=name.replace("[", r"\[").replace("]", r"\]")):
        brdfgen.evaluate(m, w, w * [-1, 1, 1], precision="float32")
    assert np.all(np.isfinite(brdfgen.evaluate(m, w, w * [-1, 1, 1])))
