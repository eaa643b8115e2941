"""RGL .bsdf files without a renderer: the tensor container, the float64 replica of the
renderer's warps, the fields made from a material (exact at the nodes, close between
them), read-back, io.write dispatch, bad input, and the spectral recovery.  The renderer
itself (Mitsuba 3) is exercised in tests/test_rgl_mitsuba.py."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

import brdfgen
from brdfgen import InputError, Material
from brdfgen.adaptive.warp import Marginal2D, ParamGrid
from brdfgen.io import rgl, tensor_file
from brdfgen.tables.spec import symmetry_test_pairs

Y709 = np.array([0.2126, 0.7152, 0.0722])

ROUGH_GOLD = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                             "alpha": 0.3}]}, "rough_gold")
ROTATED_GOLD = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                               "alpha": [0.35, 0.08], "rotation_deg": 30}]},
                                  "rotated_gold")
LACQUERED = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": 0.05},
    {"type": "medium", "thickness": 0.2, "sigma_a": [0.05, 0.15, 0.4]},
    {"type": "conductor", "ior": "Au", "alpha": [0.35, 0.08], "rotation_deg": 20}]},
    "lacquered_gold")


def _rel_lum(a, b):
    return np.abs(a @ Y709 - b @ Y709) / (b @ Y709)


# -- the container --------------------------------------------------------------------
def test_tensor_file_layout_and_round_trip(tmp_path):
    fields = {"description": np.frombuffer(b"hi", np.uint8).copy(),
              "a": np.arange(6, dtype=np.float32).reshape(2, 3),
              "b": np.array([1.5, -2.0]), "c": np.array([7], np.int32)}
    p = tmp_path / "t.bsdf"
    size = tensor_file.write_tensor_file(p, fields)
    raw = p.read_bytes()
    assert len(raw) == size
    assert raw[:12] == b"tensor_file\x00" and raw[12:14] == bytes([1, 0])
    assert struct.unpack_from("<I", raw, 14)[0] == 4
    # first field: name length, name, ndim, dtype code (uint8 = 1), offset, shape
    n, = struct.unpack_from("<H", raw, 18)
    assert raw[20:20 + n] == b"description"
    ndim, code, off = struct.unpack_from("<HBQ", raw, 20 + n)
    assert (ndim, code) == (1, 1) and off % 64 == 0
    head = tensor_file.read_tensor_header(raw)
    assert head["a"][0] == np.dtype("<f4") and head["a"][2] == (2, 3)
    assert {k: v[1] % 64 for k, v in head.items()} == dict.fromkeys(fields, 0)
    back = tensor_file.read_tensor_file(p)
    for k, v in fields.items():
        assert back[k].dtype == v.dtype and np.array_equal(back[k], v)


def test_tensor_file_rejects_bad_files(tmp_path):
    p = tmp_path / "bad.bsdf"
    p.write_bytes(b"not a tensor file at all")
    with pytest.raises(InputError, match="magic"):
        tensor_file.read_tensor_file(p)
    good = tmp_path / "good.bsdf"
    tensor_file.write_tensor_file(good, {"x": np.zeros(100, np.float32)})
    p.write_bytes(good.read_bytes()[:-64])
    with pytest.raises(InputError, match="truncated"):
        tensor_file.read_tensor_file(p)
    with pytest.raises(InputError, match="dtype"):
        tensor_file.write_tensor_file(tmp_path / "c.bsdf", {"x": np.zeros(2, np.complex64)})


# -- the warp replica -----------------------------------------------------------------
def _density(rng, n=9, m=7, slices=()):
    return rng.random(slices + (m, n)) + 0.05


def test_marginal_sample_inverts_and_pdf_is_the_normalised_interpolant(rng):
    data = _density(rng)
    warp = Marginal2D(data)
    s = rng.random((2000, 2))
    u, pdf = warp.sample(s)
    back, pdf2 = warp.invert(u)
    np.testing.assert_allclose(back, s, atol=1e-9)
    np.testing.assert_allclose(pdf, pdf2, rtol=1e-9)
    plain = Marginal2D(data, normalize=False, sampling=False)
    # the interpolant integrates to the mean of the bilinear patches
    h, w = data.shape
    total = 0.25 * (data[:-1, :-1] + data[:-1, 1:] + data[1:, :-1] + data[1:, 1:]).sum() \
        / ((h - 1) * (w - 1))
    np.testing.assert_allclose(pdf, plain.eval(u) / total, rtol=1e-9)


def test_marginal_sample_follows_the_density(rng):
    data = _density(rng)
    u, _ = Marginal2D(data).sample(rng.random((200000, 2)))
    # the share of samples in the left half in x equals the interpolant's integral there
    plain = Marginal2D(data, normalize=False, sampling=False)
    g = (np.arange(400) + 0.5) / 400
    x, y = np.meshgrid(g, g)
    v = plain.eval(np.stack([x.ravel(), y.ravel()], -1)).reshape(x.shape)
    want = v[:, :200].sum() / v.sum()
    assert abs(np.mean(u[:, 0] < 0.5) - want) < 4e-3


def test_marginal_blends_slices_linearly(rng):
    data = _density(rng, slices=(3,))
    params = ParamGrid([np.array([0.0, 1.0, 3.0])])
    warp = Marginal2D(data, params, normalize=False, sampling=False)
    pos = rng.random((50, 2))
    at = [Marginal2D(data[k], normalize=False, sampling=False).eval(pos) for k in range(3)]
    np.testing.assert_allclose(warp.eval(pos, [np.full(50, 1.0)]), at[1], rtol=1e-12)
    np.testing.assert_allclose(warp.eval(pos, [np.full(50, 2.0)]), 0.5 * (at[1] + at[2]),
                               rtol=1e-12)
    np.testing.assert_allclose(warp.eval(pos, [np.full(50, 9.0)]), at[2], rtol=1e-12)


# -- fields made from a material --------------------------------------------------------
@pytest.fixture(scope="module")
def gold_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("rgl") / "rough_gold.bsdf"
    return path, rgl.write_material(path, ROUGH_GOLD, resolution=(12, 32))


@pytest.fixture(scope="module")
def rotated_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("rgl") / "rotated_gold.bsdf"
    return path, rgl.write_material(path, ROTATED_GOLD, resolution=(10, 8, 32))


def test_isotropic_file_layout(gold_file):
    path, ds = gold_file
    f = ds.fields
    assert f["phi_i"].shape == (1,) and f["theta_i"].shape == (12,)
    assert f["rgb"].shape == (1, 12, 3, 32, 32) and f["rgb"].dtype == np.float32
    assert f["vndf"].shape == f["luminance"].shape == (1, 12, 32, 32)
    assert f["ndf"].shape[0] == 2 and f["jacobian"].tolist() == [1]
    assert f["theta_i"][0] == 0 and abs(f["theta_i"][-1] - math.radians(89)) < 1e-6
    assert np.all(np.diff(f["theta_i"]) > 0)
    assert ds.meta["rgl"]["isotropic"] and ds.meta["material"]["name"] == "rough_gold"
    assert np.all(np.isfinite(f["rgb"])) and np.all(f["luminance"] >= 0)


def test_anisotropic_file_folds_by_the_half_turn(rotated_file, tmp_path):
    _, ds = rotated_file
    phi = ds.fields["phi_i"].astype(np.float64)
    assert phi.size == 8
    np.testing.assert_allclose([phi[0], phi[-1]], [-math.pi, 0.0], atol=1e-6)
    assert ds.meta["rgl"]["reduction"] == 2 and ds.meta["rgl"]["isotropic"] is False
    full = rgl.write_material(tmp_path / "full.bsdf", ROTATED_GOLD, resolution=(4, 5, 8),
                              reduction=1)
    np.testing.assert_allclose(full.fields["phi_i"][[0, -1]], [-math.pi, math.pi], atol=1e-6)
    assert full.meta["rgl"]["reduction"] == 1


def test_layout_of_a_request_without_device_work():
    """What a request resolves to (brdfgen.adaptive.build.request_layout): the default
    resolution, one φ slice for an isotropic material, the default's φ spacing kept over
    the full turn of reduction 1, the layered stack's NDF source; the file size it
    predicts is the written file's to within its text fields."""
    from brdfgen.adaptive.build import DEFAULT_RESOLUTION, request_layout
    lay = request_layout(ROTATED_GOLD)
    r = lay.resolution
    assert (r.theta_i, r.phi_i, r.grid) == DEFAULT_RESOLUTION == (24, 24, 80)
    assert lay.reduction == 2 and lay.ndf_method == "model" and not lay.isotropic
    assert request_layout(ROTATED_GOLD, reduction=1).resolution.phi_i == 47
    assert request_layout(ROTATED_GOLD, resolution=(6, 5, 8), reduction=1).resolution.phi_i == 5
    iso = request_layout(ROUGH_GOLD, resolution=(6, 16))
    assert iso.isotropic and iso.resolution.phi_i == 1 and iso.resolution.ndf == (512, 2)
    assert request_layout(LACQUERED).ndf_method == "lobes"
    with pytest.raises(InputError) as exc:
        request_layout(LACQUERED, ndf="model")
    assert exc.value.parameter == "ndf"


