"""Colour maps and tone mapping in NumPy (no matplotlib: it is not a brdfgen dependency).

- ``viridis``: the perceptually uniform sequential map (van der Walt & Smith), as the
  degree-6 polynomial fit of Matt Zucker's public-domain shader -- within 0.013 (about
  3/255) of the published table at its ends and 0.006 in the middle, small, monotonic in
  lightness, no data file (a plot's numbers are its value arrays, not its colours);
- ``coolwarm``: Moreland's diverging blue-white-red map, piecewise linear through his
  control points (for signed errors: white is zero);
- ``gray``.

Values map to colours through :func:`scalar_to_unit` (linear, or log10 over a number of
decades below the maximum) and :func:`apply_colormap`; NaN pixels get a separate colour.
Radiance goes to 8-bit sRGB through :func:`tonemap` (exposure, clip, sRGB transfer).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["COLORMAPS", "colormap_table", "apply_colormap", "scalar_to_unit", "tonemap",
           "srgb_encode", "luminance", "TONEMAPS", "LUMINANCE_WEIGHTS", "channel_values", "CHANNELS"]

_VIRIDIS = np.array([
    [0.2777273272234177, 0.005407344544966578, 0.3340998053353061],
    [0.1050930431085774, 1.404613529898575, 1.384590162594685],
    [-0.3308618287255563, 0.214847559468213, 0.09509516302823659],
    [-4.634230498983486, -5.799100973351585, -19.33244095627987],
    [6.228269936347081, 14.17993336680509, 56.69055260068105],
    [4.776384997670288, -13.74514537774601, -65.35303263337234],
    [-5.435455855934631, 4.645852612178535, 26.3124352495832],
])
_COOLWARM = (np.array([0.0, 0.25, 0.5, 0.75, 1.0]),
             np.array([[0.230, 0.299, 0.754], [0.552, 0.690, 0.996], [0.865, 0.865, 0.865],
                       [0.958, 0.604, 0.483], [0.706, 0.016, 0.150]]))

COLORMAPS = ("viridis", "coolwarm", "gray")
#: Rec. 709 / sRGB luminance weights of linear R, G, B (DESIGN.md §1 primaries).
LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])
#: Channel selections of the plots: one of R, G, B, or Y (luminance of the RGB triple).
CHANNELS = ("Y", "R", "G", "B")


def colormap_table(name: str, n: int = 256) -> np.ndarray:
    """(n, 3) float colours in [0, 1] sampling the map at t = i / (n − 1)."""
    t = np.linspace(0.0, 1.0, n)
    return _colors(name, t)


def _colors(name: str, t) -> np.ndarray:
    t = np.clip(np.asarray(t, np.float64), 0.0, 1.0)
    if name == "viridis":
        c = np.zeros(t.shape + (3,))
        for coef in _VIRIDIS[::-1]:   # Horner
            c = c * t[..., None] + coef
        return np.clip(c, 0.0, 1.0)
    if name == "coolwarm":
        x, rgb = _COOLWARM
        return np.stack([np.interp(t, x, rgb[:, k]) for k in range(3)], -1)
    if name == "gray":
        return np.repeat(t[..., None], 3, -1)
    raise InputError("colormap", f"{name!r} is not one of {', '.join(COLORMAPS)}")


def scalar_to_unit(values, vmin: float, vmax: float, scale: str = "linear") -> np.ndarray:
    """Map values to t ∈ [0, 1]: linear between vmin and vmax, or ``log``: log10 between
    log10(vmin) and log10(vmax) (values ≤ 0 → 0).  NaN stays NaN."""
    v = np.asarray(values, np.float64)
    if scale == "linear":
        span = vmax - vmin if vmax > vmin else 1.0
        return np.clip((v - vmin) / span, 0.0, 1.0)
    if scale == "log":
        if not (vmin > 0 and vmax > vmin):
            raise InputError("scale", f"log scale needs 0 < vmin < vmax, got {vmin}, {vmax}")
        lo, hi = np.log10(vmin), np.log10(vmax)
        pos = v > 0
        lv = np.log10(np.where(pos, v, 1.0))
        t = np.where(pos, (lv - lo) / (hi - lo), 0.0)
        return np.where(np.isnan(v), np.nan, np.clip(t, 0.0, 1.0))
    raise InputError("scale", f"{scale!r} is not one of linear, log")


def apply_colormap(t, name: str = "viridis", nan_color=(0.8, 0.8, 0.8)) -> np.ndarray:
    """uint8 RGB (..., 3) of t ∈ [0, 1] (NaN → ``nan_color``)."""
    t = np.asarray(t, np.float64)
    bad = np.isnan(t)
    c = _colors(name, np.where(bad, 0.0, t))
    c[bad] = nan_color
    return np.round(c * 255.0).astype(np.uint8)


def srgb_encode(x) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1) of linear x ∈ [0, 1]."""
    x = np.clip(np.asarray(x, np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


TONEMAPS = ("clip", "reinhard")


def tonemap(radiance, exposure: float = 0.0, curve: str = "clip") -> np.ndarray:
    """uint8 sRGB (..., 3) of linear radiance x = L × 2^exposure: ``clip`` to [0, 1], or
    ``reinhard``: RGB scaled by Y/(1 + Y) / Y (Reinhard 2002, on luminance so hues keep;
    highlights compress instead of clipping, mid-tones darken: x = 1 → 0.5)."""
    r = np.asarray(radiance, np.float64) * (2.0 ** exposure)
    if curve == "reinhard":
        y = np.maximum(luminance(r), 0.0)[..., None]
        r = r / (1.0 + y)
    elif curve != "clip":
        raise InputError("tonemap", f"{curve!r} is not one of {', '.join(TONEMAPS)}")
    return np.round(srgb_encode(r) * 255.0).astype(np.uint8)


def luminance(rgb) -> np.ndarray:
    """Y of linear Rec. 709 RGB (..., 3)."""
    return np.asarray(rgb, np.float64) @ LUMINANCE_WEIGHTS


def channel_values(rgb, channel: str) -> np.ndarray:
    """One scalar per RGB triple: the channel R, G or B, or the luminance Y."""
    if channel not in CHANNELS:
        raise InputError("channel", f"{channel!r} is not one of {', '.join(CHANNELS)}")
    rgb = np.asarray(rgb, np.float64)
    if channel == "Y":
        return luminance(rgb)
    return rgb[..., "RGB".index(channel)]
