"""The figure grids of the anisotropic layering paper (Yamaguchi et al. 2019), reproduced
as previews: a dielectric coat over a conductor base, the analytic model beside the
Monte Carlo reference, with a relative-error image per cell.

- ``coat_roughness``: rows = the coat's (α_x, α_y) at (0.01, 0.01), (0.05, 0.01),
  (0.1, 0.01), (0.2, 0.01), (0.5, 0.01); columns = the base's (isotropic) α from 0.01 to
  0.5.
- ``rotation``: rows = the coat frame's rotation_deg, columns = the base frame's, each
  0 → 180° (both layers anisotropic, so the turn of each frame shows).

Every cell is a sphere preview (:func:`brdfgen.plot.preview.render_preview`) under the
directional light only: the reference then costs ``samples`` walks per pixel, which keeps
the default grids (48 px, 256 walks) to a couple of minutes on two cores.  The error image
is the signed relative difference of luminance, (Y_analytic − Y_reference) /
max(Y_reference, 1% of the cell's peak), on a blue-white-red scale; each cell also gets
its energy-relative RMS difference and the reference's own noise level (the JSON file
beside the PNG has them all), so a difference can be told from Monte Carlo noise.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..material import Material
from .colormap import apply_colormap, luminance, scalar_to_unit, tonemap
from .preview import DEFAULT_INTENSITY, DEFAULT_LIGHT, _check_vector, render_preview, write_exr
from .figure import PixelFigure, text_size
from .source import AnalyticSource, ReferenceSource

__all__ = ["FigureResult", "plot_figures", "figure_materials", "FIGURES", "COAT_ALPHAS",
           "BASE_ALPHAS", "ROTATIONS", "ROTATION_COAT_ALPHA", "ROTATION_BASE_ALPHA"]

FIGURES = ("coat_roughness", "rotation")
COAT_ALPHAS = ((0.01, 0.01), (0.05, 0.01), (0.1, 0.01), (0.2, 0.01), (0.5, 0.01))
BASE_ALPHAS = (0.01, 0.05, 0.1, 0.2, 0.5)
ROTATIONS = (0.0, 45.0, 90.0, 135.0, 180.0)
#: The layers' roughness in the rotation figure: both anisotropic, the coat's spread big
#: enough to shape the base lobe it transmits.
ROTATION_COAT_ALPHA = (0.2, 0.01)
ROTATION_BASE_ALPHA = (0.3, 0.05)
COAT_IOR = 1.5
BASE = "Au"
#: The error image's scale: ± this relative difference at the ends of the colour map.
ERROR_RANGE = 0.5


@dataclass
class FigureResult:
    """One figure grid.  analytic, reference (R, C, H, W, 3): linear radiance per cell;
    reference_stderr the same shape; error (R, C, H, W): signed relative luminance
    difference (NaN off the sphere); stats[r][c]: dict with ``rel_rmse`` (energy-relative
    RMS of Y_a − Y_r over the sphere), ``noise`` (the same measure of the reference's
    standard error) and ``mean_analytic`` / ``mean_reference`` (mean Y); materials[r][c]:
    the Material of each cell; row_labels, col_labels; image (uint8) and the written
    paths."""

    name: str
    row_labels: list
    col_labels: list
    materials: list
    analytic: np.ndarray
    reference: np.ndarray
    reference_stderr: np.ndarray
    error: np.ndarray
    stats: list
    image: np.ndarray
    paths: dict = field(default_factory=dict)


def _layers(coat_alpha, base_alpha, coat_rot, base_rot, coat_ior, base):
    base_layer = {"type": "conductor", "alpha": list(base_alpha), "rotation_deg": base_rot}
    if isinstance(base, str):
        base_layer["ior"] = base
    else:
        base_layer["ior"], base_layer["k"] = list(base[0]), list(base[1])
    return {"layers": [{"type": "dielectric", "ior": coat_ior, "alpha": list(coat_alpha),
                        "rotation_deg": coat_rot}, base_layer]}


def figure_materials(name: str, *, coat_alphas=COAT_ALPHAS, base_alphas=BASE_ALPHAS,
                     rotations=ROTATIONS, rotation_coat_alpha=ROTATION_COAT_ALPHA,
                     rotation_base_alpha=ROTATION_BASE_ALPHA, coat_ior: float = COAT_IOR,
                     base=BASE) -> tuple:
    """(materials[r][c], row labels, column labels) of figure ``name``.  base: a
    conductor preset name or ((n_r, n_g, n_b), (k_r, k_g, k_b))."""
    if name == "coat_roughness":
        rows = [_pair(a, "coat_alphas") for a in coat_alphas]
        cols = [_pair(b, "base_alphas") for b in base_alphas]
        mats = [[Material.from_dict(_layers(ca, ba, 0.0, 0.0, coat_ior, base),
                                    name=f"coat{ca}_base{ba[0]:g}") for ba in cols] for ca in rows]
        return (mats, [f"coat α = ({a[0]:g}, {a[1]:g})" for a in rows],
                [f"base α = {b[0]:g}" if b[0] == b[1] else f"base α = ({b[0]:g}, {b[1]:g})"
                 for b in cols])
    if name == "rotation":
        rots = [_real(r, "rotations") for r in rotations]
        ca = _pair(rotation_coat_alpha, "rotation_coat_alpha")
        ba = _pair(rotation_base_alpha, "rotation_base_alpha")
        mats = [[Material.from_dict(_layers(ca, ba, rc, rb, coat_ior, base),
                                    name=f"coat{rc:g}_base{rb:g}") for rb in rots] for rc in rots]
        return (mats, [f"coat at {r:g}°" for r in rots], [f"base at {r:g}°" for r in rots])
    raise InputError("figures", f"{name!r} is not one of {', '.join(FIGURES)}")


def _real(v, name):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(name, f"expected numbers, got {v!r}")
    return float(v)


def _pair(a, name):
    if isinstance(a, (int, float)) and not isinstance(a, bool):
        return (float(a), float(a))
    try:
        x, y = a
    except (TypeError, ValueError):
        raise InputError(name, f"expected α or (α_x, α_y), got {a!r}") from None
    return (_real(x, name), _real(y, name))


def _relative_error(ya, yr, inside):
    floor = 0.01 * float(np.max(yr[inside])) if inside.any() else 0.0
    denom = np.maximum(yr, floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(inside & (denom > 0), (ya - yr) / np.where(denom > 0, denom, 1.0), 0.0)
    return np.where(inside, e, np.nan)


def _cell_stats(ya, yr, sy, inside):
    ref2 = float(np.sum(yr[inside] ** 2))
    if ref2 <= 0:
        return {"rel_rmse": 0.0, "noise": 0.0, "mean_analytic": float(np.mean(ya[inside])),
                "mean_reference": 0.0}
    return {"rel_rmse": math.sqrt(float(np.sum((ya - yr)[inside] ** 2)) / ref2),
            "noise": math.sqrt(float(np.sum(sy[inside] ** 2)) / ref2),
            "mean_analytic": float(np.mean(ya[inside])),
            "mean_reference": float(np.mean(yr[inside]))}


def plot_figures(out_dir, figures=FIGURES, *, size: int = 48, samples: int = 256,
                 seed: int = 0, light=DEFAULT_LIGHT, intensity: float = DEFAULT_INTENSITY,
                 exposure: float = 0.0, error_range: float = ERROR_RANGE, exr: bool = False,
                 device: str | None = None, options=None, progress=None, **grid) -> dict:
    """Render the figure grids into ``out_dir``: ``<name>.png`` (analytic | reference |
    error) and ``<name>.json`` (per-cell statistics and settings); with ``exr`` also
    ``<name>_analytic.exr`` and ``<name>_reference.exr`` (linear radiance mosaics).

    figures: names from :data:`FIGURES` (None: all).  size: sphere pixels per cell (16 … 512).
    samples: Monte Carlo walks per pixel; seed: its RNG key.  light, intensity, exposure:
    as for :func:`~brdfgen.plot.preview.render_preview`.  error_range: the error colour
    scale's ends (relative).  options: the analytic model's ModelOptions.  progress: a
    callable(figure, done, total) called after each cell.  grid: the keyword arguments
    of :func:`figure_materials` (coat_alphas, base_alphas, rotations, …).
    Returns name → :class:`FigureResult`.
    """
    names = list(FIGURES) if figures is None else [figures] if isinstance(figures, str) \
        else list(figures)
    for n in names:
        if n not in FIGURES:
            raise InputError("figures", f"{n!r} is not one of {', '.join(FIGURES)}")
    if isinstance(size, bool) or not isinstance(size, int) or not 16 <= size <= 512:
        raise InputError("size", f"must be an integer in [16, 512], got {size!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise InputError("samples", f"must be an integer >= 2, got {samples!r}")
    if not (isinstance(error_range, (int, float)) and 0 < error_range <= 100):
        raise InputError("error_range", f"must be in (0, 100], got {error_range!r}")
    light = _check_vector(light, "light")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("output", f"{out} exists and is not a directory")
    grids = {n: figure_materials(n, **grid) for n in names}
    results = {}
    for n in names:
        mats, rows, cols = grids[n]
        results[n] = _render_figure(n, mats, rows, cols, out, size, samples, seed, light,
                                    intensity, exposure, error_range, exr, device, options,
                                    progress)
    return results


def _render_figure(name, mats, rows, cols, out, size, samples, seed, light, intensity,
                   exposure, error_range, exr, device, options, progress) -> FigureResult:
    nr, nc = len(mats), len(mats[0])
    shape = (nr, nc, size, size, 3)
    ana, ref, ref_se = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    err = np.full(shape[:-1], np.nan)
    stats = [[None] * nc for _ in range(nr)]
    inside = None
    common = dict(size=size, light=light, intensity=intensity, environment=None,
                  exposure=exposure, progress=False)
    for r in range(nr):
        for c in range(nc):
            m = mats[r][c]
            a = render_preview(AnalyticSource(m, options=options, device=device), **common)
            # the grid's own bar counts cells (brdfgen plot figures): no bar per cell
            b = render_preview(ReferenceSource(m, samples=samples, seed=seed, device=device,
                                               progress=False), **common)
            inside = a.alpha > 0
            ana[r, c], ref[r, c], ref_se[r, c] = a.radiance, b.radiance, b.stderr
            ya, yr, sy = luminance(a.radiance), luminance(b.radiance), luminance(b.stderr)
            err[r, c] = _relative_error(ya, yr, inside)
            stats[r][c] = _cell_stats(ya, yr, sy, inside)
            if progress is not None:
                progress(name, r * nc + c + 1, nr * nc)
    image = _compose(name, ana, ref, err, stats, rows, cols, inside, samples, exposure,
                     error_range)
    res = FigureResult(name, rows, cols, mats, ana, ref, ref_se, err, stats, image)
    from ..io.atomic import atomic_write_bytes
    from .png import write_png
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"{name}.png"
    write_png(png, image)
    res.paths["png"] = str(png)
    doc = {"figure": name, "rows": rows, "columns": cols, "size": size, "samples": samples,
           "seed": seed, "light": [float(x) for x in light],
           "intensity": intensity, "error": "(Y_analytic - Y_reference) / max(Y_reference, "
           "0.01 * max Y_reference); rel_rmse = sqrt(sum dY^2 / sum Y_ref^2) over the sphere; "
           "noise = the same of the reference's standard error",
           "materials": [[m.to_dict() for m in row] for row in mats], "cells": stats}
    js = out / f"{name}.json"
    atomic_write_bytes(js, json.dumps(doc, indent=1).encode())
    res.paths["json"] = str(js)
    if exr:
        for tag, arr in (("analytic", ana), ("reference", ref)):
            mosaic = arr.transpose(0, 2, 1, 3, 4).reshape(nr * size, nc * size, 3)
            p = out / f"{name}_{tag}.exr"
            write_exr(p, mosaic, None, {"figure": name, "which": tag, "rows": rows,
                                        "columns": cols, "cell_size": size})
            res.paths[f"exr_{tag}"] = str(p)
    return res


def _short(label: str) -> str:
    """The value part of a column label ("base α = 0.05" → "0.05", "base at 45°" → "45°")."""
    for sep in (" = ", " at "):
        if sep in label:
            return label.split(sep, 1)[1]
    return label


def _axis(label: str) -> str:
    """The quantity part of a column label ("base α", "base")."""
    for sep in (" = ", " at "):
        if sep in label:
            return label.split(sep, 1)[0] + (" frame" if sep == " at " else "")
    return ""


_TITLES = {"coat_roughness": "dielectric coat (IOR 1.5) over gold: coat α × base α",
           "rotation": "dielectric coat over gold: coat frame × base frame rotation"}
_NOTE = ("cell label: RMS of ΔY relative to the reference's energy; see the .json for the "
         "Monte Carlo noise per cell")
_NOTE_SMALL = ("per-cell RMS of ΔY relative to the reference's energy and the Monte Carlo "
               "noise: see the .json (cells too small to label)")


def figure_layout(name, nr, nc, size, rows, cols, samples) -> dict:
    """Pixel layout of a figure grid: every text's size is measured first, so blocks are
    as wide as their titles and nothing overlaps at any cell size."""
    gap, block_gap, pad = 4, 24, 8
    col_size = 10 if size >= 40 else 8
    blocks = [("analytic model", True), (f"Monte Carlo reference ({samples} walks/pixel)", True),
              ("relative error of Y (analytic − reference)", False)]
    title_size = 12
    grid_w = nc * (size + gap) - gap
    bw = max(grid_w, max(int(text_size(t, title_size)[0]) + 2 * pad for t, _ in blocks))
    # the value part of each column label must fit its column
    col_w = max(text_size(_short(c), col_size)[0] for c in cols)
    step = max(size + gap, int(col_w) + gap)
    grid_w = nc * step - gap
    bw = max(bw, grid_w)
    label_w = int(max(text_size(r, 11)[0] for r in rows)) + 2 * pad
    label_w = max(label_w, int(text_size(_axis(cols[0]) + " →", 10)[0]) + 2 * pad)
    cell_label = max(text_size(f"{100 * 0.999:.1f}%", 9)[0], text_size("100.0%", 9)[0])
    show_cell_labels = cell_label + 2 <= size
    note = _NOTE if show_cell_labels else _NOTE_SMALL
    top = 30 + 20 + 34
    bar = 110
    width = label_w + 3 * bw + 2 * block_gap + bar
    width = max(width, int(text_size(_TITLES.get(name, name), 15)[0]) + 2 * pad,
                int(text_size(note, 10)[0]) + 2 * pad)
    height = top + nr * (size + gap) + 40
    return dict(gap=gap, block_gap=block_gap, bw=bw, step=step, grid_w=grid_w,
                label_w=label_w, top=top, width=width, height=height, col_size=col_size,
                show_cell_labels=show_cell_labels, note=note, blocks=blocks,
                title_size=title_size)


def _compose(name, ana, ref, err, stats, rows, cols, inside, samples, exposure,
             error_range, return_figure=False):
    nr, nc, size = ana.shape[0], ana.shape[1], ana.shape[2]
    L = figure_layout(name, nr, nc, size, rows, cols, samples)
    fig = PixelFigure(L["width"], L["height"])
    fig.text(_TITLES.get(name, name), L["width"] // 2, 6, 15, anchor="ct")
    top, step, gap, label_w = L["top"], L["step"], L["gap"], L["label_w"]
    for k, (title, _) in enumerate(L["blocks"]):
        bx = label_w + k * (L["bw"] + L["block_gap"])
        gx = bx + (L["bw"] - L["grid_w"]) // 2          # the cell grid, centred in its block
        fig.text(title, bx + L["bw"] / 2, 34, L["title_size"], anchor="ct")
        data = (ana, ref, None)[k]
        for c in range(nc):
            fig.text(_short(cols[c]), gx + c * step + size / 2, top - 6, L["col_size"],
                     anchor="cb")
        for r in range(nr):
            for c in range(nc):
                x, y = gx + c * step, top + r * (size + gap)
                if data is not None:
                    cell = tonemap(data[r, c], exposure)
                    cell[~inside] = (40, 40, 40)
                else:
                    t = scalar_to_unit(err[r, c], -error_range, error_range)
                    cell = apply_colormap(t, "coolwarm", (1.0, 1.0, 1.0))
                fig.image(cell, x, y)
                if data is None and L["show_cell_labels"]:
                    fig.text(f"{100 * stats[r][c]['rel_rmse']:.1f}%", x + size - 1,
                             y + size - 1, 9, anchor="rb", box=(255, 255, 255))
    for r in range(nr):
        fig.text(rows[r], label_w - 8, top + r * (size + gap) + size / 2, 11, anchor="rm")
    fig.text(_axis(cols[0]) + " →", label_w - 8, top - 6, 10, anchor="rb")
    bx = label_w + 3 * L["bw"] + 2 * L["block_gap"] + 20
    fig.colorbar(bx, top + 10, 16, max(60, nr * (size + gap) - 30), "coolwarm", -error_range,
                 error_range, "linear", title="ΔY / Y", size=10)
    fig.text(L["note"], 8, L["height"] - 20, 10, (90, 90, 90))
    image = fig.render()
    return (image, fig) if return_figure else image
