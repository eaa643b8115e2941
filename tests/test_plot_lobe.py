"""3D lobes: the mesh's vertex radii are the evaluated f·cos θo (linear and log scale),
the pyvista grid carries them in VTK's point order, and the rendered figure has the
requested size and is not blank."""

import math

import numpy as np
import pytest

import brdfgen
from brdfgen.conventions import spherical_to_direction
from brdfgen.errors import InputError
from brdfgen.plot import lobe_mesh, plot_lobe, read_png
from brdfgen.plot.colormap import LUMINANCE_WEIGHTS
from brdfgen.plot.source import AnalyticSource

GOLD = brdfgen.Material.from_dict({"layers": [
    {"type": "conductor", "ior": "Au", "alpha": [0.35, 0.05], "rotation_deg": 30}]},
    name="brushed")
COATED = brdfgen.Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.02], "rotation_deg": 20},
    {"type": "conductor", "ior": "Cu", "alpha": [0.3, 0.1], "rotation_deg": 70}]},
    name="coated")


def _expected(material, theta_i, phi_i, nt, nphi, channel=LUMINANCE_WEIGHTS):
    """f·cos θo on the node grid, from the float64 NumPy twin (an independent path)."""
    wi = spherical_to_direction(math.radians(theta_i), math.radians(phi_i))
    th = np.linspace(0, math.pi / 2, nt)
    ph = np.linspace(0, 2 * math.pi, nphi)
    wo = spherical_to_direction(th[:, None], ph[None, :])
    wo[-1, :, 2] = 0.0
    wo /= np.linalg.norm(wo, axis=-1)[..., None]
    f = brdfgen.evaluate(material, wi, wo, backend="numpy")
    return (f @ channel) * wo[..., 2], wo


@pytest.mark.parametrize("material,theta_i,phi_i", [(GOLD, 40.0, 15.0), (COATED, 65.0, 200.0)])
def test01_linear_radii_are_f_cos(material, theta_i, phi_i):
    m = lobe_mesh(material, theta_i, phi_i, resolution=(31, 49))
    want, wo = _expected(material, theta_i, phi_i, 31, 49)
    assert m.value.shape == (31, 49) and m.f.shape == (31, 49, 3)
    np.testing.assert_allclose(m.directions, wo, atol=1e-12)
    np.testing.assert_allclose(m.value, want, rtol=1e-6, atol=1e-9 * want.max())
    assert m.norm == pytest.approx(want.max(), rel=1e-6)
    np.testing.assert_allclose(m.radius, want / want.max(), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(m.points, axis=-1), m.radius, atol=1e-12)
    assert m.radius.max() == pytest.approx(1.0)
    # the horizon row is zero (cos θo = 0) and the seam column repeats φo = 0
    assert np.all(m.radius[-1] == 0.0)
    np.testing.assert_array_equal(m.f[:, -1], m.f[:, 0])


def test02_log_radius_formula():
    decades = 2.5
    m = lobe_mesh(GOLD, 30.0, 0.0, resolution=(46, 91), scale="log", decades=decades)
    want, _ = _expected(GOLD, 30.0, 0.0, 46, 91)
    v = want / want.max()
    with np.errstate(divide="ignore"):
        r = np.where(v > 0, np.maximum(0.0, 1.0 + np.log10(v) / decades), 0.0)
    np.testing.assert_allclose(m.radius, r, atol=1e-6)
    # values more than `decades` below the peak sit at the origin, the rest above it
    assert np.all(m.radius[v < 10 ** -decades * 0.999] == 0.0)
    assert np.all(m.radius[v > 10 ** -decades * 1.001] > 0.0)


