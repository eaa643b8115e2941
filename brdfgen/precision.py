"""What the float32 kernels can evaluate: the material parameters they refuse, and the
exact rewrites that keep valid but huge ones in range.

Every material the model accepts is valid in float64.  In float32 (the default for tables)
squares of IORs and optical depths overflow long before the model stops making sense:
η² − k² in the conductor Fresnel (kernels/fresnel.h), η² c in the dielectric one, and the
medium's optical depth σ d / μ (kernels/layered.h medium_transmittance) -- a thickness of
1e39 is inf in float32 and 0 · inf is NaN.  Where a rewrite is exact it is made
(:func:`device_layers`); otherwise :func:`check_precision_range` refuses the material with
an :class:`~brdfgen.errors.InputError` naming the parameter (docs/design.md §7).
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .material import (LAYER_KIND, LAYER_KIND_MEDIUM, LAYER_SIGMA_A, LAYER_SIGMA_S,
                       LAYER_THICKNESS, Interface, Material, Medium)

__all__ = ["FLOAT32_IOR_RANGE", "FLOAT32_SIGMA_MAX", "OPTICAL_DEPTH_CAP",
           "check_precision_range", "device_layers"]

#: IORs the float32 kernels take (k: up to the upper limit): relative IORs between two such
#: interfaces stay within 1e8, so η⁴-sized products in the Fresnel formulas stay below
#: 1e32 (float32 overflows at 3.4e38).  Real materials are 1-4 (IOR) and < 100 (k).
FLOAT32_IOR_RANGE = (1e-4, 1e4)
#: The largest absorption / scattering coefficient the float32 kernels take.
FLOAT32_SIGMA_MAX = 1e30
#: An optical depth past which exp(−τ) (1 + σs d/μ) is 0 in float64 as well
#: (exp(−1e4) ≈ 1e-4343): thicker media are evaluated as this thick, which is exact.
OPTICAL_DEPTH_CAP = 1e4


def check_precision_range(material: Material, precision: str) -> None:
    """Raise InputError if ``material`` has a parameter the kernels of ``precision``
    cannot evaluate (float64: none)."""
    if precision != "float32":
        return
    lo, hi = FLOAT32_IOR_RANGE
    for i, layer in enumerate(material.layers):
        where = f"layers[{i}]"
        if isinstance(layer, Interface):
            # k only enters squared next to η² (a tiny k is a dielectric); η also enters
            # inverted (the far side's relative IOR), hence its lower limit
            for name, values, low in (("ior", layer.eta, lo), ("k", layer.k, 0.0)):
                for v in values:
                    if not low <= v <= hi:
                        allowed = f"[{low:g}, {hi:g}]"
                        raise InputError(f"{where}.{name}",
                                         f"{v:g} is outside {allowed}, the range the "
                                         "float32 kernels evaluate; use precision='float64'")
        elif isinstance(layer, Medium):
            for name, values in (("sigma_a", layer.sigma_a), ("sigma_s", (layer.sigma_s,))):
                for v in values:
                    if v > FLOAT32_SIGMA_MAX:
                        raise InputError(f"{where}.{name}",
                                         f"{v:g} exceeds {FLOAT32_SIGMA_MAX:g}, the largest "
                                         "the float32 kernels evaluate; use "
                                         "precision='float64'")


def device_layers(material: Material, precision: str) -> np.ndarray:
    """``material.pack()`` as the kernels of ``precision`` get it: in float32 a medium's
    thickness is replaced by one with the same transmittance that float32 can hold --
    0 where the medium neither absorbs nor scatters (the thickness then does not matter),
    else at most OPTICAL_DEPTH_CAP over its smallest non-zero extinction (every channel
    with extinction is then opaque in both precisions, as it was)."""
    rows = material.pack().copy()
    if precision != "float32":
        return rows
    for row in rows:
        if int(row[LAYER_KIND]) != LAYER_KIND_MEDIUM:
            continue
        ext = row[LAYER_SIGMA_A:LAYER_SIGMA_A + 3] + row[LAYER_SIGMA_S]
        if not np.any(ext > 0.0):
            row[LAYER_THICKNESS] = 0.0
        else:
            cap = OPTICAL_DEPTH_CAP / float(np.min(ext[ext > 0.0]))
            row[LAYER_THICKNESS] = min(row[LAYER_THICKNESS], cap)
    return rows
