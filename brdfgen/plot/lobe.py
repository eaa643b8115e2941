"""3D BRDF lobes: for one incident direction wi, the surface r(ωo) = f(wi, ωo) cos θo
over the outgoing hemisphere, coloured by value, with the incident direction as an arrow,
the horizon as a translucent disc, the mirror direction as a thin line and, optionally,
each layer's tangent frame.

:func:`lobe_mesh` returns the numbers (a :class:`LobeMesh`: directions, f, the plotted
value and the vertex radii); :func:`plot_lobe` renders one or several lobes -- sources
side by side or overlaid (analytic vs reference), over a grid of incident angles -- with
pyvista off screen, from a fixed camera and at a fixed size, so an image is reproducible
on one machine (across Mesa versions expect small differences: compare numbers, not
pixels).

Radius (dimensionless, the lobe's maximum is 1 unless a common normalisation is given):

- ``linear``: r = v / v_max, v = f·cos θo of the chosen channel (1/sr);
- ``log``: r = max(0, 1 + log10(v / v_max) / decades) (v = 0 → 0), so ``decades`` orders
  of magnitude below the maximum fill the radius;
- ``auto`` (the default of :func:`plot_lobe`): log when the lobe's dynamic range -- its
  peak over its solid-angle mean over the hemisphere, :attr:`LobeMesh.dynamic_range` --
  exceeds :data:`AUTO_LOG_RANGE` (a coat's mirror-like spike over a rough base: the base
  is invisible next to a linear needle), else linear; the legend says which and why.

The colour is the radius (so the colour bar reads "fraction of the maximum", linearly or
in decades); each panel prints its v_max in 1/sr.  The 2D part of the figure (legends,
colour bar) is drawn with matplotlib around pyvista's screenshot.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..conventions import spherical_to_direction
from ..errors import InputError
from .colormap import channel_values, colormap_table
from .figure import PixelFigure
from .source import ReferenceSource, Source, TableSource, check_angle, load_source

__all__ = ["LobeMesh", "LobePlot", "lobe_mesh", "plot_lobe", "DEFAULT_RESOLUTION",
           "CAMERA", "AUTO_LOG_RANGE", "SCALES"]

#: (n_θ, n_φ) hemisphere nodes of an analytic or table lobe: θo 0..90°, φo 0..360°, both
#: ends included (the mesh closes at the pole, the seam and the horizon).
DEFAULT_RESOLUTION = (91, 181)
#: Fixed camera (position, focal point, view-up) of every lobe panel: from the front
#: (−y), a little to +x and above, so the plane of incidence at φi = 0 faces the viewer.
_VIEW = np.array([0.3, -1.0, 0.55])
CAMERA = (tuple(np.array([0.0, 0.0, 0.25]) + 6.5 * _VIEW / np.linalg.norm(_VIEW)),
          (0.0, 0.0, 0.25), (0.0, 0.0, 1.0))
SCALES = ("auto", "linear", "log")
#: ``scale="auto"`` draws a log radius when a lobe's peak exceeds its hemisphere mean by more
#: than this: a linear radius then shows the peak as a needle and nothing of the rest.
AUTO_LOG_RANGE = 100.0
LAYOUTS = ("side", "overlay")
SHARED = ("column", "all", "panel")
#: Colours of the 2nd, 3rd … source in an overlay (wireframes) and of the layer frames.
_OVERLAY_COLORS = ((0.05, 0.05, 0.05), (0.85, 0.1, 0.1), (0.1, 0.3, 0.9))
_FRAME_COLORS = ((0.85, 0.33, 0.10), (0.00, 0.45, 0.74), (0.47, 0.67, 0.19),
                 (0.49, 0.18, 0.56), (0.93, 0.69, 0.13), (0.30, 0.75, 0.93),
                 (0.64, 0.08, 0.18), (0.2, 0.2, 0.2))
_ARROW_COLOR = (0.85, 0.2, 0.1)


@dataclass(frozen=True)
class LobeMesh:
    """The numbers behind one lobe.

    theta_i, phi_i: the incident direction in degrees; wi its unit vector.  theta_o (n_θ,),
    phi_o (n_φ,): the node angles in radians; directions (n_θ, n_φ, 3) the unit ωo.
    f (n_θ, n_φ, 3): the BRDF in 1/sr; stderr: its Monte Carlo standard error (None for
    deterministic sources).  value (n_θ, n_φ): the chosen channel of f times cos θo
    (1/sr).  norm: v_max of the radius (1/sr).  :attr:`radius`, :attr:`points`:
    the plotted vertices (see the module docstring).
    """

    label: str
    kind: str
    theta_i: float
    phi_i: float
    wi: np.ndarray
    theta_o: np.ndarray
    phi_o: np.ndarray
    directions: np.ndarray
    f: np.ndarray
    stderr: np.ndarray | None
    channel: str
    value: np.ndarray
    scale: str
    decades: float
    norm: float

    @property
    def radius(self) -> np.ndarray:
        """Vertex radii (n_θ, n_φ), dimensionless (1 at v = norm)."""
        v = self.value / self.norm
        if self.scale == "linear":
            return v
        pos = v > 0.0
        lv = np.log10(np.where(pos, v, 1.0))
        return np.where(pos, np.maximum(0.0, 1.0 + lv / self.decades), 0.0)

    @property
    def points(self) -> np.ndarray:
        """Vertex positions (n_θ, n_φ, 3) = radius · ωo."""
        return self.radius[..., None] * self.directions

    @property
    def max_value(self) -> float:
        return float(np.max(self.value))

    @property
    def dynamic_range(self) -> float:
        """Peak over solid-angle mean of the plotted value over the hemisphere (inf when
        the mean is 0 but the peak is not, 1 for a lobe that is 0 everywhere)."""
        # trapezoid weights of the node grid in θo (∝ sin θo dθo) and φo (the 360° column
        # repeats 0° and is left out)
        w = np.sin(self.theta_o)
        w[[0, -1]] *= 0.5
        w = w[:, None] * np.ones(self.phi_o.size - 1)
        v = self.value[:, :-1]
        mean = float(np.sum(v * w) / np.sum(w))
        top = self.max_value
        if top <= 0.0:
            return 1.0
        return top / mean if mean > 0.0 else math.inf

    def with_norm(self, norm: float) -> "LobeMesh":
        """The same lobe normalised by ``norm`` (1/sr) instead."""
        if not (norm > 0 and math.isfinite(norm)):
            raise InputError("norm", f"must be a positive finite number, got {norm!r}")
        return dataclasses.replace(self, norm=float(norm))

    def to_pyvista(self):
        """A pyvista StructuredGrid of the lobe with point arrays ``radius`` and
        ``value`` (VTK's point order is Fortran order of the (n_θ, n_φ) node grid)."""
        from ._vtk import pyvista
        pv = pyvista()
        pts = self.points
        grid = pv.StructuredGrid(pts[..., 0], pts[..., 1], pts[..., 2])
        grid["radius"] = self.radius.ravel(order="F")
        grid["value"] = self.value.ravel(order="F")
        return grid


@dataclass
class LobePlot:
    """A rendered lobe figure: ``image`` (H, W, 3) uint8; ``meshes[k][col]`` the
    :class:`LobeMesh` of source k at incidence col (side layout: the panel in row k;
    overlay: all k in panel col), each with the norm it was drawn with; ``layout``;
    ``path`` of the written PNG (or None); ``scale`` the radius scale drawn ("linear" or
    "log") and ``scale_note`` the legend's line about it (with the auto rule's reason)."""

    image: np.ndarray
    meshes: list
    layout: str
    path: str | None = None
    scale: str = "linear"
    scale_note: str = ""


def _check_resolution(resolution, name="resolution"):
    try:
        nt, nphi = (int(x) for x in resolution)
    except (TypeError, ValueError):
        raise InputError(name, f"expected two sample counts (n_theta, n_phi), got "
                         f"{resolution!r}") from None
    if nt < 2 or nphi < 3 or nt > 2048 or nphi > 4096:
        raise InputError(name, f"({nt}, {nphi}) is out of range: n_theta in [2, 2048], "
                         "n_phi in [3, 4096]")
    return nt, nphi


def _check_scale(scale, decades, allowed=SCALES):
    if scale not in allowed:
        raise InputError("scale", f"{scale!r} is not one of {', '.join(SCALES)}")
    if isinstance(decades, bool) or not isinstance(decades, (int, float)) or \
            not (0 < decades <= 30) or not math.isfinite(decades):
        raise InputError("decades", f"must be in (0, 30], got {decades!r}")
    return float(decades)


def lobe_mesh(source, theta_i: float, phi_i: float = 0.0, *, resolution=None,
              scale: str = "linear", decades: float = 3.0, channel: str = "Y",
              norm: float | None = None) -> LobeMesh:
    """The lobe of ``source`` (a :class:`~brdfgen.plot.source.Source`, Material, Dataset
    or path) lit from (theta_i, phi_i) in degrees (θi ∈ [0, 90), φi any).

    resolution: (n_θ, n_φ) nodes over θo ∈ [0°, 90°] × φo ∈ [0°, 360°] (default
    :data:`DEFAULT_RESOLUTION`; a Monte Carlo source costs samples × pairs walks).
    channel: "Y" (luminance), "R", "G" or "B".  scale, decades: the radius mapping of the
    module docstring ("auto": decided for this lobe alone).  norm: v_max in 1/sr (default:
    this lobe's maximum).
    """
    src = load_source(source)
    theta_i = check_angle(theta_i, "theta_i", 0.0, 90.0, hi_open=True)
    phi_i = check_angle(phi_i, "phi_i", -1e6, 1e6) % 360.0
    decades = _check_scale(scale, decades)
    if resolution is None:
        resolution = DEFAULT_RESOLUTION
    nt, nphi = _check_resolution(resolution)
    wi = spherical_to_direction(math.radians(theta_i), math.radians(phi_i))
    theta = np.linspace(0.0, 0.5 * math.pi, nt)
    phi = np.linspace(0.0, 2.0 * math.pi, nphi)
    dirs = spherical_to_direction(theta[:, None], phi[None, :])
    dirs[-1, :, 2] = 0.0   # exactly on the horizon (cos(π/2) is 6e-17, not 0)
    dirs[-1] /= np.linalg.norm(dirs[-1], axis=-1)[:, None]
    # evaluate each distinct direction once: the pole row is one point and the φ = 360°
    # column repeats φ = 0 (a Monte Carlo source would otherwise give one pole
    # several noisy values and open a seam)
    unique = np.concatenate([dirs[:1, 0], dirs[1:, :-1].reshape(-1, 3)])
    if isinstance(src, ReferenceSource):
        fu, su = src.evaluate_with_error(wi, unique)
    else:
        fu, su = np.asarray(src.evaluate(wi, unique), np.float64), None

    def scatter(u):
        out = np.empty((nt, nphi, 3))
        out[0] = u[0]
        out[1:, :-1] = u[1:].reshape(nt - 1, nphi - 1, 3)
        out[1:, -1] = out[1:, 0]
        return out

    f = scatter(fu)
    se = scatter(su) if su is not None else None
    value = channel_values(f, channel) * dirs[..., 2]
    if norm is None:
        vmax = float(np.max(value))
        norm = vmax if vmax > 0 else 1.0
    elif not (isinstance(norm, (int, float)) and norm > 0 and math.isfinite(norm)):
        raise InputError("norm", f"must be a positive finite number, got {norm!r}")
    mesh = LobeMesh(src.label, src.kind, theta_i, phi_i, wi, theta, phi, dirs, f, se,
                    channel, value, "linear" if scale == "auto" else scale, decades,
                    float(norm))
    if scale == "auto":
        mesh = dataclasses.replace(mesh, scale=auto_scale([mesh])[0])
    return mesh


def auto_scale(meshes) -> tuple:
    """(scale, dynamic range): "log" when the largest :attr:`LobeMesh.dynamic_range` of
    ``meshes`` exceeds :data:`AUTO_LOG_RANGE`, else "linear" (one scale for a figure, so
    its panels compare)."""
    rng = max(m.dynamic_range for m in meshes)
    return ("log" if rng > AUTO_LOG_RANGE else "linear"), rng


def _frames_material(src: Source):
    if src.material is not None:
        return src.material
    if isinstance(src, TableSource):
        return src.recorded_material()
    return None


def _lookup_table(pv):
    lut = pv.LookupTable()
    rgba = np.full((256, 4), 255, np.uint8)
    rgba[:, :3] = np.round(colormap_table("viridis", 256) * 255)
    lut.values = rgba
    lut.scalar_range = (0.0, 1.0)
    return lut


def _add_scene(p, pv, meshes, wi, material, lut, overlay: bool):
    """The 3D content of one panel: horizon disc, lobes, incident arrow, mirror line,
    frames, axis labels, fixed camera."""
    p.set_background("white")
    p.add_mesh(pv.Disc(center=(0, 0, 0), inner=0.0, outer=1.3, normal=(0, 0, 1), r_res=1,
                       c_res=120), color=(0.55, 0.55, 0.6), opacity=0.25)
    for k, m in enumerate(meshes):
        grid = m.to_pyvista()
        if k == 0:
            # overlaid lobes coincide where they agree: a see-through surface keeps the
            # wireframes of the others visible instead of z-fighting with them
            p.add_mesh(grid, scalars="radius", cmap=lut, clim=(0.0, 1.0), smooth_shading=True,
                       show_scalar_bar=False, opacity=0.45 if overlay and len(meshes) > 1 else 1.0)
        else:
            # every 4th node line: a full-resolution wireframe turns into a dark blob
            sub = grid.extract_subset((0, grid.dimensions[0] - 1, 0, grid.dimensions[1] - 1,
                                       0, 0), (4, 4, 1)) if min(grid.dimensions[:2]) > 16 \
                else grid
            p.add_mesh(sub, style="wireframe", color=_OVERLAY_COLORS[(k - 1) % 3],
                       line_width=1, show_scalar_bar=False)
    p.add_mesh(pv.Arrow(start=1.35 * wi, direction=-wi, scale=1.3, tip_length=0.12,
                        tip_radius=0.035, shaft_radius=0.012), color=_ARROW_COLOR,
               ambient=0.5)
    mirror = np.array([-wi[0], -wi[1], wi[2]])
    p.add_mesh(pv.Line((0.0, 0.0, 0.0), tuple(1.45 * mirror)), color=(0.35, 0.35, 0.35),
               line_width=1)
    if material is not None:
        for k, layer in enumerate(material.interfaces):
            a = math.radians(layer.rotation_deg)
            t = np.array([math.cos(a), math.sin(a), 0.0])
            b = np.array([-math.sin(a), math.cos(a), 0.0])
            z = np.array([0.0, 0.0, 0.004 * (k + 1)])
            color = _FRAME_COLORS[k % len(_FRAME_COLORS)]
            # deeper layers drawn shorter, so frames with the same rotation all show
            length = 1.25 * 0.85 ** k
            p.add_mesh(pv.Line(tuple(z - length * t), tuple(z + length * t)), color=color,
                       line_width=4)
            p.add_mesh(pv.Line(tuple(z - 0.5 * length * b), tuple(z + 0.5 * length * b)),
                       color=color, line_width=2)
    p.add_point_labels(np.array([[1.45, 0.0, 0.0], [0.0, 1.45, 0.0]]), ["x", "y"],
                       show_points=False, shape=None, font_size=14, text_color="black",
                       always_visible=True)
    p.camera_position = [CAMERA[0], CAMERA[1], CAMERA[2]]
    p.camera.view_angle = 30.0


def _incidences(theta_i, phi_i):
    th = list(theta_i) if isinstance(theta_i, (list, tuple, np.ndarray)) else [theta_i]
    ph = list(phi_i) if isinstance(phi_i, (list, tuple, np.ndarray)) else [phi_i] * len(th)
    if len(ph) == 1 and len(th) > 1:
        ph = ph * len(th)
    if not th or len(ph) != len(th):
        raise InputError("phi_i", f"give one φi or one per θi ({len(th)}), got {len(ph)}")
    return list(zip(th, ph))


def _check_png(path):
    if path is not None and not str(path).lower().endswith(".png"):
        raise InputError("output", f"{path}: lobe and slice plots are written as .png")


def plot_lobe(sources, theta_i, phi_i=0.0, *, layout: str = "side", scale: str = "auto",
              decades: float = 3.0, channel: str = "Y", resolution=None,
              reference_resolution=None, frames: bool = False, shared_scale: str = "column",
              panel_size=(420, 420), title: str | None = None, path=None) -> LobePlot:
    """Render lobes of one or several sources.

    sources: a source or a list (Source, Material, Dataset or path; see
    :func:`~brdfgen.plot.source.load_source`).  theta_i: degrees, one or a list (a grid
    over incident angles: one column each); phi_i: degrees, one or one per θi.
    scale: "auto" (log when a lobe's peak exceeds its mean by > AUTO_LOG_RANGE), "linear"
    or "log"; decades: of the log scale.
    layout: "side" (a row per source) or "overlay" (all sources in one panel: the first
    as a coloured surface, the others as wireframes).  shared_scale: normalise the
    lobes of a column together ("column", so analytic and reference compare), all panels
    together ("all"), or each on its own ("panel").  resolution /
    reference_resolution: node counts of deterministic / Monte Carlo lobes.  frames:
    draw each layer's tangent (long line) and bitangent (short line), turned by its
    rotation_deg (table sources: the material their metadata records).  panel_size:
    (width, height) pixels of one panel.  path: write the image as PNG.
    """
    if not isinstance(sources, (list, tuple)):
        sources = [sources]
    srcs = [load_source(s) for s in sources]
    if not srcs:
        raise InputError("sources", "give at least one source")
    if layout not in LAYOUTS:
        raise InputError("layout", f"{layout!r} is not one of {', '.join(LAYOUTS)}")
    if shared_scale not in SHARED:
        raise InputError("shared_scale", f"{shared_scale!r} is not one of {', '.join(SHARED)}")
    try:
        pw, ph = (int(x) for x in panel_size)
    except (TypeError, ValueError):
        raise InputError("panel_size", f"expected (width, height), got {panel_size!r}") from None
    if not (64 <= pw <= 4096 and 64 <= ph <= 4096):
        raise InputError("panel_size", f"({pw}, {ph}) is out of range: 64 .. 4096 pixels")
    _check_png(path)
    _check_scale(scale, decades)
    inc = _incidences(theta_i, phi_i)
    for t, p_ in inc:
        check_angle(t, "theta_i", 0.0, 90.0, hi_open=True)
        check_angle(p_, "phi_i", -1e6, 1e6)
    if resolution is not None:
        _check_resolution(resolution)
    if reference_resolution is not None:
        _check_resolution(reference_resolution, "reference_resolution")

    # grid[k][c]: source k at incidence c
    grid = []
    for s in srcs:
        res = reference_resolution if isinstance(s, ReferenceSource) and \
            reference_resolution is not None else resolution
        grid.append([lobe_mesh(s, t, p_, resolution=res, scale="linear", decades=decades,
                               channel=channel) for t, p_ in inc])
    chosen, dyn = auto_scale([m for row in grid for m in row])
    scale_note = f"{scale} scale"
    if scale == "auto":
        scale = chosen
        scale_note = f"{scale} scale (auto: peak/mean {dyn:.3g} " + \
            (">" if scale == "log" else "≤") + f" {AUTO_LOG_RANGE:g})"
    grid = [[dataclasses.replace(m, scale=scale) for m in row] for row in grid]
    if shared_scale == "all":
        top = max(m.max_value for row in grid for m in row)
        grid = [[m.with_norm(top if top > 0 else 1.0) for m in row] for row in grid]
    elif shared_scale == "column":
        for c in range(len(inc)):
            top = max(grid[k][c].max_value for k in range(len(srcs)))
            for k in range(len(srcs)):
                grid[k][c] = grid[k][c].with_norm(top if top > 0 else 1.0)

    rows = 1 if layout == "overlay" else len(srcs)
    cols = len(inc)
    shot = _render(grid, srcs, rows, cols, pw, ph, layout, frames)
    image = _compose(shot, grid, srcs, rows, cols, pw, ph, layout, scale, decades, channel,
                     frames, title, scale_note)
    if path is not None:
        from .png import write_png
        write_png(path, image)
    return LobePlot(image, grid, layout, str(path) if path is not None else None, scale,
                    scale_note)


def _render(grid, srcs, rows, cols, pw, ph, layout, frames) -> np.ndarray:
    from ._vtk import pyvista
    pv = pyvista()
    p = pv.Plotter(off_screen=True, shape=(rows, cols), window_size=(cols * pw, rows * ph),
                   border=False)
    try:
        lut = _lookup_table(pv)
        for r in range(rows):
            for c in range(cols):
                p.subplot(r, c)
                meshes = [grid[k][c] for k in range(len(srcs))] if layout == "overlay" \
                    else [grid[r][c]]
                src = srcs[0] if layout == "overlay" else srcs[r]
                material = _frames_material(src) if frames else None
                _add_scene(p, pv, meshes, meshes[0].wi, material, lut, layout == "overlay")
        img = p.screenshot(None, return_img=True)
    finally:
        p.close()
    return np.ascontiguousarray(img[..., :3])


def _short_value(v: float) -> str:
    return f"{v:.3g}"


def _compose(shot, grid, srcs, rows, cols, pw, ph, layout, scale, decades, channel, frames,
             title, scale_note) -> np.ndarray:
    top = 26 if title else 0
    bar_w = 110
    fig = PixelFigure(cols * pw + bar_w, rows * ph + top)
    fig.image(shot, 0, top)
    if title:
        fig.text(title, fig.width // 2, 5, 15, anchor="ct")
    fsize = max(10, min(13, pw // 32))
    for r in range(rows):
        for c in range(cols):
            x0, y0 = c * pw, top + r * ph
            fig.frame(x0 + 1, y0 + 1, x0 + pw - 1, y0 + ph - 1, (200, 200, 200))
            meshes = [grid[k][c] for k in range(len(srcs))] if layout == "overlay" \
                else [grid[r][c]]
            m0 = meshes[0]
            y = y0 + 6
            fig.text(f"θi = {m0.theta_i:g}°, φi = {m0.phi_i:g}°", x0 + 8, y, fsize)
            y += fsize + 5
            for k, m in enumerate(meshes):
                color = (0, 0, 0) if k == 0 else tuple(int(255 * x) for x in
                                                       _OVERLAY_COLORS[(k - 1) % 3])
                mark = "" if len(meshes) == 1 else ("surface: " if k == 0 else "wireframe: ")
                fig.text(f"{mark}{m.label}", x0 + 8, y, fsize, color)
                y += fsize + 4
                fig.text(f"  max {channel}·cos θo = {_short_value(m.max_value)} 1/sr", x0 + 8,
                         y, fsize - 1, color)
                y += fsize + 4
            fig.text(f"radius 1 = {_short_value(m0.norm)} 1/sr", x0 + 8, y0 + ph - 8,
                     fsize - 1, (90, 90, 90), anchor="lb")
            src = srcs[0] if layout == "overlay" else srcs[r]
            material = _frames_material(src) if frames else None
            if material is not None:
                yy = y0 + ph - 8 - (fsize + 3) * len(material.interfaces) - fsize
                for k, layer in enumerate(material.interfaces):
                    color = tuple(int(255 * x) for x in _FRAME_COLORS[k % len(_FRAME_COLORS)])
                    fig.text(f"layer {k} {layer.type}: α = ({layer.alpha_x:g}, "
                             f"{layer.alpha_y:g}), {layer.rotation_deg:g}°",
                             x0 + pw - 8, yy, fsize - 1, color, anchor="rt")
                    yy += fsize + 3
    bx, by = cols * pw + 24, top + 40
    bh = max(60, min(rows * ph - 110, 320))
    if scale == "linear":
        fig.colorbar(bx, by, 18, bh, "viridis", 0.0, 1.0, "linear", title="value / max",
                     size=11)
    else:
        ticks = [10.0 ** -k for k in range(int(math.floor(decades)) + 1)]
        fig.colorbar(bx, by, 18, bh, "viridis", 10.0 ** -decades, 1.0, "log",
                     title="value / max", size=11, ticks=ticks)
    # the scale and, for "auto", why, in the colour bar's column
    head, _, why = scale_note.partition(" (auto: ")
    fig.text(head, bx + 9, by + bh + 8, 11, anchor="ct")
    if why:
        rule, _, value = why.rstrip(")").partition(" ")
        lines = ["auto: " + rule, value]
        for k, line in enumerate(lines):
            fig.text(line, bx + 9, by + bh + 24 + 12 * k, 9, (90, 90, 90), anchor="ct")
    return fig.render()