def test03_channel_and_norm():
    m = lobe_mesh(COATED, 45.0, 0.0, resolution=(21, 31), channel="R", norm=2.0)
    want, _ = _expected(COATED, 45.0, 0.0, 21, 31, channel=np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(m.radius, want / 2.0, rtol=1e-6, atol=1e-9)
    m2 = m.with_norm(4.0)
    np.testing.assert_allclose(m2.radius, m.radius / 2.0, rtol=1e-12)


def test04_pyvista_grid_in_fortran_order():
    m = lobe_mesh(GOLD, 50.0, 0.0, resolution=(13, 25))
    grid = m.to_pyvista()
    assert tuple(grid.dimensions[:2]) == (13, 25)
    np.testing.assert_allclose(grid["radius"], m.radius.ravel(order="F"))
    np.testing.assert_allclose(grid["value"], m.value.ravel(order="F"))
    pts = np.asarray(grid.points).reshape(25, 13, 3).transpose(1, 0, 2)
    np.testing.assert_allclose(pts, m.points, atol=1e-6)


def test05_render_side_by_side_grid(tmp_path):
    out = tmp_path / "lobes.png"
    res = plot_lobe([GOLD, COATED], [20.0, 60.0], 0.0, frames=True, scale="log",
                    resolution=(31, 61), panel_size=(200, 180), path=out, title="t")
    assert len(res.meshes) == 2 and len(res.meshes[0]) == 2
    # a column shares its normalisation, so the two sources compare
    for c in range(2):
        top = max(res.meshes[k][c].max_value for k in range(2))
        assert res.meshes[0][c].norm == res.meshes[1][c].norm == pytest.approx(top)
    png = read_png(out)
    assert png.shape == (2 * 180 + 26, 2 * 200 + 110, 3) == res.image.shape
    np.testing.assert_array_equal(png, res.image)
    panel = png[26:206, 0:200]
    assert len(np.unique(panel.reshape(-1, 3), axis=0)) > 100     # not blank
    assert (np.abs(panel.astype(int) - 255).sum(axis=-1) > 30).mean() > 0.05


def test06_overlay_with_reference(tmp_path):
    pytest.importorskip("brdfgen.montecarlo")
    ref = brdfgen.plot.load_source(COATED, reference=True, samples=16)
    res = plot_lobe([COATED, ref], 45.0, layout="overlay", resolution=(19, 37),
                    panel_size=(160, 160), path=tmp_path / "o.png")
    a, r = res.meshes[0][0], res.meshes[1][0]
    assert r.kind == "reference" and r.stderr is not None and a.stderr is None
    # the reference estimates the same lobe: close where it is bright, within its noise
    bright = a.value > 0.2 * a.value.max()
    rel = np.abs(r.value[bright] - a.value[bright]) / a.value[bright]
    assert np.median(rel) < 0.25
    assert read_png(tmp_path / "o.png").shape == (160, 160 + 110, 3)


@pytest.mark.parametrize("kwargs,param", [
    (dict(theta_i=90.0), "theta_i"),
    (dict(theta_i=-1.0), "theta_i"),
    (dict(theta_i=30.0, scale="cubic"), "scale"),
    (dict(theta_i=30.0, decades=0.0), "decades"),
    (dict(theta_i=30.0, resolution=(1, 10)), "resolution"),
    (dict(theta_i=30.0, channel="A"), "channel"),
])
def test07_bad_input_names_parameter(kwargs, param):
    with pytest.raises(InputError) as exc:
        lobe_mesh(AnalyticSource(GOLD), **kwargs)
    assert exc.value.parameter == param


def test08_plot_rejects_before_rendering(tmp_path):
    with pytest.raises(InputError) as exc:
        plot_lobe(GOLD, 30.0, path=tmp_path / "x.jpg")
    assert exc.value.parameter == "output"
    with pytest.raises(InputError) as exc:
        plot_lobe(GOLD, [10.0, 20.0], [0.0, 1.0, 2.0])
    assert exc.value.parameter == "phi_i"
    assert not list(tmp_path.iterdir())


#: A smooth clear coat over a rough base (the README's car_paint kind): a mirror-like spike
#: hundreds of times brighter than the base lobe.
SPIKE = brdfgen.Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": 0.02},
    {"type": "conductor", "ior": "Al", "alpha": [0.3, 0.15], "rotation_deg": 30}]},
    name="spike")
ROUGH = brdfgen.Material.from_dict({"layers": [
    {"type": "conductor", "ior": "Au", "alpha": 0.6}]}, name="rough")


def test09_dynamic_range_is_peak_over_hemisphere_mean():
    m = lobe_mesh(COATED, 40.0, 10.0, resolution=(61, 121))
    want, wo = _expected(COATED, 40.0, 10.0, 61, 121)
    # the mean over the hemisphere by an independent midpoint rule on a finer grid
    nt, nphi = 400, 400
    th = (np.arange(nt) + 0.5) / nt * math.pi / 2
    ph = (np.arange(nphi) + 0.5) / nphi * 2 * math.pi
    dirs = spherical_to_direction(th[:, None], ph[None, :])
    wi = spherical_to_direction(math.radians(40.0), math.radians(10.0))
    f = brdfgen.evaluate(COATED, wi, dirs.reshape(-1, 3)).reshape(nt, nphi, 3)
    v = (f @ LUMINANCE_WEIGHTS) * dirs[..., 2]
    mean = np.sum(v * np.sin(th)[:, None]) / np.sum(np.sin(th)[:, None] * np.ones(nphi))
    assert m.dynamic_range == pytest.approx(want.max() / mean, rel=0.03)


def test10_auto_scale_picks_log_for_a_spike_and_says_so(tmp_path):
    from brdfgen.plot.lobe import AUTO_LOG_RANGE
    spike = plot_lobe(SPIKE, 45.0, resolution=(46, 91), panel_size=(160, 160))
    rough = plot_lobe(ROUGH, 45.0, resolution=(46, 91), panel_size=(160, 160))
    assert spike.meshes[0][0].dynamic_range > AUTO_LOG_RANGE
    assert rough.meshes[0][0].dynamic_range < AUTO_LOG_RANGE
    assert spike.scale == "log" and spike.meshes[0][0].scale == "log"
    assert spike.scale_note.startswith("log scale (auto: peak/mean ")
    assert rough.scale == "linear" and rough.scale_note.startswith("linear scale (auto:")
    # with the log radius the base lobe has body: most of the hemisphere is off the origin
    assert (spike.meshes[0][0].radius > 0.1).mean() > 0.3
    assert (lobe_mesh(SPIKE, 45.0, resolution=(46, 91), scale="linear").radius > 0.1).mean() \
        < 0.05
    forced = plot_lobe(SPIKE, 45.0, scale="linear", resolution=(46, 91), panel_size=(160, 160))
    assert forced.scale == "linear" and forced.scale_note == "linear scale"
