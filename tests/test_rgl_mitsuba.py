"""RGL .bsdf files loaded by the real client: Mitsuba 3's ``measured`` plugin (RGB form in
``scalar_rgb``, spectral form in ``scalar_spectral``).  Skipped without Mitsuba (the
``test`` extra installs it).  Default-suite files are small; the full-resolution
agreement the docs quote is the ``slow`` test at the end."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import brdfgen
from brdfgen import Material
from brdfgen.io import rgl
from brdfgen.tables.spec import symmetry_test_pairs

mi = pytest.importorskip("mitsuba")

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
MATERIALS = {"rough_gold": ROUGH_GOLD, "rotated_gold": ROTATED_GOLD, "lacquered": LACQUERED}
#: The full-resolution check adds the example scene's car paint (a rotated anisotropic
#: coat over rotated flakes: the hardest of the examples for the file's interpolation).
SLOW_MATERIALS = {**MATERIALS, "car_paint": Material.from_toml(
    Path(__file__).resolve().parent.parent / "examples" / "scene.toml", "car_paint")}


def _variant(name):
    if name not in mi.variants():
        pytest.skip(f"this Mitsuba build has no {name} variant")
    mi.set_variant(name)


def _load(path):
    return mi.load_dict({"type": "measured", "filename": str(path)})


def mitsuba_eval(bsdf, wi, wo, channels=3):
    """Mitsuba's BSDF::eval(si.wi = wo, wo = wi) per pair: f(wi, wo) cos θi in brdfgen's
    convention (wi toward the light, wo toward the viewer, which the renderer calls
    si.wi)."""
    si = mi.SurfaceInteraction3f()
    ctx = mi.BSDFContext()
    out = np.empty((wi.shape[0], channels))
    for k, (a, b) in enumerate(zip(wi, wo)):
        si.wi = mi.Vector3f(*b)
        v = bsdf.eval(ctx, si, mi.Vector3f(*a))
        out[k] = [v[c] for c in range(channels)]
    return out


def agreement(bsdf, material, n, seed=5):
    wi, wo = symmetry_test_pairs(np.random.default_rng(seed), n)
    got = mitsuba_eval(bsdf, wi, wo) @ Y709
    want = (brdfgen.evaluate(material, wi, wo) * wi[:, 2:3]) @ Y709
    return np.abs(got - want) / want, wi, wo, got


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("mitsuba")
    res = {"rough_gold": (12, 32), "rotated_gold": (12, 8, 32), "lacquered": (12, 8, 32)}
    return {k: (d / f"{k}.bsdf", rgl.write_material(d / f"{k}.bsdf", MATERIALS[k],
                                                      resolution=res[k]))
            for k in MATERIALS}


@pytest.mark.parametrize("name", list(MATERIALS))
def test_mitsuba_reads_the_file_as_brdfgen_does(files, name):
    """Mitsuba's eval equals brdfgen's float64 replica of it (so the replica's numbers,
    tested without Mitsuba, are Mitsuba's), and follows the model."""
    _variant("scalar_rgb")
    path, ds = files[name]
    bsdf = _load(path)
    rel, wi, wo, got = agreement(bsdf, MATERIALS[name], 400)
    replica = ds.evaluate(wi, wo) * wi[:, 2:3] @ Y709
    np.testing.assert_allclose(got, replica, rtol=2e-4, atol=1e-6 * replica.max())
    assert np.median(rel) < 0.02
    assert np.percentile(rel, 90) < 0.2


def mitsuba_pdf_integral(bsdf, theta, phi, k=160):
    """∫ bsdf.pdf dω over the upper hemisphere for si.wi at (θ, φ): k × k quadrature
    around the mirror direction (polar angle sqrt-warped)."""
    ctx = mi.BSDFContext()
    si = mi.SurfaceInteraction3f()
    wo = np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi),
                   math.cos(theta)])
    si.wi = mi.Vector3f(*wo)
    r = np.array([-wo[0], -wo[1], wo[2]])
    t1 = np.cross(r, [0.0, 0.0, 1.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(r, t1)
    u = (np.arange(k) + 0.5) / k
    aa, bb = np.meshgrid(np.square(u) * math.pi, u * 2.0 * math.pi, indexing="ij")
    w = (np.cos(aa)[..., None] * r + np.sin(aa)[..., None]
         * (np.cos(bb)[..., None] * t1 + np.sin(bb)[..., None] * t2)).reshape(-1, 3)
    dw = (np.sin(aa) * 2.0 * np.pi * np.sqrt(aa / np.pi) / k * 2.0 * math.pi / k).ravel()
    return sum(bsdf.pdf(ctx, si, mi.Vector3f(*x)) * d for x, d in zip(w, dw) if x[2] > 0)


def test_mitsuba_sampling_pdf_integrates_to_one(tmp_path):
    """∫ pdf dω over the upper hemisphere is 1 ± 1 %, at 80° too (before the horizon
    support of brdfgen/adaptive/build.py: 0.978 at this file's worst azimuth), and
    bsdf.sample's pdf equals bsdf.pdf of the sampled direction."""
    _variant("scalar_rgb")
    path = tmp_path / "rotated_sampling.bsdf"
    rgl.write_material(path, ROTATED_GOLD, resolution=(12, 16, 32))
    bsdf = _load(path)
    ctx = mi.BSDFContext()
    si = mi.SurfaceInteraction3f()
    for th, ph in ((0.4, 0.7), (1.0, -2.0), (math.radians(80), 2.0)):
        total = mitsuba_pdf_integral(bsdf, th, ph)
        assert abs(total - 1.0) < 0.01, (th, ph, total)
        si.wi = mi.Vector3f(math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph),
                            math.cos(th))
        rng = np.random.default_rng(1)
        for s1, s2 in rng.random((50, 2)):
            bs, _ = bsdf.sample(ctx, si, 0.5, mi.Point2f(s1, s2))
            if bs.wo[2] > 0:
                assert abs(bs.pdf - bsdf.pdf(ctx, si, bs.wo)) <= 1e-3 * bs.pdf


def test_mitsuba_spectral_form(tmp_path):
    """The spectral file in scalar_spectral: Mitsuba's spectra at the stored wavelengths,
    seen through its spectral variant's observer, give the RGB file's values."""
    from brdfgen.spectral_recovery import spectrum_to_rgb
    spec_path = tmp_path / "s.bsdf"
    spec = rgl.write_material(spec_path, ROTATED_GOLD, resolution=(6, 4, 16), spectral=True)
    rgb_file = rgl.write_material(tmp_path / "c.bsdf", ROTATED_GOLD, resolution=(6, 4, 16))
    _variant("scalar_rgb")
    with pytest.raises(RuntimeError, match="spectral"):
        _load(spec_path)
    _variant("scalar_spectral")
    bsdf = _load(spec_path)
    with pytest.raises(RuntimeError, match="RGB"):
        _load(tmp_path / "c.bsdf")
    wl = spec.fields["wavelengths"].astype(np.float64)
    wi, wo = symmetry_test_pairs(np.random.default_rng(2), 40)
    ctx = mi.BSDFContext()
    si = mi.SurfaceInteraction3f()
    spectra = np.zeros((wi.shape[0], wl.size))
    for k, (a, b) in enumerate(zip(wi, wo)):
        si.wi = mi.Vector3f(*b)
        for j in range(0, wl.size, 4):
            lam = list(wl[j:j + 4]) + [wl[-1]] * (4 - len(wl[j:j + 4]))
            si.wavelengths = mi.Spectrum(lam)
            v = bsdf.eval(ctx, si, mi.Vector3f(*a))
            spectra[k, j:j + 4] = [v[c] for c in range(4)][:len(wl[j:j + 4])]
    got = spectrum_to_rgb(spectra, wl) @ Y709
    want = rgb_file.evaluate(wi, wo) * wi[:, 2:3] @ Y709
    np.testing.assert_allclose(got, want, rtol=3e-3, atol=1e-6 * want.max())


def render_sphere(path, size, spp, radiance=1.0, seed=0):
    """brdfgen preview's scene in Mitsuba (brdfgen/plot/preview.py): unit sphere at the
    origin, orthographic camera looking down −z with +y up covering [−1, 1]², tangent
    along the longitude about the vertical axis (the sphere's pole turned to +y, so
    Mitsuba's ∂p/∂u = ŷ × p), constant environment; direct lighting only (a convex
    object under a constant sky)."""
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},
        "sensor": {"type": "orthographic",
                   "to_world": T().look_at(origin=[0, 0, 3], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": size, "height": size,
                            "rfilter": {"type": "box"}, "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "emitter": {"type": "constant", "radiance": {"type": "rgb", "value": [radiance] * 3}},
        "sphere": {"type": "sphere", "to_world": T().rotate([1, 0, 0], -90),
                   "bsdf": {"type": "measured", "filename": str(path)}},
    })
    return np.array(mi.render(scene, seed=seed), np.float64)


