"""Measure RGL .bsdf files made by brdfgen (the numbers docs/formats.md quotes).

    .venv/bin/python scripts/rgl_report.py            # agreement, pdf, sizes, recovery
    .venv/bin/python scripts/rgl_report.py --recovery  # only the RGB -> spectrum table

Agreement: Mitsuba 3's ``measured`` eval (scalar_rgb; brdfgen's replica of it without
Mitsuba) at 2000 direction pairs (half uniform, half near the mirror direction,
brdfgen.tables.spec.symmetry_test_pairs, seed 5) against brdfgen.evaluate, relative error
of the cos-weighted luminance; pdf: Mitsuba's bsdf.pdf integrated over the upper
hemisphere; recovery: spectrum -> RGB round trip through Mitsuba's spectral observer.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import brdfgen  # noqa: E402
from brdfgen import Material  # noqa: E402
from brdfgen.io import rgl  # noqa: E402
from brdfgen.tables.spec import symmetry_test_pairs  # noqa: E402

Y709 = np.array([0.2126, 0.7152, 0.0722])
SCENE = Path(__file__).resolve().parent.parent / "examples" / "scene.toml"


def materials():
    return {
        "rough_gold (isotropic conductor)": Material.from_toml(SCENE, "rough_gold"),
        "rotated gold (anisotropic conductor, 30 deg)": Material.from_dict({"layers": [
            {"type": "conductor", "ior": "Au", "alpha": [0.35, 0.08], "rotation_deg": 30}]},
            "rotated_gold"),
        "lacquered_brushed_gold (layered anisotropic)":
            Material.from_toml(SCENE, "lacquered_brushed_gold"),
        "car_paint (layered, rotated anisotropic coat and flakes)":
            Material.from_toml(SCENE, "car_paint"),
    }


def mitsuba_bsdf(path):
    try:
        import mitsuba as mi
    except ImportError:
        return None, None
    mi.set_variant("scalar_rgb")
    return mi, mi.load_dict({"type": "measured", "filename": str(path)})


def evaluate_file(mi, bsdf, ds, wi, wo):
    if mi is None:
        return ds.evaluate(wi, wo) * wi[:, 2:3] @ Y709
    si, ctx = mi.SurfaceInteraction3f(), mi.BSDFContext()
    out = []
    for a, b in zip(wi, wo):
        si.wi = mi.Vector3f(*b)
        v = bsdf.eval(ctx, si, mi.Vector3f(*a))
        out.append(v[0] * Y709[0] + v[1] * Y709[1] + v[2] * Y709[2])
    return np.array(out)


def pdf_integral(mi, bsdf, theta, phi, k=200):
    si, ctx = mi.SurfaceInteraction3f(), mi.BSDFContext()
    wo = np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi),
                   math.cos(theta)])
    si.wi = mi.Vector3f(*wo)
    r = np.array([-wo[0], -wo[1], wo[2]])
    t1 = np.cross(r, [0.0, 0.0, 1.0]) if abs(r[2]) < 0.999 else np.array([1.0, 0, 0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(r, t1)
    u = (np.arange(k) + 0.5) / k
    aa, bb = np.meshgrid(np.square(u) * math.pi, u * 2.0 * math.pi, indexing="ij")
    w = (np.cos(aa)[..., None] * r + np.sin(aa)[..., None]
         * (np.cos(bb)[..., None] * t1 + np.sin(bb)[..., None] * t2)).reshape(-1, 3)
    dw = (np.sin(aa) * 2.0 * np.pi * np.sqrt(aa / np.pi) / k * 2.0 * math.pi / k).ravel()
    return sum(bsdf.pdf(ctx, si, mi.Vector3f(*x)) * d for x, d in zip(w, dw) if x[2] > 0)


def agreement_report():
    with tempfile.TemporaryDirectory() as tmp:
        for label, m in materials().items():
            path = Path(tmp) / f"{m.name}.bsdf"
            ds = rgl.write_material(path, m)
            mi, bsdf = mitsuba_bsdf(path)
            wi, wo = symmetry_test_pairs(np.random.default_rng(5), 2000)
            want = brdfgen.evaluate(m, wi, wo) * wi[:, 2:3] @ Y709
            rel = np.abs(evaluate_file(mi, bsdf, ds, wi, wo) - want) / want
            res = ds.meta["parameterization"]["resolution"]
            print(f"{label}: {'Mitsuba' if mi else 'replica'} median {np.median(rel):.4f}, "
                  f"p95 {np.percentile(rel, 95):.4f}; file {path.stat().st_size / 2**20:.1f} "
                  f"MiB, theta_i {res['theta_i']} x phi_i {res['phi_i']} x grid "
                  f"{res['grid']}^2, ndf {ds.meta['parameterization']['ndf_method']}")
            if mi is not None:
                pdfs = [pdf_integral(mi, bsdf, t, p) for t, p in ((0.3, 0.5), (1.0, 2.0),
                                                                  (1.4, -1.0))]
                print("   pdf integral at theta_o 17, 57, 80 deg: "
                      + ", ".join(f"{x:.4f}" for x in pdfs))


def recovery_report():
    import colour
    from brdfgen.spectral_recovery import OBSERVER, recovery_wavelengths, \
        rgb_to_spectra, spectrum_to_rgb
    warnings.filterwarnings("ignore")
    cc = colour.CCS_COLOURCHECKERS["ColorChecker24 - After November 2014"]
    xy65 = colour.CCS_ILLUMINANTS[OBSERVER]["D65"]
    xyz = colour.chromatic_adaptation(colour.xyY_to_XYZ(np.array(list(cc.data.values()))),
                                      colour.xy_to_XYZ(cc.illuminant), colour.xy_to_XYZ(xy65))
    rgb = np.clip(colour.XYZ_to_RGB(xyz, "sRGB", illuminant=xy65,
                                    chromatic_adaptation_transform=None), 0.0, None)
    extra = [[0.944, 0.776, 0.373], [0.955, 0.638, 0.538], [0.5, 0.5, 0.5], [1, 0, 0],
             [0, 1, 0], [0, 0, 1], [1, 1, 1]]
    tests = np.concatenate([rgb, extra])

    def err(out, c):
        return np.max(np.abs(out - c)) / np.max(c)

    rows = {}
    for step in (5, 10, 20):
        out = spectrum_to_rgb(rgb_to_spectra(tests, step), recovery_wavelengths(step))
        rows[f"Mallett 2019, {step} nm"] = [err(o, c) for o, c in zip(out, tests)]
    rows["Smits 1999 (sRGB in)"] = [
        err(spectrum_to_rgb(np.asarray(sd.values), sd.wavelengths), c)
        for c, sd in ((c, colour.recovery.RGB_to_sd_Smits1999(c)) for c in tests)]
    cmfs = colour.MSDS_CMFS[OBSERVER].copy().align(colour.SpectralShape(360, 830, 5))
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(colour.SpectralShape(360, 830, 5))
    jakob = []
    for c in tests:
        xyz_c = colour.RGB_to_XYZ(c, "sRGB", illuminant=xy65,
                                  chromatic_adaptation_transform=None)
        scale = max(1.0, xyz_c[1] / 0.9)    # the model's reflectances stay below 1
        sd = colour.recovery.XYZ_to_sd_Jakob2019(xyz_c / scale, cmfs, d65)
        jakob.append(err(spectrum_to_rgb(np.asarray(sd.values) * scale, sd.wavelengths), c))
    rows["Jakob 2019 via XYZ"] = jakob
    print(f"round trip over {len(tests)} colours (24 ColorChecker, gold/copper F0, grey, "
          "primaries, white): max / median relative error")
    for name, e in rows.items():
        print(f"  {name:24s} {max(e):.2e} / {np.median(e):.2e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recovery", action="store_true", help="only the recovery table")
    args = ap.parse_args()
    if not args.recovery:
        agreement_report()
    recovery_report()


if __name__ == "__main__":
    main()
