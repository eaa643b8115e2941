"""2D slices: a θh × θd slice of a Rusinkiewicz table shows the table's own cells (every
pixel block is one cell, before and after colour mapping); a hemisphere slice shows f at
the pixel's direction; the figure has its labels' room and is not blank."""

import math

import numpy as np
import pytest

import brdfgen
import brdfgen.io
from brdfgen.conventions import spherical_to_direction
from brdfgen.errors import InputError
from brdfgen.io import Axis, Dataset
from brdfgen.plot import plot_slice, read_png, slice_values
from brdfgen.plot.colormap import LUMINANCE_WEIGHTS, apply_colormap, scalar_to_unit


def _aniso_table(rng):
    axes = [Axis.regular("theta_h", 0.0, math.pi / 2, 6, warp="sqrt"),
            Axis.regular("phi_h", 0.0, 2 * math.pi, 8, periodic=True),
            Axis.regular("theta_d", 0.0, math.pi / 2, 5),
            Axis.regular("phi_d", 0.0, 2 * math.pi, 12, periodic=True)]
    data = rng.uniform(0.01, 5.0, (6, 8, 5, 12, 3)).astype(np.float32)
    data[-1, :, -1, :, :] = -1.0      # "no value" cells
    return Dataset(data, axes, ("R", "G", "B"), {"table": {"folds": []}})


@pytest.fixture
def table_path(tmp_path, rng):
    ds = _aniso_table(rng)
    p = tmp_path / "t.brdf4d"
    brdfgen.io.write(p, ds)
    return p, ds


def test01_hd_pixels_are_table_cells(table_path, tmp_path):
    path, ds = table_path
    out = tmp_path / "s.png"
    res = plot_slice(str(path), "hd", phi_d=95.0, phi_h=100.0, scale="linear", panel_px=120,
                     path=out)
    # nearest cells, computed here from the cell centres (k + ½)·30° and (k + ½)·45°
    k_d = int(np.argmin(np.abs((np.arange(12) + 0.5) * 30.0 - 95.0)))
    k_h = int(np.argmin(np.abs((np.arange(8) + 0.5) * 45.0 - 100.0)))
    cells = ds.data[:, k_h, :, k_d, :].astype(np.float64)
    assert res.exact_cells
    assert res.fixed == {"phi_h": pytest.approx((k_h + 0.5) * 45.0),
                         "phi_d": pytest.approx((k_d + 0.5) * 30.0)}
    np.testing.assert_array_equal(res.cells, cells)
    want = np.where(cells[..., 0] >= 0, cells @ LUMINANCE_WEIGHTS, np.nan)
    np.testing.assert_allclose(res.values, want, rtol=1e-12)
    assert np.isnan(res.values[-1, -1]) and np.isfinite(res.values[0, 0])
    # pixel blocks: θh along x, θd up; 120 px / 6 cells = 20, 120 / 5 = 24
    assert res.pixel_values.shape == (5 * 24, 6 * 20)
    np.testing.assert_array_equal(res.pixel_values[::24, ::20], want.T[::-1])
    np.testing.assert_array_equal(res.pixel_values[23::24, 19::20], want.T[::-1])
    # and the written pixels are the colour-mapped cells
    img = read_png(out)
    np.testing.assert_array_equal(img, res.image)
    x0, y0 = res.panel_origin
    rgb = img[y0 + 12::24, x0 + 10::20][:5, :6]
    expect = apply_colormap(scalar_to_unit(want.T[::-1], res.vmin, res.vmax, "linear"),
                            "viridis", (0.82, 0.82, 0.82))
    np.testing.assert_array_equal(rgb, expect)
    assert res.vmax == pytest.approx(np.nanmax(want))


def test02_hd_folds_phi_d(tmp_path, rng):
    ds = _aniso_table(rng)
    ds.axes[3] = Axis.regular("phi_d", 0.0, math.pi, 12, periodic=True)
    ds.meta = {"table": {"folds": ["reciprocity"]}}
    sv = slice_values(ds, "hd", phi_d=200.0, phi_h=0.0)
    # φd = 200° is φd = 20° by reciprocity: cell 1 (centre 22.5°) of the 15° cells
    assert sv["fixed"]["phi_d"] == pytest.approx(22.5)
    np.testing.assert_array_equal(sv["cells"], ds.data[:, 0, :, 1, :])