def test_mitsuba_sphere_matches_brdfgen_preview(files):
    """The rotated brushed gold sphere under a constant sky: Mitsuba's render against
    brdfgen preview of the material, in 4 × 4-pixel blocks, within the preview's own
    noise (two seeds) plus Mitsuba's."""
    from brdfgen.plot.preview import render_preview
    _variant("scalar_rgb")
    path, _ = files["rotated_gold"]
    size = 16
    got = render_sphere(path, size, 256) @ Y709
    runs = [render_preview(ROTATED_GOLD, size=size, light=None, environment=1.0,
                           env_samples=32, seed=s).radiance @ Y709 for s in (0, 1)]
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(c, -c)
    inner = (x * x + y * y < 0.8).reshape(4, 4, 4, 4).transpose(0, 2, 1, 3).reshape(16, 16)
    full = inner.all(axis=1)

    def blocks(img):
        return img.reshape(4, 4, 4, 4).transpose(0, 2, 1, 3).reshape(16, 16).mean(axis=1)

    b_mi, b0, b1 = blocks(got)[full], blocks(runs[0])[full], blocks(runs[1])[full]
    noise = np.sqrt(np.mean(((b0 - b1) / b0) ** 2))         # two preview seeds
    mi_noise = np.sqrt(np.mean(((blocks(render_sphere(path, size, 256, seed=7) @ Y709)[full]
                                 - b_mi) / b_mi) ** 2))
    diff = np.sqrt(np.mean(((b_mi - 0.5 * (b0 + b1)) / b0) ** 2))
    assert diff < 2.0 * math.hypot(noise / math.sqrt(2), mi_noise / math.sqrt(2)) + 0.01
    mean_rel = abs(got[x * x + y * y < 0.8].mean() / runs[0][x * x + y * y < 0.8].mean() - 1)
    assert mean_rel < 0.02


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SLOW_MATERIALS))
def test_mitsuba_agreement_at_default_resolution(tmp_path, name):
    """The numbers docs/formats.md quotes: Mitsuba's eval at 2000 direction pairs (half
    uniform, half near the mirror direction) against brdfgen.evaluate, cos-weighted
    luminance: ≤ 2 % median, ≤ 10 % at the 95th percentile; ∫ pdf dω = 1 ± 1 % at 80°
    and 85°."""
    _variant("scalar_rgb")
    path = tmp_path / f"{name}.bsdf"
    rgl.write_material(path, SLOW_MATERIALS[name])
    bsdf = _load(path)
    rel, *_ = agreement(bsdf, SLOW_MATERIALS[name], 2000)
    print(f"{name}: median {np.median(rel):.4f}, p95 {np.percentile(rel, 95):.4f}")
    assert np.median(rel) <= 0.02
    assert np.percentile(rel, 95) <= 0.10
    for th in (80, 85):
        for ph in (2.0, -1.0):
            total = mitsuba_pdf_integral(bsdf, math.radians(th), ph)
            assert abs(total - 1.0) < 0.01, (th, ph, total)