def test_file_is_exact_at_its_sample_nodes(gold_file):
    """At the directions of the sample nodes the renderer's lookup returns f cos θ
    exactly (up to float32 storage)."""
    from brdfgen.adaptive.warp import u_to_phi, u_to_theta
    _, ds = gold_file
    f = ds.fields
    n = f["rgb"].shape[-1]
    g = np.linspace(0.0, 1.0, n)
    s = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    u, _ = Marginal2D(f["vndf"][0, 0]).sample(s)
    m = np.stack([np.sin(u_to_theta(u[:, 0])) * np.cos(u_to_phi(u[:, 1])),
                  np.sin(u_to_theta(u[:, 0])) * np.sin(u_to_phi(u[:, 1])),
                  np.cos(u_to_theta(u[:, 0]))], -1)
    for k in (3, 9):
        th = float(f["theta_i"][k])
        wc = np.array([math.sin(th), 0.0, math.cos(th)])
        ws = 2.0 * (m @ wc)[:, None] * m - wc
        ok = ws[:, 2] > 0.05
        ws = ws[ok] / np.linalg.norm(ws[ok], axis=1)[:, None]
        wcb = np.broadcast_to(wc, ws.shape)
        want = brdfgen.evaluate(ROUGH_GOLD, ws, wcb) * ws[:, 2:3]
        got = ds.lookup.eval(wcb, ws)
        np.testing.assert_allclose(got, want, rtol=2e-5, atol=1e-7 * want.max())


