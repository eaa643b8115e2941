"""2D slices of a BRDF, with colour bars and axis labels in degrees.

Two kinds:

- ``theta_h_theta_d`` -- the "image slice" of BRDF Explorer: θh along x, θd along y, at
  fixed φd (and φh for anisotropic tables).  For a Rusinkiewicz table every pixel block is
  one table cell, read directly (no interpolation): ``values[i, j]`` is cell (θh_i, θd_j)
  at the φd (φh) cell nearest the requested angle after the table's folds, and the x axis
  is spaced like the θh axis (sqrt-warped for MERL-like tables), ticks labelled in θh
  degrees.  For a material or a spherical table the same grid (θh at MERL's sqrt-warped
  cell centres, θd linear) is evaluated or looked up.
- ``hemisphere`` -- f(wi, ωo) over the outgoing hemisphere for a fixed wi, seen from
  above (x right, y up: φo counter-clockwise from +x), with θo circles every 30°.
  Projection ``equidistant`` (radius ∝ θo) or ``orthographic`` (radius = sin θo).

Values are f in 1/sr of one channel (Y = Rec. 709 luminance, or R, G, B), optionally
times cos θo; cells without a value (a direction below the horizon) are NaN and grey.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..conventions import spherical_to_direction
from ..errors import InputError
from ..io.dataset import warp_forward
from .colormap import apply_colormap, channel_values, scalar_to_unit
from .lobe import _check_png, _check_scale
from .figure import PixelFigure, px_to_pt
from .source import TableSource, check_angle, load_source

__all__ = ["SliceResult", "plot_slice", "slice_values", "SLICE_KINDS", "PROJECTIONS"]

SLICE_KINDS = ("theta_h_theta_d", "hemisphere")
PROJECTIONS = ("equidistant", "orthographic")
_KIND_ALIASES = {"hd": "theta_h_theta_d", "theta_h_theta_d": "theta_h_theta_d",
                 "hemisphere": "hemisphere"}
#: Default θh × θd grid of a material (MERL's 90 × 90).
DEFAULT_HD_RESOLUTION = (90, 90)
_NAN_COLOR = (0.82, 0.82, 0.82)


@dataclass
class SliceResult:
    """The numbers behind a slice.

    values: the plotted scalar (1/sr; NaN = no value) -- ``theta_h_theta_d``: (n_θh, n_θd)
    indexed [θh, θd] (data order); ``hemisphere``: (N, N) in image order (row 0 at the
    top).  cells: the RGB f behind it (same leading shape, 3).  x, y: coordinates
    (radians) of the columns/rows of ``values`` -- θh and θd cell centres, or the
    hemisphere's θo, φo per pixel (x = θo, y = φo, both (N, N)).  pixel_values: the value
    of every pixel of the plotted panel before colour mapping, image order.  exact_cells:
    whether values are the table's own cells (no interpolation).  fixed: the fixed angles
    used, degrees.  vmin, vmax, scale: the colour range.  image: the figure (H, W, 3).
    """

    kind: str
    label: str
    channel: str
    values: np.ndarray
    cells: np.ndarray
    x: np.ndarray
    y: np.ndarray
    pixel_values: np.ndarray
    exact_cells: bool
    fixed: dict
    vmin: float
    vmax: float
    scale: str
    image: np.ndarray | None = None
    path: str | None = None
    panel_origin: tuple = field(default=(0, 0))


def _nearest_cell(axis, angle: float) -> int:
    t = float(axis.continuous_index(np.array([angle]))[0])
    k = int(np.rint(t))
    n = axis.values.size
    return k % n if axis.periodic else min(max(k, 0), n - 1)


def _fold_phi_d(phi, folds):
    if "reciprocity" in folds:
        return phi % math.pi
    if "mirror" in folds:
        phi %= 2.0 * math.pi
        return 2.0 * math.pi - phi if phi > math.pi else phi
    return phi % (2.0 * math.pi)


def _hd_table_cells(src: TableSource, phi_d, phi_h):
    """Cells (n_θh, n_θd, 3) of a Rusinkiewicz table at the nearest φd (φh) cell."""
    from ..tables.sample import table_folds
    ds = src.dataset
    folds = table_folds(ds)
    names = [a.name for a in ds.axes]
    sel = []
    fixed = {}
    for a in ds.axes:
        if a.name in ("theta_h", "theta_d"):
            sel.append(slice(None))
        elif a.name == "phi_d":
            k = _nearest_cell(a, _fold_phi_d(phi_d, folds))
            sel.append(k)
            fixed["phi_d"] = math.degrees(a.values[k])
        else:   # phi_h
            ph = phi_h % math.pi if "half_turn" in folds else phi_h % (2.0 * math.pi)
            k = _nearest_cell(a, ph)
            sel.append(k)
            fixed["phi_h"] = math.degrees(a.values[k])
    cells = np.asarray(ds.data[tuple(sel)], np.float64)
    if names.index("theta_h") > names.index("theta_d"):
        cells = np.swapaxes(cells, 0, 1)
    th, td = ds.axis("theta_h"), ds.axis("theta_d")
    valid = np.all(cells >= 0.0, axis=-1)
    return cells, valid, th, td, fixed


def _hd_grid_cells(src, phi_d, phi_h, resolution):
    from ..io.dataset import Axis
    from ..reference.table_param import half_diff_to_directions
    n_h, n_d = resolution
    th = Axis.regular("theta_h", 0.0, 0.5 * math.pi, n_h, warp="sqrt")
    td = Axis.regular("theta_d", 0.0, 0.5 * math.pi, n_d)
    wi, wo = half_diff_to_directions(th.values[:, None], phi_h, td.values[None, :], phi_d)
    wi = wi / np.linalg.norm(wi, axis=-1)[..., None]
    wo = wo / np.linalg.norm(wo, axis=-1)[..., None]
    valid = (wi[..., 2] > 0.0) & (wo[..., 2] > 0.0)
    cells = np.zeros(wi.shape)
    if valid.any():
        cells[valid] = src.evaluate(wi[valid], wo[valid])
    return cells, valid, th, td, {"phi_d": math.degrees(phi_d) % 360.0,
                                  "phi_h": math.degrees(phi_h) % 360.0}


def _hemisphere_coords(n: int, projection: str):
    c = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    x, y = np.meshgrid(c, -c)            # row 0 at the top: y decreasing downward
    rho = np.hypot(x, y)
    inside = rho < 1.0
    theta = np.where(inside, rho * 0.5 * math.pi if projection == "equidistant"
                     else np.arcsin(np.minimum(rho, 1.0)), 0.0)
    phi = np.mod(np.arctan2(y, x), 2.0 * math.pi)
    return theta, phi, inside


def slice_values(source, kind: str = "theta_h_theta_d", *, phi_d: float = 90.0,
                 phi_h: float = 0.0, theta_i: float = 30.0, phi_i: float = 0.0,
                 channel: str = "Y", cosine: bool = False, resolution=None,
                 projection: str = "equidistant") -> dict:
    """The numbers of a slice without drawing it: a dict with ``values``, ``cells``,
    ``x``, ``y``, ``valid``, ``exact_cells``, ``fixed``, ``label`` (see
    :class:`SliceResult`; angles in degrees).  resolution: (n_θh, n_θd) of a material's
    θh × θd grid (a Rusinkiewicz table uses its own cells), or N pixels across the
    hemisphere (default 361)."""
    src = load_source(source)
    kind = _KIND_ALIASES.get(kind, kind)
    if kind not in SLICE_KINDS:
        raise InputError("kind", f"{kind!r} is not one of {', '.join(SLICE_KINDS)} (or hd)")
    if projection not in PROJECTIONS:
        raise InputError("projection", f"{projection!r} is not one of {', '.join(PROJECTIONS)}")
    channel_values(np.zeros(3), channel)   # validates the name
    if kind == "theta_h_theta_d":
        pd = math.radians(check_angle(phi_d, "phi_d", -360.0, 360.0))
        ph = math.radians(check_angle(phi_h, "phi_h", -360.0, 360.0))
        res = DEFAULT_HD_RESOLUTION if resolution is None else resolution
        try:
            res = tuple(int(r) for r in (res if isinstance(res, (list, tuple)) else (res, res)))
        except (TypeError, ValueError):
            raise InputError("resolution", f"expected (n_theta_h, n_theta_d), got "
                             f"{resolution!r}") from None
        if len(res) != 2 or not all(2 <= r <= 2048 for r in res):
            raise InputError("resolution", f"{resolution!r}: need two counts in [2, 2048]")
        exact = isinstance(src, TableSource) and src.parameterization == "rusinkiewicz"
        if exact:
            cells, valid, th, td, fixed = _hd_table_cells(src, pd, ph)
        else:
            cells, valid, th, td, fixed = _hd_grid_cells(src, pd, ph, res)
        x, y = th.values, td.values
        cos_o = None
        if cosine:
            from ..reference.table_param import half_diff_to_directions
            _, wo = half_diff_to_directions(x[:, None], math.radians(fixed.get("phi_h", 0.0)),
                                            y[None, :], math.radians(fixed["phi_d"]))
            cos_o = np.clip(wo[..., 2], 0.0, 1.0)
        meta = {"theta_h_axis": th, "theta_d_axis": td}
    else:
        ti = check_angle(theta_i, "theta_i", 0.0, 90.0, hi_open=True)
        pi_ = check_angle(phi_i, "phi_i", -1e6, 1e6) % 360.0
        n = 361 if resolution is None else resolution
        if isinstance(n, (list, tuple)):
            n = n[0]
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 8 <= n <= 4096:
            raise InputError("resolution", f"hemisphere pixels across must be an integer in "
                             f"[8, 4096], got {n!r}")
        theta, phi, inside = _hemisphere_coords(int(n), projection)
        wi = spherical_to_direction(math.radians(ti), math.radians(pi_))
        wo = spherical_to_direction(theta, phi)
        valid = inside & (wo[..., 2] > 0.0)
        cells = np.zeros(wo.shape)
        if valid.any():
            cells[valid] = src.evaluate(wi, wo[valid])
        x, y = theta, phi
        cos_o = wo[..., 2] if cosine else None
        exact = False
        fixed = {"theta_i": ti, "phi_i": pi_}
        meta = {"projection": projection, "inside": inside}
    values = channel_values(cells, channel)
    if cos_o is not None:
        values = values * cos_o
    values = np.where(valid, values, np.nan)
    return {"values": values, "cells": cells, "x": x, "y": y, "valid": valid,
            "exact_cells": exact, "fixed": fixed, "label": src.label, "kind": kind, **meta}


def plot_slice(source, kind: str = "theta_h_theta_d", *, phi_d: float = 90.0,
               phi_h: float = 0.0, theta_i: float = 30.0, phi_i: float = 0.0,
               channel: str = "Y", cosine: bool = False, scale: str = "log",
               decades: float = 4.0, vmin: float | None = None, vmax: float | None = None,
               resolution=None, projection: str = "equidistant", panel_px: int = 360,
               title: str | None = None, path=None) -> SliceResult:
    """Draw a slice (module docstring) and return its numbers.

    source: a scene-file material, a table file, a Material, Dataset or Source.
    kind: "theta_h_theta_d" (alias "hd"; phi_d, phi_h in degrees) or "hemisphere"
    (theta_i ∈ [0, 90), phi_i in degrees).  channel: Y, R, G or B.  cosine: plot
    f·cos θo instead of f.  scale: "log" (decades below vmax) or "linear"; vmin, vmax:
    the colour range in 1/sr (default: [vmax·10^−decades or 0, the slice's maximum]).
    panel_px: the panel's size in pixels (θh × θd: rounded to whole cells).
    path: write the figure as PNG.
    """
    _check_png(path)
    decades = _check_scale(scale, decades, ("linear", "log"))
    if isinstance(panel_px, bool) or not isinstance(panel_px, (int, np.integer)) or \
            not 32 <= panel_px <= 4096:
        raise InputError("panel_px", f"must be an integer in [32, 4096], got {panel_px!r}")
    if kind in ("hemisphere",) and resolution is None:
        resolution = int(panel_px)
    sv = slice_values(source, kind, phi_d=phi_d, phi_h=phi_h, theta_i=theta_i, phi_i=phi_i,
                      channel=channel, cosine=cosine, resolution=resolution,
                      projection=projection)
    values = sv["values"]
    finite = values[np.isfinite(values)]
    top = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    hi = top if vmax is None else float(vmax)
    lo = (hi * 10.0 ** -decades if scale == "log" else 0.0) if vmin is None else float(vmin)
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo and
            (scale == "linear" or lo > 0)):
        raise InputError("vmin", f"colour range [{lo}, {hi}] is empty or not positive "
                         f"for a {scale} scale")
    qty = f"{channel} of f·cos θo" if cosine else f"{channel} of f"
    if sv["kind"] == "theta_h_theta_d":
        res = _draw_hd(sv, lo, hi, scale, int(panel_px), qty, title)
    else:
        res = _draw_hemisphere(sv, lo, hi, scale, qty, title)
    fig, pixel_values, origin = res
    image = fig.render()
    out = SliceResult(sv["kind"], sv["label"], channel, values, sv["cells"], sv["x"], sv["y"],
                      pixel_values, sv["exact_cells"], sv["fixed"], lo, hi, scale,
                      image, str(path) if path is not None else None, origin)
    if path is not None:
        from .png import write_png
        write_png(path, image)
    return out


_MARGIN_L, _MARGIN_T, _MARGIN_B, _MARGIN_R = 64, 58, 52, 130
_GREY = (90, 90, 90)


def _panel_figure(w, h):
    return PixelFigure(_MARGIN_L + w + _MARGIN_R, _MARGIN_T + h + _MARGIN_B)


def _colorbar(fig, x, y, h, lo, hi, scale, qty):
    fig.colorbar(x + 24, y + 10, 18, h - 20, "viridis", lo, hi, scale,
                 title=f"{qty} (1/sr)", size=11)


def _data_axes(fig, x0, y0, w, h):
    """Axes framing the image box [x0, x0 + w) × [y0, y0 + h) with data coordinates
    u, v ∈ [0, 1] across it; its 1-pixel frame lies just outside the image pixels."""
    ax = fig.axes(x0 - 1, y0 - 1, w + 2, h + 2)
    ax.set_xlim(-1.0 / w, 1.0 + 1.0 / w)
    ax.set_ylim(-1.0 / h, 1.0 + 1.0 / h)
    for spine in ax.spines.values():
        spine.set_linewidth(px_to_pt(1))
    ax.tick_params(labelsize=px_to_pt(11), width=px_to_pt(1), length=5)
    return ax


def _draw_hd(sv, lo, hi, scale, panel_px, qty, title):
    values = sv["values"]
    n_h, n_d = values.shape
    cx = max(1, panel_px // n_h)
    cy = max(1, panel_px // n_d)
    # image order: θh along x (left → right), θd along y (bottom → top)
    pixel_values = np.repeat(np.repeat(values.T[::-1], cy, 0), cx, 1)
    h, w = pixel_values.shape
    fig = _panel_figure(w, h)
    x0, y0 = _MARGIN_L, _MARGIN_T
    fig.image(apply_colormap(scalar_to_unit(pixel_values, lo, hi, scale), "viridis",
                             _NAN_COLOR), x0, y0)
    ax = _data_axes(fig, x0, y0, w, h)
    th_axis = sv["theta_h_axis"]
    ulo = float(warp_forward(th_axis.warp, th_axis.range[0]))
    uhi = float(warp_forward(th_axis.warp, th_axis.range[1]))
    xt = [(deg, (float(warp_forward(th_axis.warp, math.radians(deg))) - ulo) / (uhi - ulo))
          for deg in (0, 2, 5, 10, 20, 30, 45, 60, 90)]
    xt = [(d, u) for d, u in xt if 0.0 <= u <= 1.0]
    ax.set_xticks([u for _, u in xt], [f"{d}" for d, _ in xt])
    warp_note = f", {th_axis.warp}-spaced" if th_axis.warp != "linear" else ""
    ax.set_xlabel(f"θh (degrees{warp_note})", fontsize=px_to_pt(12))
    td_axis = sv["theta_d_axis"]
    span = td_axis.range[1] - td_axis.range[0]
    ax.set_yticks([(math.radians(d) - td_axis.range[0]) / span for d in range(0, 91, 15)],
                  [f"{d}" for d in range(0, 91, 15)])
    ax.set_ylabel("θd (degrees)", fontsize=px_to_pt(12))
    fx = sv["fixed"]
    fixed = ", ".join(f"{'φd' if k == 'phi_d' else 'φh'} = {v:.4g}°" for k, v in fx.items())
    note = "table cells" if sv["exact_cells"] else "evaluated at cell centres"
    fig.text(title or f"{sv['label']}: θh × θd at {fixed}", x0, 8, 13)
    fig.text(f"{note}; grey: no value (below the horizon)", x0, 26, 10, _GREY)
    _colorbar(fig, x0 + w, y0, h, lo, hi, scale, qty)
    return fig, pixel_values, (x0, y0)


def _draw_hemisphere(sv, lo, hi, scale, qty, title):
    from matplotlib.patches import Circle
    values = sv["values"]
    n = values.shape[0]
    fig = _panel_figure(n, n)
    x0, y0 = _MARGIN_L, _MARGIN_T
    rgb = apply_colormap(scalar_to_unit(values, lo, hi, scale), "viridis", _NAN_COLOR)
    rgb[~sv["inside"]] = 255
    fig.image(rgb, x0, y0)
    ov = fig.overlay()
    cx, cy, r = x0 + n / 2, y0 + n / 2, n / 2
    proj = sv["projection"]

    def radius(theta_deg):
        t = math.radians(theta_deg)
        return r * (theta_deg / 90.0 if proj == "equidistant" else math.sin(t))

    white, line = (1.0, 1.0, 1.0), px_to_pt(1)
    for deg in (30, 60):
        ov.add_patch(Circle((cx, cy), radius(deg), fill=False, edgecolor=white, linewidth=line))
        fig.text(f"{deg}°", cx + radius(deg) + 2, cy + 2, 10, (255, 255, 255))
    ov.add_patch(Circle((cx, cy), r, fill=False, edgecolor="black", linewidth=line))
    for k in range(4):
        a = k * 0.5 * math.pi
        ov.plot([cx, cx + r * math.cos(a)], [cy, cy - r * math.sin(a)], color=white,
                linewidth=px_to_pt(0.6))
    fig.text("φo = 0°", cx + r + 6, cy, 11, anchor="lm")
    fig.text("90°", cx, cy - r - 4, 11, anchor="cb")
    fig.text("180°", cx - r - 6, cy, 11, anchor="rm")
    fig.text("270°", cx, cy + r + 4, 11, anchor="ct")
    ti, pi_ = sv["fixed"]["theta_i"], sv["fixed"]["phi_i"]
    for theta_deg, phi_deg, color, tag in ((ti, pi_, (230, 60, 30), "wi"),
                                           (ti, pi_ + 180.0, (255, 255, 255), "mirror")):
        rr = radius(theta_deg)
        px = cx + rr * math.cos(math.radians(phi_deg))
        py = cy - rr * math.sin(math.radians(phi_deg))
        ov.add_patch(Circle((px, py), 5, fill=False, edgecolor=tuple(c / 255 for c in color),
                            linewidth=px_to_pt(2)))
        fig.text(tag, px + 7, py - 7, 10, color, anchor="lb")
    fig.text(title or f"{sv['label']}: f(wi, ωo) at θi = {ti:g}°, φi = {pi_:g}°", x0, 8, 13)
    fig.text(f"view from above, {proj} projection (θo circles at 30°, 60°, 90°)", x0, 26,
             10, _GREY)
    _colorbar(fig, x0 + n + 30, y0, n, lo, hi, scale, qty)
    return fig, values, (x0, y0)
