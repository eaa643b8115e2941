"""Previews: white-furnace-like setups with analytic expectations.

- a Lambertian table (f = 1/π) under the directional light: L = E cos θi / π per pixel,
  exactly; in a constant environment L_env: L = L_env on every pixel, so the image mean
  is L_env;
- a rough dielectric in a constant environment: L = L_env · albedo(cos θo), the albedo
  computed here by a hemisphere quadrature of brdfgen.evaluate;
- outputs: PNG of the requested size, the linear EXR read back equal to the radiance."""

import math

import numpy as np
import pytest

import brdfgen
import brdfgen.io
from brdfgen.errors import InputError
from brdfgen.io import Axis, Dataset
from brdfgen.plot import preview, read_png, render_preview
from brdfgen.plot.preview import load_environment, plane_geometry, sphere_geometry
from conftest import hemisphere_quadrature


def _lambert_table():
    axes = [Axis.regular("theta_h", 0.0, math.pi / 2, 6, warp="sqrt"),
            Axis.regular("theta_d", 0.0, math.pi / 2, 6),
            Axis.regular("phi_d", 0.0, math.pi, 6, periodic=True)]
    return Dataset(np.full((6, 6, 6, 3), 1.0 / math.pi), axes, ("R", "G", "B"),
                   {"table": {"folds": ["isotropy", "reciprocity"]}})


def _pixel_normals(size):
    c = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(c, -c)
    inside = x * x + y * y < 1
    z = np.sqrt(np.clip(1 - x * x - y * y, 0, None))
    return np.stack([x, y, z], -1), inside


@pytest.mark.parametrize("light", [(0.0, 0.0, 1.0), (-1.0, 1.0, 2.0), (1.0, -0.5, 0.3)])
def test01_lambert_table_directional(tmp_path, light):
    p = tmp_path / "lambert.brdf4d"
    brdfgen.io.write(p, _lambert_table())
    res = render_preview(str(p), size=40, light=light, intensity=2.0)
    n, inside = _pixel_normals(40)
    lv = np.asarray(light) / np.linalg.norm(light)
    want = np.where(inside, np.maximum(n @ lv, 0.0) * 2.0 / math.pi, 0.0)
    for ch in range(3):
        np.testing.assert_allclose(res.radiance[..., ch], want, atol=1e-12)
    np.testing.assert_array_equal(res.alpha > 0, inside)
    if light == (0.0, 0.0, 1.0):   # mean of n_z over the disc: 2/3 (pixelised)
        assert res.radiance[inside, 0].mean() * math.pi / 2 == pytest.approx(2 / 3, abs=5e-3)


def test02_lambert_table_constant_environment():
    res = render_preview(_lambert_table(), size=40, light=None, environment=0.5,
                         env_samples=48)
    inside = res.alpha > 0
    # a Lambertian surface reflects a uniform environment unchanged: L = 0.5 everywhere
    assert res.radiance[inside].mean() == pytest.approx(0.5, rel=5e-3)
    assert np.abs(res.radiance[inside] - 0.5).max() < 0.1
    assert res.settings["env_strategies"] == ["cosine", "ggx:0.02", "ggx:0.1", "ggx:0.3"]


def test03_lambert_table_environment_map():
    # sky of radiance 3 above the horizon (y > 0), ground of 1 below: a Lambertian normal
    # n sees the sky with cosine-weighted fraction (1 + n_y)/2, so L = 1 + 2 (1 + n_y)/2
    env = np.ones((32, 64, 3))
    env[:16] = 3.0
    res = render_preview(_lambert_table(), size=32, light=None, environment=env,
                         env_samples=160)
    n, inside = _pixel_normals(32)
    want = 1.0 + (1.0 + n[..., 1])
    err = (res.radiance[..., 0] - want)[inside]
    assert abs(err.mean()) < 0.01            # unbiased
    assert np.sqrt(np.mean(err ** 2)) < 0.06  # and 160 samples a pixel are enough
    assert res.settings["env_strategies"][-1] == "env"


def _albedo(material, mu):
    dirs, w = hemisphere_quadrature(0.25, n_u=120, n_phi=120)
    out = []
    for m in mu:
        wo = np.array([math.sqrt(1 - m * m), 0.0, m])
        f = brdfgen.evaluate(material, dirs.reshape(-1, 3), wo, backend="numpy")
        out.append(np.sum(f[:, 0] * dirs.reshape(-1, 3)[:, 2] * w.ravel()))
    return np.array(out)


def test04_rough_dielectric_furnace():
    m = brdfgen.Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5,
                                                "alpha": 0.25}]})
    res = render_preview(m, size=40, light=None, environment=2.0, env_samples=64)
    n, inside = _pixel_normals(40)
    mu_nodes = np.linspace(0.02, 1.0, 25)
    alb = _albedo(m, mu_nodes)
    want = 2.0 * np.interp(n[..., 2][inside], mu_nodes, alb)
    got = res.radiance[..., 0][inside]
    assert got.mean() == pytest.approx(want.mean(), rel=0.02)
    # grazing pixels reflect more (Fresnel), the centre about F0 ≈ 4 % (× L = 2)
    centre = got[np.argmax(n[..., 2][inside])]
    assert 0.06 < centre < 0.11 and got.max() > 3 * centre


def test05_single_interface_reference_equals_analytic():
    pytest.importorskip("brdfgen.montecarlo")
    m = brdfgen.Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                                "alpha": [0.3, 0.1]}]})
    a = render_preview(m, size=24)
    r = render_preview(brdfgen.plot.load_source(m, reference=True, samples=8), size=24)
    # one interface: the reference is the exact top reflection, no walk
    np.testing.assert_allclose(r.radiance, a.radiance, rtol=1e-6, atol=1e-9)
    assert r.stderr is not None and np.all(r.stderr == 0)


