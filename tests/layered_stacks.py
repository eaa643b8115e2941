"""Random material stacks for the layered-model tests (shared by several test files)."""

from __future__ import annotations

import numpy as np

from brdfgen.material import Material


def random_stack(rng, max_interfaces=4, lossless=False, extreme=False,
                 min_alpha=None) -> Material:
    """A random valid stack: 1..max_interfaces interfaces, dielectrics on top, the last one
    a conductor or a dielectric, random media between them.  ``extreme`` draws α down to
    1e-4, IOR ratios near 1 and up to 4, κ to 10, thick media; ``min_alpha`` bounds α
    from below (for tests that integrate lobes by quadrature)."""
    n = int(rng.integers(1, max_interfaces + 1))
    layers = []
    lo_a = -4 if extreme else -2.5
    if min_alpha is not None:
        lo_a = np.log10(min_alpha)
    for i in range(n):
        last = i == n - 1
        alpha = list(10.0 ** rng.uniform(lo_a, 0, 2))
        rot = float(rng.uniform(-180, 180))
        if last and rng.random() < 0.6:
            if lossless:
                eta, k = [0.02] * 3, [10.0] * 3        # |F| ≈ 1 at every angle
            else:
                eta = list(rng.uniform(0.05, 3.0, 3))
                k = list(rng.uniform(0.0, 10.0 if extreme else 5.0, 3))
                k = [max(x, 1e-3) for x in k]
            layers.append({"type": "conductor", "ior": eta, "k": k, "alpha": alpha,
                           "rotation_deg": rot})
        else:
            ior = float(1.0 + 10.0 ** rng.uniform(-4, 0.5)) if extreme else \
                float(rng.uniform(1.05, 2.5))
            if extreme and rng.random() < 0.3:
                ior = float(rng.uniform(1.0001, 1.3))   # a less dense layer under a denser one
            layers.append({"type": "dielectric", "ior": ior, "alpha": alpha,
                           "rotation_deg": rot})
        if not last and rng.random() < 0.5:
            thick = float(10.0 ** rng.uniform(-2, 1.5 if extreme else 0.5))
            sa = [0.0] * 3 if lossless else list(rng.uniform(0, 3.0, 3))
            ss = float(rng.uniform(0, 2.0)) if (rng.random() < 0.3 and not lossless) else 0.0
            layers.append({"type": "medium", "thickness": thick, "sigma_a": sa,
                           "sigma_s": ss, "g": float(rng.uniform(0.3, 0.95))})
    return Material.from_dict({"layers": layers}, name="random")
