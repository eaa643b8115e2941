"""2D figure composition in NumPy: panels, text, ticks, colour bars, circles.

Text is rasterised by VTK's FreeType renderer (no OpenGL context, no window): with a
Unicode font found on the system (DejaVu Sans, or the file named by the environment
variable ``BRDFGEN_PLOT_FONT``) Greek letters print as themselves; with VTK's embedded
Latin-1 font they are spelled out (θ → "theta").  Every figure is a :class:`Canvas`: a
uint8 RGB array with drawing helpers, written with :func:`brdfgen.plot.png.write_png`.
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

import numpy as np

from .colormap import apply_colormap

__all__ = ["Canvas", "text_mask", "nice_ticks", "format_value", "font_path"]

_FONT_CANDIDATES = (
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/Library/Fonts/DejaVuSans.ttf",
)
#: Spelled-out replacements for glyphs outside VTK's embedded Latin-1 font.
_LATIN1 = {"θ": "theta", "φ": "phi", "α": "alpha", "μ": "mu", "η": "eta", "κ": "kappa",
           "σ": "sigma", "ω": "w", "Δ": "d", "→": "->", "−": "-", "⁻¹": "^-1", "≤": "<=",
           "≥": ">=", "±": "+/-"}
#: VTK's font family code for "a font file" (vtkTextProperty::GetFontFamilyFromString).
_VTK_FONT_FILE = 4


@functools.lru_cache(maxsize=1)
def font_path() -> str | None:
    """The Unicode TrueType font the plots use, or None (VTK's embedded Arial)."""
    env = os.environ.get("BRDFGEN_PLOT_FONT")
    for p in ((env,) if env else ()) + _FONT_CANDIDATES:
        if p and Path(p).is_file():
            return p
    return None


@functools.lru_cache(maxsize=4096)
def text_mask(text: str, size: int = 12) -> np.ndarray:
    """Coverage (h, w) float in [0, 1] of ``text`` at ``size`` pixels (72 dpi points),
    rows top to bottom; the box includes the font's descent so lines align."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonDataModel import vtkImageData
    import vtkmodules.vtkRenderingFreeType  # noqa: F401  (registers the FreeType renderer)
    from vtkmodules.vtkRenderingCore import vtkTextProperty, vtkTextRenderer

    font = font_path()
    if font is None:
        for k, v in _LATIN1.items():
            text = text.replace(k, v)
    if not text:
        return np.zeros((size, 0))
    prop = vtkTextProperty()
    prop.SetFontSize(int(size))
    prop.SetColor(1.0, 1.0, 1.0)
    prop.SetBackgroundOpacity(0.0)
    if font is not None:
        prop.SetFontFamily(_VTK_FONT_FILE)
        prop.SetFontFile(font)
    img = vtkImageData()
    dims = [0, 0]
    if not vtkTextRenderer.GetInstance().RenderString(prop, text, img, dims, 72):
        return np.zeros((size, 0))
    nx, ny, _ = img.GetDimensions()
    rgba = vtk_to_numpy(img.GetPointData().GetScalars()).reshape(ny, nx, -1)
    # VTK images start at the bottom row; the text box is the lower-left dims corner
    a = rgba[:dims[1], :dims[0], -1][::-1]
    return a.astype(np.float64) / 255.0


def format_value(v: float) -> str:
    """Short tick label: 0, 0.5, 12, 250, 1e3, 2.5e-4."""
    if v == 0:
        return "0"
    a = abs(v)
    if 1e-3 <= a < 1e3:
        return f"{v:.3g}"
    s = f"{v:.2g}"
    if "e" not in s:
        s = f"{v:.1e}"
    mant, exp = s.split("e")
    if "." in mant:
        mant = mant.rstrip("0").rstrip(".")
    return f"{mant}e{int(exp)}"


def nice_ticks(vmin: float, vmax: float, scale: str = "linear", n: int = 5) -> list:
    """Tick values within [vmin, vmax]: 1-2-2.5-5 steps (linear) or powers of ten (log)."""
    if scale == "log":
        lo, hi = math.ceil(math.log10(vmin) - 1e-9), math.floor(math.log10(vmax) + 1e-9)
        step = max(1, int(math.ceil((hi - lo + 1) / 6)))
        return [10.0 ** k for k in range(lo, hi + 1, step)]
    if not vmax > vmin:
        return [vmin]
    raw = (vmax - vmin) / max(1, n - 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(vmin / step - 1e-9) * step
    out, v = [], first
    while v <= vmax + 1e-9 * step:
        out.append(0.0 if abs(v) < 1e-12 * step else v)
        v += step
    return out


class Canvas:
    """An RGB uint8 image (height, width, 3) with drawing helpers; x right, y down."""

    def __init__(self, width: int, height: int, background=(255, 255, 255)):
        self.pixels = np.empty((int(height), int(width), 3), np.uint8)
        self.pixels[:] = background

    @property
    def height(self) -> int:
        return self.pixels.shape[0]

    @property
    def width(self) -> int:
        return self.pixels.shape[1]

    def paste(self, image, x: int, y: int) -> None:
        """Copy an RGB uint8 image with its top-left corner at (x, y), clipped."""
        img = np.asarray(image)
        h, w = img.shape[:2]
        x0, y0 = max(0, x), max(0, y)
        x1, y1 = min(self.width, x + w), min(self.height, y + h)
        if x1 > x0 and y1 > y0:
            self.pixels[y0:y1, x0:x1] = img[y0 - y:y1 - y, x0 - x:x1 - x, :3]

    def fill(self, x0: int, y0: int, x1: int, y1: int, color) -> None:
        """Fill the rectangle [x0, x1) × [y0, y1)."""
        x0, x1 = max(0, int(x0)), min(self.width, int(x1))
        y0, y1 = max(0, int(y0)), min(self.height, int(y1))
        if x1 > x0 and y1 > y0:
            self.pixels[y0:y1, x0:x1] = color

    def blend(self, mask, x: int, y: int, color) -> None:
        """Alpha-blend ``color`` through the coverage ``mask`` (h, w) at (x, y)."""
        h, w = mask.shape
        x0, y0 = max(0, x), max(0, y)
        x1, y1 = min(self.width, x + w), min(self.height, y + h)
        if x1 <= x0 or y1 <= y0:
            return
        m = mask[y0 - y:y1 - y, x0 - x:x1 - x, None]
        dst = self.pixels[y0:y1, x0:x1].astype(np.float64)
        self.pixels[y0:y1, x0:x1] = np.round(dst * (1.0 - m) + np.asarray(color) * m)

    def text(self, s: str, x: float, y: float, size: int = 12, color=(0, 0, 0),
             anchor: str = "lt", rotate: bool = False, box=None) -> tuple:
        """Draw ``s``; ``anchor`` = horizontal l|c|r + vertical t|m|b of the text box at
        (x, y).  rotate: turned 90° counter-clockwise (for y-axis labels).  box: a colour
        to fill the text box with first (legible over an image).  Returns the box
        (x0, y0, w, h)."""
        m = text_mask(s, size)
        if rotate:
            m = np.rot90(m)
        h, w = m.shape
        ax, ay = anchor[0], anchor[1]
        x0 = int(round(x - {"l": 0, "c": w / 2, "r": w}[ax]))
        y0 = int(round(y - {"t": 0, "m": h / 2, "b": h}[ay]))
        if box is not None:
            self.fill(x0 - 1, y0, x0 + w + 1, y0 + h, box)
        self.blend(m, x0, y0, color)
        return x0, y0, w, h

    def circle(self, cx: float, cy: float, r: float, color, width: float = 1.0,
               clip=None) -> None:
        """Anti-aliased circle outline of radius r (pixels) around (cx, cy)."""
        x0, x1 = int(cx - r - width - 1), int(cx + r + width + 2)
        y0, y1 = int(cy - r - width - 1), int(cy + r + width + 2)
        yy, xx = np.mgrid[y0:y1, x0:x1] + 0.5
        d = np.abs(np.hypot(xx - cx, yy - cy) - r)
        m = np.clip(0.5 * width + 0.5 - d, 0.0, 1.0)
        self.blend(m, x0, y0, color)

    def segment(self, xa, ya, xb, yb, color, width: float = 1.0) -> None:
        """Anti-aliased line segment from (xa, ya) to (xb, yb)."""
        x0, x1 = int(min(xa, xb) - width - 1), int(max(xa, xb) + width + 2)
        y0, y1 = int(min(ya, yb) - width - 1), int(max(ya, yb) + width + 2)
        yy, xx = np.mgrid[y0:y1, x0:x1] + 0.5
        dx, dy = xb - xa, yb - ya
        ll = dx * dx + dy * dy
        t = np.clip(((xx - xa) * dx + (yy - ya) * dy) / ll, 0.0, 1.0) if ll > 0 else 0.0
        d = np.hypot(xx - (xa + t * dx), yy - (ya + t * dy))
        m = np.clip(0.5 * width + 0.5 - d, 0.0, 1.0)
        self.blend(m, x0, y0, color)

    def frame(self, x0, y0, x1, y1, color=(0, 0, 0)) -> None:
        """1-pixel rectangle outline just outside [x0, x1) × [y0, y1)."""
        self.fill(x0 - 1, y0 - 1, x1 + 1, y0, color)
        self.fill(x0 - 1, y1, x1 + 1, y1 + 1, color)
        self.fill(x0 - 1, y0, x0, y1, color)
        self.fill(x1, y0, x1 + 1, y1, color)

    def colorbar(self, x: int, y: int, w: int, h: int, cmap: str, vmin: float, vmax: float,
                 scale: str = "linear", title: str = "", size: int = 11, ticks=None) -> None:
        """A vertical colour bar (bottom = vmin, top = vmax) with ticks on its right and
        ``title`` above it.  ticks: values to label (default :func:`nice_ticks`)."""
        from .colormap import scalar_to_unit
        t = (np.arange(h)[::-1] + 0.5) / h
        bar = apply_colormap(t, cmap)
        self.paste(np.repeat(bar[:, None, :], w, 1), x, y)
        self.frame(x, y, x + w, y + h)
        if ticks is None:
            ticks = nice_ticks(vmin, vmax, scale)
        for v in ticks:
            tv = float(scalar_to_unit(np.array([v]), vmin, vmax, scale)[0])
            yy = y + h - tv * h
            self.fill(x + w, int(yy), x + w + 4, int(yy) + 1, (0, 0, 0))
            self.text(format_value(v), x + w + 6, yy, size, anchor="lm")
        if title:
            self.text(title, x + w // 2, y - 6, size, anchor="cb")