@pytest.mark.parametrize("which", ["gold_file", "rotated_file"])
def test_file_agrees_with_evaluate_between_nodes(which, request):
    """Coarse test files: the renderer's interpolation against the model at pairs half
    uniform, half near the mirror direction (full-resolution numbers: docs/formats.md)."""
    _, ds = request.getfixturevalue(which)
    material = ds.meta["material"]
    m = ROUGH_GOLD if material["name"] == "rough_gold" else ROTATED_GOLD
    wi, wo = symmetry_test_pairs(np.random.default_rng(3), 1500)
    rel = _rel_lum(ds.evaluate(wi, wo), brdfgen.evaluate(m, wi, wo))
    assert np.median(rel) < 0.01
    assert np.percentile(rel, 90) < 0.15


def hemisphere_quadrature(wo, k=300):
    """Directions (N, 3) above the horizon and their solid angles (N,): k × k nodes in a
    frame around the mirror direction of ``wo``, polar angle sqrt-warped."""
    r = np.array([-wo[0], -wo[1], wo[2]])
    t1 = np.cross(r, [0.0, 0.0, 1.0]) if abs(r[2]) < 0.999 else np.array([1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(r, t1)
    u = (np.arange(k) + 0.5) / k
    aa, bb = np.meshgrid(np.square(u) * math.pi, u * 2.0 * math.pi, indexing="ij")
    w = (np.cos(aa)[..., None] * r + np.sin(aa)[..., None]
         * (np.cos(bb)[..., None] * t1 + np.sin(bb)[..., None] * t2)).reshape(-1, 3)
    dw = (np.sin(aa) * 2.0 * np.pi * np.sqrt(aa / np.pi) / k * 2.0 * math.pi / k).ravel()
    up = w[:, 2] > 0
    return w[up], dw[up]


def _direction(theta, phi):
    return np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi),
                     math.cos(theta)])


@pytest.fixture(scope="module")
def rotated_sampling_file(tmp_path_factory):
    """The rotated conductor with as many φ slices as θ slices, small sample tables."""
    path = tmp_path_factory.mktemp("rgl") / "rotated_sampling.bsdf"
    return rgl.write_material(path, ROTATED_GOLD, resolution=(12, 16, 32))


def test_renderer_pdf_integrates_to_one(gold_file, rotated_sampling_file):
    """The sampling density of the file (luminance warp, then the normal warp) over the
    upper hemisphere is 1 ± 1 %, at grazing incidence too — there, before the horizon
    support (brdfgen/adaptive/build.py), the rotated conductor's φ-slice blending lost
    1.7-2.3 % beyond the horizon at 80° — and positive wherever the file's BRDF is (a
    renderer sampling the BSDF alone stays unbiased)."""
    _, iso = gold_file
    for ds, directions in ((iso, [(0.3, 0.0), (1.1, 0.0), (math.radians(80), 0.0)]),
                           (rotated_sampling_file,
                            [(0.4, 0.7), (math.radians(80), 2.0), (math.radians(80), -1.0)])):
        for th, ph in directions:
            wo = _direction(th, ph)
            w, dw = hemisphere_quadrature(wo)
            wob = np.broadcast_to(wo, w.shape)
            pdf = ds.pdf(w, wob)
            assert abs(np.sum(pdf * dw) - 1.0) < 0.01, (ds.meta["material"]["name"], th, ph)
            f = ds.evaluate(w, wob) @ Y709
            assert np.all(pdf[f > 0] > 0)


