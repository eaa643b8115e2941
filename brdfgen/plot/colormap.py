"""Colour maps, tone mapping and luminance of the plots, from the field's libraries.

- colour maps: matplotlib's ``viridis`` (van der Walt & Smith), ``coolwarm`` (Moreland's
  diverging blue-white-red map, for signed errors: white is zero) and ``gray``, through
  ``matplotlib.colormaps``;
- the sRGB transfer function (IEC 61966-2-1) and the luminance Y of linear sRGB / Rec. 709
  RGB (the primaries of docs/design.md §1): colour-science (``cctf_encoding``,
  ``RGB_luminance``).  colour-science is imported on first use (its import takes a second
  or more), so ``import brdfgen.plot`` stays cheap.

Values map to colours through :func:`scalar_to_unit` (linear, or log10 over a number of
decades below the maximum) and :func:`apply_colormap`; NaN pixels get a separate colour.
Radiance goes to 8-bit sRGB through :func:`tonemap` (exposure, clip or Reinhard, sRGB).
"""

from __future__ import annotations

import functools

import numpy as np

from ..errors import InputError

__all__ = ["COLORMAPS", "colormap_table", "apply_colormap", "scalar_to_unit", "tonemap",
           "srgb_encode", "luminance", "TONEMAPS", "LUMINANCE_WEIGHTS", "channel_values",
           "CHANNELS", "matplotlib_colormap"]

COLORMAPS = ("viridis", "coolwarm", "gray")
#: Channel selections of the plots: one of R, G, B, or Y (luminance of the RGB triple).
CHANNELS = ("Y", "R", "G", "B")
TONEMAPS = ("clip", "reinhard")
#: The RGB colour space of brdfgen's linear RGB (docs/design.md §1), by colour-science name.
COLOURSPACE = "sRGB"


def matplotlib_colormap(name: str):
    """The matplotlib Colormap ``name`` (one of :data:`COLORMAPS`)."""
    if name not in COLORMAPS:
        raise InputError("colormap", f"{name!r} is not one of {', '.join(COLORMAPS)}")
    import matplotlib
    return matplotlib.colormaps[name]


def colormap_table(name: str, n: int = 256) -> np.ndarray:
    """(n, 3) float colours in [0, 1] sampling the map at t = i / (n − 1)."""
    return _colors(name, np.linspace(0.0, 1.0, n))


def _colors(name: str, t) -> np.ndarray:
    t = np.clip(np.asarray(t, np.float64), 0.0, 1.0)
    return np.asarray(matplotlib_colormap(name)(t), np.float64)[..., :3]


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


@functools.lru_cache(maxsize=1)
def _colour():
    import colour
    return colour


def srgb_encode(x) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1) of linear x, clipped to [0, 1]."""
    x = np.clip(np.asarray(x, np.float64), 0.0, 1.0)
    return np.asarray(_colour().cctf_encoding(x, function="sRGB"), np.float64)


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


@functools.lru_cache(maxsize=1)
def _luminance_weights() -> np.ndarray:
    # the Y row of the colour space's normative RGB -> XYZ matrix (IEC 61966-2-1:
    # 0.2126, 0.7152, 0.0722), applied as a dot product: RGB_to_XYZ per pixel would only add
    # colour-science's domain handling to the same matrix row
    cs = _colour().RGB_COLOURSPACES[COLOURSPACE]
    w = np.array(cs.matrix_RGB_to_XYZ[1], np.float64)
    w.flags.writeable = False
    return w


def luminance(rgb) -> np.ndarray:
    """Y of linear sRGB / Rec. 709 RGB (..., 3), relative (Y = 1 for RGB = (1, 1, 1))."""
    return np.asarray(rgb, np.float64) @ _luminance_weights()


def channel_values(rgb, channel: str) -> np.ndarray:
    """One scalar per RGB triple: the channel R, G or B, or the luminance Y."""
    if channel not in CHANNELS:
        raise InputError("channel", f"{channel!r} is not one of {', '.join(CHANNELS)}")
    rgb = np.asarray(rgb, np.float64)
    if channel == "Y":
        return luminance(rgb)
    return rgb[..., "RGB".index(channel)]


def __getattr__(name):
    # LUMINANCE_WEIGHTS: the Y row of colour-science's sRGB RGB -> XYZ matrix, computed on
    # first access so that importing this module does not import colour-science
    if name == "LUMINANCE_WEIGHTS":
        return _luminance_weights()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