def test06_outputs_png_and_exr(tmp_path):
    m = brdfgen.Material.from_dict({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": [0.05, 0.02], "rotation_deg": 30},
        {"type": "conductor", "ior": "Cu", "alpha": [0.3, 0.1]}]})
    env = np.ones((16, 32, 3)) * np.linspace(0.2, 2.0, 32)[None, :, None]
    res = preview(m, tmp_path / "p.png", exr_path=tmp_path / "p.exr", size=32, plane=True,
                  environment=env, env_samples=16)
    png = read_png(tmp_path / "p.png")
    assert png.shape == (32, 64, 3)
    np.testing.assert_array_equal(png, res.image)
    assert len(np.unique(png.reshape(-1, 3), axis=0)) > 100
    assert res.panels == {"sphere": (0, 32), "plane": (32, 64)}
    assert res.settings["env_strategies"] == ["cosine", "lobes", "env"]
    import OpenEXR
    with OpenEXR.File(str(tmp_path / "p.exr"), separate_channels=True) as f:
        ch = {k: v.pixels.copy() for k, v in f.channels().items()}
    np.testing.assert_allclose(np.stack([ch["R"], ch["G"], ch["B"]], -1),
                               res.radiance.astype(np.float32))
    np.testing.assert_array_equal(ch["A"], res.alpha.astype(np.float32))
    only = preview(m, tmp_path / "q.exr", size=16)
    assert only.path.endswith("q.exr") and (tmp_path / "q.exr").is_file()


def test07_geometry_frames():
    g = sphere_geometry(33, "longitude")
    m = g["inside"]
    n, t, b = g["normal"][m], g["tangent"][m], g["bitangent"][m]
    np.testing.assert_allclose(np.linalg.norm(t, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(t * n, -1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(n, t), b, atol=1e-12)
    assert np.all(np.abs(t[:, 1]) < 1e-12)     # around the vertical pole axis
    lat = sphere_geometry(33, "latitude")
    assert np.all(np.sum(lat["tangent"][m] * t, -1) < 1e-9)   # the other direction
    pg = plane_geometry(48, 60.0)
    assert 0.2 < pg["inside"].mean() < 0.9
    wo = pg["wo"][pg["inside"]]
    assert np.all(wo @ np.array([0.0, math.sin(math.pi / 3), 0.5]) > 0)


@pytest.mark.parametrize("kwargs,param", [
    (dict(size=8), "size"),
    (dict(light=(0, 0, 0)), "light"),
    (dict(environment="sky.hdr"), "environment"),
    (dict(environment=-1.0), "environment"),
    (dict(tangent="radial"), "tangent"),
    (dict(tilt=89.0), "tilt"),
])
def test08_bad_input(kwargs, param):
    with pytest.raises(InputError) as exc:
        render_preview(_lambert_table(), **kwargs)
    assert exc.value.parameter == param


def test09_bad_output_touches_nothing(tmp_path):
    with pytest.raises(InputError) as exc:
        preview(_lambert_table(), tmp_path / "p.tiff", size=16)
    assert exc.value.parameter == "output"
    with pytest.raises(InputError):
        load_environment(tmp_path / "missing.exr")
    assert not list(tmp_path.iterdir())


def test10_exr_metadata_is_plain_json(tmp_path):
    """The settings in a preview EXR are plain JSON values (no NumPy reprs such as
    "constant [np.float64(0.5), ...]")."""
    import json

    import OpenEXR
    from brdfgen.plot.preview import plain_json
    res = preview(_lambert_table(), tmp_path / "c.exr", size=16, environment=0.5,
                  env_samples=4, progress=False)
    with OpenEXR.File(str(tmp_path / "c.exr"), separate_channels=True) as f:
        raw = f.header()["brdfgen"]
    assert "np." not in raw and "float64" not in raw
    doc = json.loads(raw)["preview"]
    assert doc["environment"] == {"constant": [0.5, 0.5, 0.5]}
    assert doc == json.loads(json.dumps(res.settings))
    env = np.ones((8, 16, 3))
    res = render_preview(_lambert_table(), size=16, environment=env, env_samples=4,
                         progress=False)
    assert res.settings["environment"] == {"map": "array", "height": 8, "width": 16}
    assert plain_json({"a": np.float32(1.5), "b": (np.int64(2), np.arange(2))}) == \
        {"a": 1.5, "b": [2, [0, 1]]}
    with pytest.raises(TypeError):
        plain_json({"x": object()})


def test11_environment_sets_are_stratified_and_seeded():
    """Each pixel's set is a rotated Hammersley set: in every pixel one point per 1/n
    stripe of u1 (stratified), different rotations per pixel and seed, the same for the
    same seed."""
    from brdfgen.plot.preview import hammersley_sets
    n = 16
    draw = hammersley_sets(50, n, seed=3, stream=1)
    u1 = np.stack([draw(k)[0] for k in range(n)], -1)          # (pixels, n)
    u2 = np.stack([draw(k)[1] for k in range(n)], -1)
    assert np.all((u1 >= 0) & (u1 < 1) & (u2 >= 0) & (u2 < 1))
    for row in (u1, u2):
        stripes = np.sort(np.floor(row * n), axis=-1)
        np.testing.assert_array_equal(stripes, np.broadcast_to(np.arange(n), row.shape))
    again = hammersley_sets(50, n, seed=3, stream=1)
    np.testing.assert_array_equal(again(5)[0], draw(5)[0])
    other = hammersley_sets(50, n, seed=4, stream=1)
    assert not np.allclose(other(5)[0], draw(5)[0])
    assert len(np.unique(np.round(u1[:, 0], 12))) == 50          # per-pixel rotations