def test_readme_renders_a_scene_baked_file(tmp_path, monkeypatch):
    """README's five lines, as written, render the .bsdf a scene bake wrote
    (examples/out/brushed_gold.bsdf; here the example's brushed gold at a small
    resolution, in a scene of its own)."""
    import re

    from brdfgen.cli import main
    root = Path(__file__).resolve().parent.parent
    blocks = re.findall(r"```python\n(.*?)```", (root / "README.md").read_text(), re.S)
    snippet = next(b for b in blocks if "mi.set_variant" in b and "measured" in b)
    assert len(snippet.strip().splitlines()) == 5
    text = (root / "examples" / "scene.toml").read_text()
    material = re.search(r"\[materials\.brushed_gold\].*?\n\]\n", text, re.S).group(0)
    rgl_entry = next(e for e in text.split("[[outputs]]") if 'format = "rgl"' in e)
    assert 'path = "out/brushed_gold.bsdf"' in rgl_entry
    scene = tmp_path / "examples" / "scene.toml"
    scene.parent.mkdir()
    scene.write_text(material + '\n[[outputs]]\nmaterial = "brushed_gold"\nkind = "table"\n'
                     'format = "rgl"\nresolution = [8, 8, 24]\n'
                     'path = "out/brushed_gold.bsdf"\n')
    assert main(["bake", str(scene), "--no-progress"]) == 0
    monkeypatch.chdir(tmp_path)
    exec(compile(snippet, "README.md", "exec"), {})
    img = mi.Bitmap(str(tmp_path / "gold.png"))
    pixels = np.array(img, np.float64)
    assert pixels.shape[:2] == (128, 128) and pixels.max() > 0
