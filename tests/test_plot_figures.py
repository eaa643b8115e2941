"""The paper's figure grids: the right materials in the right cells, the error image is
the stated relative difference of the returned radiances, and the files are written."""

import json

import numpy as np
import pytest

from brdfgen.errors import InputError
from brdfgen.plot import figure_materials, plot_figures, read_png
from brdfgen.plot.colormap import luminance

pytest.importorskip("brdfgen.montecarlo")


def test01_default_grids_are_the_papers():
    mats, rows, cols = figure_materials("coat_roughness")
    assert len(mats) == 5 and len(mats[0]) == 5
    coat = [(m[0].interfaces[0].alpha_x, m[0].interfaces[0].alpha_y) for m in mats]
    assert coat == [(0.01, 0.01), (0.05, 0.01), (0.1, 0.01), (0.2, 0.01), (0.5, 0.01)]
    base = [m.interfaces[1].alpha_x for m in mats[0]]
    assert base[0] == 0.01 and base[-1] == 0.5 and base == sorted(base)
    assert all(m.interfaces[0].type == "dielectric" and m.interfaces[1].is_conductor
               for row in mats for m in row)
    mats, rows, cols = figure_materials("rotation")
    rot = [m.interfaces[0].rotation_deg for m in (r[0] for r in mats)]
    assert rot[0] == 0.0 and rot[-1] == 180.0
    assert [m.interfaces[1].rotation_deg for m in mats[0]] == rot
    assert not mats[0][0].interfaces[0].is_isotropic and not mats[0][0].interfaces[1].is_isotropic


def test02_small_grid_written_and_consistent(tmp_path):
    res = plot_figures(tmp_path / "figs", ["coat_roughness", "rotation"], size=16, samples=8,
                       coat_alphas=[(0.05, 0.01), (0.3, 0.01)], base_alphas=[0.1, 0.4],
                       rotations=[0.0, 180.0], exr=True)
    fig = res["coat_roughness"]
    assert fig.analytic.shape == fig.reference.shape == (2, 2, 16, 16, 3)
    assert fig.row_labels == ["coat α = (0.05, 0.01)", "coat α = (0.3, 0.01)"]
    ya, yr = luminance(fig.analytic), luminance(fig.reference)
    inside = ~np.isnan(fig.error[0, 0])
    for r in range(2):
        for c in range(2):
            floor = 0.01 * yr[r, c][inside].max()
            want = (ya[r, c] - yr[r, c]) / np.maximum(yr[r, c], floor)
            np.testing.assert_allclose(fig.error[r, c][inside], want[inside], rtol=1e-12)
            d = (ya[r, c] - yr[r, c])[inside]
            assert fig.stats[r][c]["rel_rmse"] == pytest.approx(
                np.sqrt(np.sum(d ** 2) / np.sum(yr[r, c][inside] ** 2)))
            assert fig.stats[r][c]["noise"] > 0
    # the sample count is tiny, but the analytic model and the reference agree roughly
    assert 0.5 < ya[:, :, inside].mean() / yr[:, :, inside].mean() < 2.0
    img = read_png(fig.paths["png"])
    np.testing.assert_array_equal(img, fig.image)
    doc = json.loads(open(fig.paths["json"]).read())
    assert len(doc["cells"]) == 2 and doc["samples"] == 8
    assert (tmp_path / "figs" / "coat_roughness_analytic.exr").is_file()
    # a GGX frame turned by 180° is the same distribution: rows 0° and 180° match
    rot = res["rotation"]
    np.testing.assert_allclose(rot.analytic[0], rot.analytic[1], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rot.analytic[:, 0], rot.analytic[:, 1], rtol=1e-9, atol=1e-12)


def test03_bad_input(tmp_path):
    for kwargs, param in [(dict(figures=["nope"]), "figures"), (dict(size=4), "size"),
                          (dict(samples=1), "samples"),
                          (dict(coat_alphas=[(0.1, "x")]), "coat_alphas")]:
        with pytest.raises(InputError) as exc:
            plot_figures(tmp_path / "f", **kwargs)
        assert exc.value.parameter == param
    assert not (tmp_path / "f").exists()


def _overlaps(boxes):
    out = []
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            if a[0] < b[2] - 0.5 and b[0] < a[2] - 0.5 and a[1] < b[3] - 0.5 and b[1] < a[3] - 0.5:
                out.append((a, b))
    return out


@pytest.mark.parametrize("size", [16, 32, 48])
@pytest.mark.parametrize("name", ["coat_roughness", "rotation"])
def test04_no_text_overlaps_at_any_cell_size(name, size):
    """`plot figures --size 32` drew the block titles over each other: every label of the
    grid now has room, and every text stays inside the image."""
    from brdfgen.plot.figures import _compose
    mats, rows, cols = figure_materials(name)
    nr, nc = len(rows), len(cols)
    rng = np.random.default_rng(0)
    ana = rng.random((nr, nc, size, size, 3))
    ref = ana * 1.1
    err = rng.uniform(-0.3, 0.3, (nr, nc, size, size))
    inside = np.ones((size, size), bool)
    stats = [[{"rel_rmse": 0.123}] * nc for _ in range(nr)]
    image, fig = _compose(name, ana, ref, err, stats, rows, cols, inside, 256, 0.0, 0.5,
                          return_figure=True)
    boxes = fig.text_boxes()
    assert len(boxes) > 3 * nc + nr
    assert _overlaps(boxes) == []
    h, w = image.shape[:2]
    assert all(x0 >= 0 and y0 >= 0 and x1 <= w and y1 <= h for x0, y0, x1, y1 in boxes)
