"""``brdfgen bench preview``: noise of the preview's environment integral for its sample
sets -- the rotated Hammersley sets it uses (brdfgen.plot.preview.hammersley_sets) against
scipy.stats.qmc's scrambled Sobol sets (one per strategy, a random digital shift per
pixel) and unscrambled Halton sets (rotated per pixel) -- at 8 to 128 samples per pixel.

Two scenes with an answer known independently of the estimator: a Lambertian table under
a sky (radiance 3) / ground (1) map, L = 1 + (1 + n_y), and a rough dielectric (IOR 1.5,
α = 0.25) in a constant environment 2, L = 2 × albedo(cos θo) from a 160 × 160 hemisphere
quadrature of brdfgen.evaluate.  Printed: the RMS error over the sphere's pixels, the mean
over seeds 0-3, and each alternative's ratio to the Hammersley sets.  ``-n`` is the
sphere's size in pixels (at most 64; the bench default means 40).
"""

from __future__ import annotations

import math

import numpy as np

WORKLOAD = "preview"
SAMPLES = (8, 16, 32, 64, 128)
SEEDS = (0, 1, 2, 3)
_BITS = 52


def sobol_sets(n_pixels, per, seed, stream):
    """Scrambled Sobol (scipy.stats.qmc, 2^m >= per points drawn, the first per used), one
    set per strategy; a random digital shift (XOR of the binary digits) per pixel."""
    from scipy.stats import qmc
    rng = np.random.default_rng([int(seed), int(stream)])
    m = max(0, math.ceil(math.log2(max(per, 1))))
    pts = (qmc.Sobol(2, scramble=True, rng=rng).random_base2(m)[:per] * 2.0 ** _BITS) \
        .astype(np.uint64)
    shift = rng.integers(0, 1 << _BITS, size=(n_pixels, 2), dtype=np.uint64)

    def draw(k):
        u = (pts[k][None, :] ^ shift).astype(np.float64) / 2.0 ** _BITS
        return u[:, 0], u[:, 1]
    return draw


def halton_sets(n_pixels, per, seed, stream):
    """Unscrambled 2-D Halton (bases 2, 3; scipy.stats.qmc), rotated per pixel."""
    from scipy.stats import qmc
    rng = np.random.default_rng([int(seed), int(stream)])
    pts = qmc.Halton(2, scramble=False).random(per)
    offset = rng.random((n_pixels, 2))

    def draw(k):
        u = np.mod(pts[k][None, :] + offset, 1.0)
        return u[:, 0], u[:, 1]
    return draw


def _lambert_table():
    from ..io import Axis, Dataset
    axes = [Axis.regular("theta_h", 0.0, math.pi / 2, 6, warp="sqrt"),
            Axis.regular("theta_d", 0.0, math.pi / 2, 6),
            Axis.regular("phi_d", 0.0, math.pi, 6, periodic=True)]
    return Dataset(np.full((6, 6, 6, 3), 1.0 / math.pi), axes, ("R", "G", "B"),
                   {"table": {"folds": ["isotropy", "reciprocity"]}})


def _normals(size):
    c = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(c, -c)
    inside = x * x + y * y < 1
    z = np.sqrt(np.clip(1 - x * x - y * y, 0, None))
    return np.stack([x, y, z], -1), inside


def _albedo(material, mu, device=None, n=160):
    """Directional albedo (red channel) at each cos θo of ``mu``: a midpoint rule in
    (cos θi, φi) over the hemisphere, interpolated from 200 nodes."""
    from ..evaluate import evaluate
    u = (np.arange(n) + 0.5) / n
    ci, phi = np.meshgrid(u, 2 * math.pi * u, indexing="ij")
    si = np.sqrt(1 - ci * ci)
    wi = np.stack([si * np.cos(phi), si * np.sin(phi), ci], -1).reshape(-1, 3)
    weight = ci.ravel() * (2 * math.pi / (n * n))      # cos θi dω, dω = dμ dφ
    nodes = np.linspace(0.005, 1.0, 200)
    alb = []
    for m in nodes:
        wo = np.array([math.sqrt(1 - m * m), 0.0, m])
        f = evaluate(material, wi, np.broadcast_to(wo, wi.shape), device=device)
        alb.append(float(np.sum(f[:, 0] * weight)))
    return np.interp(mu, nodes, np.array(alb))


def measure(size=40, device=None, log=print) -> list:
    """Rows (scene, samples, {sets: RMS error})."""
    from ..material import Material
    from ..plot.preview import hammersley_sets, render_preview
    from ..plot.source import load_source
    n, inside = _normals(size)
    env = np.ones((32, 64, 3))
    env[:16] = 3.0
    rough = Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 0.25}]},
                               name="rough_dielectric")
    scenes = [("lambert table, sky/ground map", _lambert_table(), env,
               (1.0 + (1.0 + n[..., 1]))[inside]),
              ("rough dielectric, constant 2", rough, 2.0,
               2.0 * _albedo(rough, n[..., 2][inside], device))]
    sets = {"hammersley": hammersley_sets, "sobol": sobol_sets, "halton": halton_sets}
    rows = []
    for name, src, e, truth in scenes:
        source = load_source(src, device=device)
        for spp in SAMPLES:
            errs = {}
            for key, fn in sets.items():
                e_ = []
                for seed in SEEDS:
                    r = render_preview(source, size=size, light=None, environment=e,
                                       env_samples=spp, seed=seed, progress=False,
                                       sample_sets=fn)
                    d = r.radiance[..., 0][r.alpha > 0] - truth
                    e_.append(float(np.sqrt(np.mean(d * d))))
                errs[key] = float(np.mean(e_))
            rows.append((name, spp, errs))
            log(f"{name:32s} {spp:4d}  " + "  ".join(
                f"{errs[k]:.4f}" + ("" if k == "hammersley" else
                                    f" ({errs[k] / errs['hammersley']:.2f}x)")
                for k in sets))
    return rows


def run(args) -> int:
    n = int(getattr(args, "n", 40))
    size = 40 if n > 64 else max(16, n)
    print(f"preview environment noise: RMS error over a {size} px sphere, mean of seeds "
          f"{SEEDS[0]}-{SEEDS[-1]}; columns: hammersley (the preview's sets), scrambled "
          "sobol (ratio), halton (ratio)")
    measure(size, getattr(args, "device", None))
    return 0