def test_horizon_support():
    """v ∈ [0, 1] is, per slice and normal, the least over the slice's neighbouring cells
    of the renderer's blend-weighted share of the cell's incident directions at which
    the normal reflects above the horizon (brute force below); 1 for the macro normal,
    strictly between 0 and 1 for normals whose reflection crosses the horizon nearby."""
    from brdfgen.adaptive.build import horizon_support, reflects_above
    theta_i = np.radians([0.0, 40.0, 70.0, 80.0, 85.0])
    phi_i = np.radians([-180.0, -150.0, -120.0, -90.0])
    rng = np.random.default_rng(4)
    m = rng.normal(size=(400, 3))
    m[:, 2] = np.abs(m[:, 2])
    m[-1] = [0.0, 0.0, 1.0]
    m /= np.linalg.norm(m, axis=1)[:, None]
    t = np.linspace(0.0, 1.0, 5)

    def brute(a, b, phis):
        shares = []
        for jt in (b - 1, b + 1):
            for jp in ((a - 1, a + 1) if phis.size > 1 else (a,)):
                if not (0 <= jt < theta_i.size and 0 <= jp < phis.size):
                    continue
                num, den = np.zeros(len(m)), 0.0
                for x in t:
                    for y in (t if phis.size > 1 else [0.0]):
                        th = theta_i[b] + (theta_i[jt] - theta_i[b]) * x
                        ph = phis[a] + (phis[jp] - phis[a]) * y
                        wgt = (1.0 - x) * (1.0 - y)
                        num += wgt * reflects_above(m, _direction(th, ph)[None, :])[0]
                        den += wgt
                shares.append(num / den)
        return np.min(shares, axis=0)

    v = horizon_support(m, theta_i, phi_i, False, substeps=4)
    assert v.shape == (4, 5, 400) and np.all((v >= 0) & (v <= 1))
    for a, b in ((1, 3), (0, 4), (3, 2)):
        np.testing.assert_allclose(v[a, b], brute(a, b, phi_i), rtol=1e-12)
    assert np.all(v[:, :, -1] == 1.0)
    assert np.any((v[1, 3] > 0.0) & (v[1, 3] < 1.0))
    iso = horizon_support(m, theta_i, np.zeros(1), True, substeps=4)
    assert iso.shape == (1, 5, 400)
    np.testing.assert_allclose(iso[0, 3], brute(0, 3, np.zeros(1)), rtol=1e-12)
    assert np.all(iso[0, :, -1] == 1.0)


# -- spectral form --------------------------------------------------------------------
def test_spectral_file_renders_its_rgb(tmp_path):
    from brdfgen.spectral_recovery import spectrum_to_rgb
    spec = rgl.write_material(tmp_path / "s.bsdf", ROUGH_GOLD, resolution=(4, 8),
                              spectral=True)
    col = rgl.write_material(tmp_path / "c.bsdf", ROUGH_GOLD, resolution=(4, 8))
    f = spec.fields
    assert "rgb" not in f and f["spectra"].shape == (1, 4, 81, 8, 8)
    assert f["wavelengths"][0] == 380 and f["wavelengths"][-1] == 780
    assert np.all(f["spectra"] >= 0)
    rgb = spectrum_to_rgb(np.moveaxis(f["spectra"], 2, -1), f["wavelengths"])
    want = np.moveaxis(col.fields["rgb"], 2, -1)
    assert np.max(np.abs(rgb - want)) < 2e-3 * want.max()
    assert spec.channels[0] == "380nm" and brdfgen.io.read(tmp_path / "s.bsdf").meta[
        "colour"]["form"] == "spectral"


def test_mallett_recovery_round_trip_beats_smits():
    """The recovery choice of brdfgen/spectral_recovery.py, measured on a few colours."""
    import colour
    from brdfgen.spectral_recovery import recovery_wavelengths, rgb_to_spectra, \
        spectrum_to_rgb
    colours = np.array([[0.944, 0.776, 0.373], [0.955, 0.638, 0.538], [0.2, 0.5, 0.1],
                        [0.5, 0.5, 0.5], [0.05, 0.1, 0.6]])
    back = spectrum_to_rgb(rgb_to_spectra(colours), recovery_wavelengths())
    mallett = np.max(np.abs(back - colours), axis=1) / colours.max(axis=1)
    smits = []
    for c in colours:
        sd = colour.recovery.RGB_to_sd_Smits1999(c)
        out = spectrum_to_rgb(np.asarray(sd.values), sd.wavelengths)
        smits.append(np.max(np.abs(out - c)) / c.max())
    assert mallett.max() < 2e-3
    assert mallett.max() < 0.1 * max(smits)