def test03_hd_of_material_matches_evaluate():
    m = brdfgen.Material.from_dict({"layers": [
        {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 10}]})
    sv = slice_values(m, "hd", phi_d=90.0, phi_h=30.0, resolution=(9, 7))
    from brdfgen.reference.table_param import half_diff_to_directions
    th = ((np.arange(9) + 0.5) / 9) ** 2 * math.pi / 2
    td = (np.arange(7) + 0.5) / 7 * math.pi / 2
    wi, wo = half_diff_to_directions(th[:, None], math.radians(30), td[None, :],
                                     math.radians(90))
    ok = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    f = np.zeros(wi.shape)
    f[ok] = brdfgen.evaluate(m, wi[ok] / np.linalg.norm(wi[ok], axis=-1)[:, None],
                             wo[ok] / np.linalg.norm(wo[ok], axis=-1)[:, None],
                             backend="numpy")
    np.testing.assert_allclose(sv["x"], th)
    np.testing.assert_allclose(sv["values"][ok], (f @ LUMINANCE_WEIGHTS)[ok], rtol=1e-6)
    assert np.all(np.isnan(sv["values"][~ok]))
    assert not sv["exact_cells"]


def test04_hemisphere_values_at_pixel_directions(tmp_path):
    m = brdfgen.Material.from_dict({"layers": [
        {"type": "conductor", "ior": "Ag", "alpha": [0.2, 0.4]}]})
    res = plot_slice(m, "hemisphere", theta_i=35.0, phi_i=20.0, channel="G", cosine=True,
                     panel_px=64, path=tmp_path / "h.png")
    assert res.values.shape == (64, 64)
    wi = spherical_to_direction(math.radians(35), math.radians(20))
    for i, j in [(32, 32), (5, 30), (40, 12), (60, 33)]:
        x, y = (j + 0.5) / 32 - 1, 1 - (i + 0.5) / 32
        rho = math.hypot(x, y)
        wo = spherical_to_direction(rho * math.pi / 2, math.atan2(y, x))
        f = brdfgen.evaluate(m, wi, wo, backend="numpy")
        assert res.values[i, j] == pytest.approx(f[1] * wo[2], rel=1e-6)
    assert np.isnan(res.values[0, 0])          # a corner is outside the disc
    img = read_png(tmp_path / "h.png")
    assert img.shape == res.image.shape and img.shape[0] > 64 and img.shape[1] > 64
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test05_orthographic_projection():
    m = brdfgen.Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5,
                                                "alpha": 0.3}]})
    sv = slice_values(m, "hemisphere", theta_i=10.0, resolution=33, projection="orthographic")
    i, j = 16, 28   # x = 0.727, y = 0: sin θo = ρ
    x = (j + 0.5) / 16.5 - 1
    assert sv["x"][i, j] == pytest.approx(math.asin(abs(x)))


@pytest.mark.parametrize("kwargs,param", [
    (dict(kind="spiral"), "kind"),
    (dict(kind="hemisphere", theta_i=90.0), "theta_i"),
    (dict(kind="hd", phi_d=float("nan")), "phi_d"),
    (dict(kind="hd", scale="log", vmin=-1.0), "vmin"),
    (dict(kind="hd", channel="X"), "channel"),
    (dict(kind="hd", path="out.jpg"), "output"),
])
def test06_bad_input(kwargs, param):
    m = brdfgen.Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5}]})
    with pytest.raises(InputError) as exc:
        plot_slice(m, resolution=8 if kwargs.get("kind") == "hemisphere" else (4, 4),
                   **kwargs)
    assert exc.value.parameter == param


def test07_unknown_file_type(tmp_path):
    p = tmp_path / "x.dat"
    p.write_bytes(b"not a table")
    with pytest.raises(InputError) as exc:
        plot_slice(str(p))
    assert exc.value.parameter == "source"
    with pytest.raises(InputError) as exc:
        plot_slice(str(tmp_path / "missing.brdf4d"))
    assert exc.value.parameter == "source"
