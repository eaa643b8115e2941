"""Measure RGL .bsdf files made by brdfgen (the numbers docs/formats.md quotes).

    .venv/bin/python scripts/rgl_report.py            # agreement, pdf, sizes, recovery
    .venv/bin/python scripts/rgl_report.py --recovery  # only the RGB -> spectrum table
    .venv/bin/python scripts/rgl_report.py --resolution 24,16,64 --horizon-power 0
        # the files as brdfgen wrote them before the horizon support (no recovery table)
    .venv/bin/python scripts/rgl_report.py --material "rotated gold" --resolution 24,24,80 \
        --horizon-power 0       # one material, another resolution, no horizon taper

Agreement: Mitsuba 3's ``measured`` eval (scalar_rgb; brdfgen's replica of it without
Mitsuba) at 2000 direction pairs (half uniform, half near the mirror direction,
brdfgen.tables.spec.symmetry_test_pairs, seed 5) against brdfgen.evaluate, relative error
of the cos-weighted luminance.  Sampling: Mitsuba's bsdf.pdf integrated over the upper
hemisphere at θo 17°, 57°, 80°, 85° (φo = 2.0 rad, which Mitsuba folds to -1.14 rad,
across the rotated conductor's narrow roughness); the replica's least integral over 48
azimuths at each θo; and the replica's relative variance of a one-sample estimate of
∫ f cos dω with the file's own sampling, the largest over those azimuths.  Recovery:
spectrum -> RGB round trip through Mitsuba's spectral observer.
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


def _direction(theta, phi):
    return np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi),
                     math.cos(theta)])


def hemisphere_quadrature(wo, k):
    """Directions above the horizon and their solid angles: k × k nodes around the
    mirror direction of wo, polar angle sqrt-warped."""
    r = np.array([-wo[0], -wo[1], wo[2]])
    t1 = np.cross(r, [0.0, 0.0, 1.0]) if abs(r[2]) < 0.999 else np.array([1.0, 0, 0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(r, t1)
    u = (np.arange(k) + 0.5) / k
    aa, bb = np.meshgrid(np.square(u) * math.pi, u * 2.0 * math.pi, indexing="ij")
    w = (np.cos(aa)[..., None] * r + np.sin(aa)[..., None]
         * (np.cos(bb)[..., None] * t1 + np.sin(bb)[..., None] * t2)).reshape(-1, 3)
    dw = (np.sin(aa) * 2.0 * np.pi * np.sqrt(aa / np.pi) / k * 2.0 * math.pi / k).ravel()
    up = w[:, 2] > 0
    return w[up], dw[up]


def pdf_integral(mi, bsdf, theta, phi, k=200):
    si, ctx = mi.SurfaceInteraction3f(), mi.BSDFContext()
    wo = _direction(theta, phi)
    si.wi = mi.Vector3f(*wo)
    w, dw = hemisphere_quadrature(wo, k)
    return sum(bsdf.pdf(ctx, si, mi.Vector3f(*x)) * d for x, d in zip(w, dw))


def replica_sampling(ds, theta, k=200, n_phi=48, azimuths=None):
    """(least ∫ pdf dω, largest relative variance of a one-sample estimate of ∫ f cos dω
    with the file's sampling) over n_phi azimuths of the incident direction (or the
    given ``azimuths``)."""
    integrals, variances = [], []
    if azimuths is None:
        azimuths = np.linspace(-math.pi, math.pi, n_phi, endpoint=False) + 0.01
    for phi in azimuths:
        wo = _direction(theta, phi)
        w, dw = hemisphere_quadrature(wo, k)
        wob = np.broadcast_to(wo, w.shape)
        pdf = ds.pdf(w, wob)
        g = ds.evaluate(w, wob) * w[:, 2:3] @ Y709
        mean = np.sum(g * dw)
        second = np.sum(np.where(pdf > 0, g * g / np.where(pdf > 0, pdf, 1.0), 0.0) * dw)
        integrals.append(float(np.sum(pdf * dw)))
        variances.append(second / mean ** 2 - 1.0)
    return min(integrals), max(variances)


THETA_O = (17, 57, 80, 85)


def agreement_report(resolution=None, only=None, ndf="auto"):
    with tempfile.TemporaryDirectory() as tmp:
        for label, m in materials().items():
            if only and only not in label:
                continue
            path = Path(tmp) / f"{m.name}.bsdf"
            ds = rgl.write_material(path, m, resolution=resolution, ndf=ndf)
            mi, bsdf = mitsuba_bsdf(path)
            wi, wo = symmetry_test_pairs(np.random.default_rng(5), 2000)
            want = brdfgen.evaluate(m, wi, wo) * wi[:, 2:3] @ Y709
            rel = np.abs(evaluate_file(mi, bsdf, ds, wi, wo) - want) / want
            res = ds.meta["parameterization"]["resolution"]
            print(f"{label}: {'Mitsuba' if mi else 'replica'} median {np.median(rel):.4f}, "
                  f"p95 {np.percentile(rel, 95):.4f}; file {path.stat().st_size / 2**20:.1f} "
                  f"MiB, theta_i {res['theta_i']} x phi_i {res['phi_i']} x grid "
                  f"{res['grid']}^2, ndf {ds.meta['parameterization']['ndf_method']}",
                  flush=True)
            steep = np.degrees(np.arccos(np.minimum(wi[:, 2], wo[:, 2])))
            print(f"   pairs with both directions within 80 deg of the normal: p95 "
                  f"{np.percentile(rel[steep < 80], 95):.4f}; with one beyond 85 deg: "
                  f"median {np.median(rel[steep > 85]):.4f} ({int(np.sum(steep > 85))} "
                  "pairs)", flush=True)
            if mi is not None:
                pdfs = [pdf_integral(mi, bsdf, math.radians(t), 2.0) for t in THETA_O]
                print(f"   Mitsuba pdf integral at theta_o {', '.join(map(str, THETA_O))} "
                      "deg (phi_o 2.0): " + ", ".join(f"{x:.4f}" for x in pdfs), flush=True)
            rep = [replica_sampling(ds, math.radians(t)) for t in THETA_O]
            print("   replica over 48 azimuths: least pdf integral "
                  + ", ".join(f"{a:.4f}" for a, _ in rep) + "; largest relative variance "
                  + ", ".join(f"{v:.3f}" for _, v in rep), flush=True)
            phi_i = ds.fields["phi_i"].astype(np.float64)
            if phi_i.size > 1:
                at = [replica_sampling(ds, math.radians(t), azimuths=phi_i)[0]
                      for t in THETA_O[2:]]
                print(f"   replica at the file's own phi_i slices: least pdf integral at "
                      f"{', '.join(map(str, THETA_O[2:]))} deg: "
                      + ", ".join(f"{a:.4f}" for a in at), flush=True)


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
    ap.add_argument("--resolution", help="theta_i,phi_i,grid of the files (default: "
                    "brdfgen's); the recovery table is then left out")
    ap.add_argument("--horizon-power", type=float, help="the sampling map's horizon "
                    "taper exponent (brdfgen.adaptive.build.HORIZON_POWER; 0: none, the "
                    "files before it); the recovery table is then left out")
    ap.add_argument("--material", help="only the materials whose label contains this "
                    "text (e.g. rotated)")
    ap.add_argument("--ndf", default="auto", help="the files' NDF source (auto, model, "
                    "retro, lobes); the recovery table is then left out")
    args = ap.parse_args()
    resolution = [int(x) for x in args.resolution.split(",")] if args.resolution else None
    if args.horizon_power is not None:
        from brdfgen.adaptive import build
        build.HORIZON_POWER = args.horizon_power
    if not args.recovery:
        agreement_report(resolution, args.material, args.ndf)
    if args.recovery or (resolution is None and args.horizon_power is None
                          and args.material is None and args.ndf == "auto"):
        recovery_report()


if __name__ == "__main__":
    main()
