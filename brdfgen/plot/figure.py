"""2D figure composition on matplotlib's Agg canvas (a :class:`matplotlib.figure.Figure`,
no pyplot state), in pixel coordinates.

The plots' own rasters (slice cells, preview spheres, the 3D lobe screenshots) are placed
with ``figimage``, unresampled, at whole-pixel offsets, so a pixel of the PNG is exactly
the colour computed for it; matplotlib adds what it is the standard tool for: text (its
bundled DejaVu Sans prints θ, φ, α, ω), axes with ticks, colour bars, circles and lines.
:class:`PixelFigure` measures everything in pixels from the top-left corner, and
:meth:`PixelFigure.render` returns the uint8 RGB image, which :func:`~brdfgen.plot.png.
write_png` writes.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PixelFigure", "DPI", "px_to_pt", "text_size"]

#: Figure resolution: one figure inch is DPI pixels.
DPI = 100


def px_to_pt(px: float) -> float:
    """A font size or line width given in pixels, in points (1 pt = 1/72 in)."""
    return px * 72.0 / DPI


def text_size(s: str, size: float) -> tuple:
    """(width, height) in pixels of ``s`` set at ``size`` pixels (for layouts that must make
    room for their labels before drawing them)."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties
    w, h, _ = RendererAgg(1, 1, DPI).get_text_width_height_descent(
        s, FontProperties(size=px_to_pt(size)), ismath=False)
    return float(w), float(h)


def _rgb(color):
    """matplotlib colour of an (r, g, b) in 0-255, or a name / float triple as it is."""
    if isinstance(color, (tuple, list)) and len(color) == 3 and max(color) > 1:
        return tuple(c / 255.0 for c in color)
    return color


class PixelFigure:
    """A width × height pixel figure on the Agg canvas; x right, y down, in pixels."""

    def __init__(self, width: int, height: int, background=(255, 255, 255)):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        self.width, self.height = int(width), int(height)
        self.fig = Figure(figsize=(self.width / DPI, self.height / DPI), dpi=DPI,
                          facecolor=_rgb(background))
        FigureCanvasAgg(self.fig)
        self._texts = []

    # -- coordinates -------------------------------------------------------------------
    def _fx(self, x: float) -> float:
        return x / self.width

    def _fy(self, y: float) -> float:
        return 1.0 - y / self.height

    # -- content -----------------------------------------------------------------------
    def image(self, rgb, x: int, y: int) -> None:
        """Place the uint8 image (h, w, 3) with its top-left pixel at (x, y), unresampled."""
        rgb = np.ascontiguousarray(rgb)
        h = rgb.shape[0]
        self.fig.figimage(rgb, xo=int(x), yo=int(self.height - y - h), origin="upper",
                          zorder=0.5)

    def text(self, s: str, x: float, y: float, size: float = 12, color=(0, 0, 0),
             anchor: str = "lt", rotate: bool = False, box=None, **kwargs):
        """Text of ``size`` pixels at (x, y); ``anchor`` = horizontal l|c|r + vertical t|m|b
        of its box.  rotate: turned 90° counter-clockwise (y-axis labels).  box: a colour
        to fill the text box with (legible over an image)."""
        ha = {"l": "left", "c": "center", "r": "right"}[anchor[0]]
        va = {"t": "top", "m": "center", "b": "bottom"}[anchor[1]]
        bbox = None if box is None else dict(boxstyle="square,pad=0.1", facecolor=_rgb(box),
                                             edgecolor="none")
        t = self.fig.text(self._fx(x), self._fy(y), s, fontsize=px_to_pt(size),
                          color=_rgb(color), ha=ha, va=va, rotation=90 if rotate else 0,
                          bbox=bbox, zorder=3, **kwargs)
        self._texts.append(t)
        return t

    def axes(self, x: float, y: float, w: float, h: float, **kwargs):
        """A matplotlib Axes over the pixel box (x, y, w, h) with a transparent face (it
        draws ticks and labels around an image placed by :meth:`image`)."""
        ax = self.fig.add_axes((self._fx(x), self._fy(y + h), w / self.width,
                                h / self.height), **kwargs)
        ax.patch.set_alpha(0.0)
        ax.set_zorder(1)
        return ax

    def overlay(self):
        """An Axes over the whole figure in pixel coordinates (x right, y down) with no
        frame, for circles, lines and markers drawn over the images."""
        ax = self.axes(0, 0, self.width, self.height)
        ax.set_xlim(0, self.width)
        ax.set_ylim(self.height, 0)
        ax.set_axis_off()
        return ax

    def frame(self, x0, y0, x1, y1, color=(0, 0, 0), width: float = 1.0) -> None:
        """A rectangle outline just outside the pixel box [x0, x1) × [y0, y1)."""
        from matplotlib.patches import Rectangle
        self.fig.add_artist(Rectangle((self._fx(x0 - 0.5), self._fy(y1 + 0.5)),
                                      (x1 - x0 + 1) / self.width, (y1 - y0 + 1) / self.height,
                                      transform=self.fig.transFigure, fill=False,
                                      edgecolor=_rgb(color), linewidth=px_to_pt(width),
                                      zorder=2))

    def colorbar(self, x: int, y: int, w: int, h: int, cmap: str, vmin: float, vmax: float,
                 scale: str = "linear", title: str = "", size: float = 11, ticks=None,
                 ticklabels=None):
        """A vertical colour bar in the pixel box (bottom = vmin, top = vmax) with ticks on
        its right (matplotlib's, or ``ticks`` / ``ticklabels``) and ``title`` above it."""
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import LogNorm, Normalize

        from .colormap import matplotlib_colormap
        norm = LogNorm(vmin, vmax) if scale == "log" else Normalize(vmin, vmax)
        cax = self.axes(x, y, w, h)
        cb = self.fig.colorbar(ScalarMappable(norm=norm, cmap=matplotlib_colormap(cmap)),
                               cax=cax)
        cb.ax.tick_params(labelsize=px_to_pt(size), width=px_to_pt(1), length=4)
        if ticks is not None:
            cb.set_ticks(ticks, labels=ticklabels)
        cb.outline.set_linewidth(px_to_pt(1))
        if title:
            self.text(title, x + w / 2, y - 6, size, anchor="cb")
        return cb

    # -- output ------------------------------------------------------------------------
    def render(self) -> np.ndarray:
        """The figure as uint8 RGB (height, width, 3)."""
        self.fig.canvas.draw()
        rgba = np.asarray(self.fig.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])

    def text_boxes(self) -> list:
        """Pixel boxes (x0, y0, x1, y1), y down, of the texts placed with :meth:`text`
        (after :meth:`render`), to check that labels do not overlap."""
        renderer = self.fig.canvas.get_renderer()
        out = []
        for t in self._texts:
            if not t.get_text():
                continue
            b = t.get_window_extent(renderer)
            out.append((b.x0, self.height - b.y1, b.x1, self.height - b.y0))
        return out
