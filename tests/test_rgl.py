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


def test_renderer_pdf_integrates_to_one(gold_file):
    """The sampling density of the file (luminance warp, then the normal warp) over the
    upper hemisphere, by quadrature in a frame around the mirror direction."""
    _, ds = gold_file
    for th in (0.3, 1.1):
        wo = np.array([math.sin(th), 0.0, math.cos(th)])
        r = np.array([-wo[0], 0.0, wo[2]])
        t1 = np.cross(r, [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(r, t1)
        k = 400
        u = (np.arange(k) + 0.5) / k
        a = np.square(u) * math.pi                      # polar angle about r, sqrt-warped
        b = u * 2.0 * math.pi
        aa, bb = np.meshgrid(a, b, indexing="ij")
        w = (np.cos(aa)[..., None] * r + np.sin(aa)[..., None]
             * (np.cos(bb)[..., None] * t1 + np.sin(bb)[..., None] * t2)).reshape(-1, 3)
        dw = (np.sin(aa) * 2.0 * np.pi * np.sqrt(aa / np.pi) / k * 2.0 * math.pi / k).ravel()
        up = w[:, 2] > 0
        total = np.sum(ds.pdf(w[up], np.broadcast_to(wo, w[up].shape)) * dw[up])
        assert abs(total - 1.0) < 0.01, (th, total)


def test_read_back_and_info(gold_file, tmp_path):
    path, ds = gold_file
    back = brdfgen.io.read(path)
    assert isinstance(back, rgl.RGLData)
    assert back.channels == ("R", "G", "B")
    assert [a.name for a in back.axes] == ["phi_i", "theta_i", "sample_y", "sample_x"]
    assert np.array_equal(back.data, ds.data)
    for k, v in ds.fields.items():
        assert np.array_equal(back.fields[k], v), k
    # io.write of a read file copies it field for field
    copy = tmp_path / "copy.bsdf"
    brdfgen.io.write(copy, back)
    assert copy.read_bytes() == path.read_bytes()
    from brdfgen.commands.info import describe
    text = describe(path)
    assert "format: rgl" in text and "sample_x" in text and "rough_gold" in text


def test_io_write_dispatch(tmp_path):
    p = tmp_path / "m.bsdf"
    brdfgen.io.write(p, ROUGH_GOLD, resolution=(4, 8))
    assert brdfgen.io.read(p).fields["rgb"].shape == (1, 4, 3, 8, 8)
    with pytest.raises(InputError, match="material"):
        brdfgen.io.write(tmp_path / "x.bsdf", brdfgen.io.Dataset(
            np.zeros((2, 1)), [brdfgen.io.Axis("x", [0.0, 1.0])], ["R"]))
    with pytest.raises(InputError, match="Dataset"):
        brdfgen.io.write(tmp_path / "x.brdf4d", ROUGH_GOLD)


@pytest.mark.parametrize("kwargs, param", [
    ({"resolution": (4, 2, 8, 8)}, "resolution"),
    ({"resolution": (1, 8)}, "resolution[0]"),
    ({"resolution": (4, 2.5)}, "resolution[1]"),
    ({"ndf": "fitted"}, "ndf"),
    ({"ndf": "model", "material": LACQUERED}, "ndf"),
    ({"reduction": 4, "material": ROTATED_GOLD}, "reduction"),
    ({"spectral": "yes"}, "spectral"),
    ({"spectral": True, "wavelength_step": 7}, "wavelength_step"),
])
def test_bad_input_names_the_parameter(tmp_path, kwargs, param):
    kwargs = dict(kwargs)
    material = kwargs.pop("material", ROUGH_GOLD)
    p = tmp_path / "bad.bsdf"
    with pytest.raises(InputError) as exc:
        rgl.write_material(p, material, **kwargs)
    assert exc.value.parameter == param
    assert not p.exists()


def test_layered_ndf_sources_are_normalised(tmp_path):
    from brdfgen.adaptive import ndf as ndf_mod
    from brdfgen.adaptive.warp import u_to_theta
    cos_t = np.cos(u_to_theta(np.linspace(0.0, 1.0, 128)))
    for d in (ndf_mod.lobe_ndf(LACQUERED, 128, 64), ndf_mod.retro_ndf(LACQUERED, 128, 64)):
        total = np.sum(d * cos_t[None, :] * ndf_mod.quadrature_weights(128, 64))
        assert abs(total - 1.0) < 1e-6
        assert np.all(d > 0)
    # the GGX projected area in closed form equals the quadrature of its D
    iface = ROTATED_GOLD.interfaces[0]
    d = ndf_mod.model_ndf(iface, 512, 512)
    w = ndf_mod.node_directions(9, 9).reshape(-1, 3)
    np.testing.assert_allclose(ndf_mod.projected_area(d, w),
                               ndf_mod.ggx_projected_area(iface, w), rtol=5e-3)


def test_power_iteration_recovers_a_single_interface_ndf():
    """Dupuy et al. 2015: for one GGX interface the retro-reflection power iteration
    returns (up to its G(ω, ω) = G1 assumption) the interface's own D."""
    from brdfgen.adaptive import ndf as ndf_mod
    iface = ROUGH_GOLD.interfaces[0]
    got = ndf_mod.retro_ndf(ROUGH_GOLD, 64, 2)
    want = ndf_mod.normalize_ndf(ndf_mod.model_ndf(iface, 64, 2))
    # near the normal (θ < 45°) masking is mild and the two agree closely
    theta = np.square(np.linspace(0.0, 1.0, 64)) * math.pi / 2
    near = theta < math.radians(45)
    np.testing.assert_allclose(got[:, near], want[:, near], rtol=0.05)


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
