"""The LUTs brdfgen bakes, each a :class:`~brdfgen.lut.spec.LUTSpec` (docs/luts.md).

Notation: μ = cos θi of the incident (view) direction ωi = (sqrt(1 − μ²), 0, μ), h the
half vector, D the isotropic GGX distribution of roughness α, G2 the height-correlated
Smith term, G1 its one-sided form (docs/design.md §1).  Every value is dimensionless: an
integrated, cosine-weighted quantity (a directional albedo or a share of energy), not a
BRDF value.  The default resolutions were chosen with ``brdfgen bench lut`` (quadrature
error at nodes and interpolation error at random points per resolution; docs/luts.md §4).
"""

from __future__ import annotations

from .spec import AxisSpec, LUTSpec, Switch

__all__ = ["LUTS", "MODEL_LUTS", "AVG_MU_NODES"]

#: Gauss–Legendre nodes (in t = sqrt μ) of the μ integral of the E_avg LUTs.
AVG_MU_NODES = 32

_WHY_MU_GRAZING = ("mu = u^2 crowds samples toward grazing incidence, where the albedo "
                   "changes fastest (G2 -> 0, and the height-correlated albedo returns to 1 "
                   "within mu < alpha/10); nodes make mu = 0 and 1 exact samples")
_WHY_ALPHA = ("alpha = u^2 (perceptual spacing): lobes are narrowest and the tables steepest "
              "in alpha at small alpha; alpha = 0 is a sample with a closed form")

_PRECISION = Switch(("float64", "float32"), "float64",
                    "compute precision of the kernels (float64 needs cl_khr_fp64)")


def _dtype(default):
    return Switch(("float32", "float16", "float64"), default,
                  "dtype of the stored data (float16 for engine headers)")


def _sampling(default):
    return Switch(("centers", "nodes"), default,
                  "cell centres ((i + 1/2)/n, what GPUs sample at texel centres) or nodes "
                  "(i/(n - 1): the range ends are exact samples, the 'edge-aligned' remap)")


_ENGINE_SWITCHES = {
    "nov": Switch(("linear", "sqrt"), "linear",
                  "NoV axis evenly spaced in NoV (UE, Filament) or in sqrt(NoV) (HDRP)"),
    "roughness": Switch(("perceptual", "alpha"), "perceptual",
                        "roughness axis evenly spaced in perceptual roughness sqrt(alpha) "
                        "(UE, Filament, HDRP) or in GGX alpha itself; the axis reports alpha"),
    "sampling": _sampling("centers"),
    "row_order": Switch(("bottom_up", "top_down"), "bottom_up",
                        "bottom_up: the first stored row holds the lowest roughness (GL's "
                        "t = 0 row, Filament's dfg.inc, UE/D3D v = 0); top_down: the first row "
                        "holds the highest roughness, so an image viewer shows roughness "
                        "growing upward (Filament's EXR/PNG output)"),
    "precision": _PRECISION,
    "dtype": _dtype("float32"),
}

_AVG_SWITCHES = {k: v for k, v in _ENGINE_SWITCHES.items() if k not in ("nov", "row_order")}


def _engine_axes(n_alpha=32, n_mu=32):
    """(alpha, cos_theta): rows = roughness (v), columns = NoV (u), as engines lay them out.
    NoV gets the finer sampling where it pays: with an even NoV spacing the interpolation
    error sits at grazing NoV and small roughness (bench: doubling NoV halves the p99 error
    of the albedo tables, doubling roughness changes it by < 10%)."""
    return (
        AxisSpec("alpha", 0.0, 1.0, "sqrt", "centers", n_alpha,
                 "texture v: roughness over [0, 1]; warp and sampling per the switches"),
        AxisSpec("cos_theta", 0.0, 1.0, "linear", "centers", n_mu,
                 "texture u: NoV over [0, 1]; warp and sampling per the switches"),
    )


_SIDE = Switch(("enter", "exit"), "enter",
               "enter: light arrives from the outside into the denser medium, eta in [1, 3]; "
               "exit: light inside meets the boundary, eta in [1/3, 1], total internal "
               "reflection included (reflected light counts in E)")
_ETA_RANGES = {"enter": (1.0, 3.0), "exit": (1.0 / 3.0, 1.0)}

_ALBEDO = ("E(mu, alpha) = integral over the upper hemisphere of D(h) G2(wi, wo) / (4 mu) "
           "d(wo): the directional albedo of the single-scattering GGX lobe with F = 1 "
           "(Kulla & Conty 2017)")

LUTS: dict = {}


def _add(spec: LUTSpec):
    LUTS[spec.name] = spec


_add(LUTSpec(
    name="fgd",
    title="FGD: directional albedo of one rough interface with exact Fresnel (model LUT)",
    integrand=("FGD(mu, alpha, eta, kappa) = integral over the upper hemisphere of "
               "F(wo.h; eta, kappa) D(h) G2(wi, wo) / (4 mu) d(wo), mu = cos(theta_i), "
               "h = (wi + wo)/|wi + wo|, F the exact unpolarised Fresnel reflectance of the "
               "relative complex IOR eta + i kappa (conductor for kappa > 0, dielectric with "
               "total internal reflection for kappa = 0)"),
    quantity="directional albedo of the reflection lobe, dimensionless, in [0, 1]",
    axes=(
        AxisSpec("cos_theta", 0.0, 1.0, "sqrt", "nodes", 32, _WHY_MU_GRAZING),
        AxisSpec("alpha", 0.0, 1.0, "sqrt", "nodes", 32, _WHY_ALPHA),
        AxisSpec("eta", 1.0 / 32.0, 4.0, "log", "nodes", 36,
                 "relative eta from a metal under a coat (Ag: 0.05/1.5 = 0.03) to dense "
                 "coats in air (TiO2 2.6) and metals (Cr, Ti ~3); log spacing resolves eta "
                 "and 1/eta alike (F0 depends on (eta - 1)/(eta + 1)) and 36 nodes over 7 "
                 "octaves put eta = 1 on node 25"),
        AxisSpec("kappa", 0.0, 10.0, "linear", "nodes", 32,
                 "0 (dielectrics) to beyond Al's k = 8.4 (red, in air); F0 = 1 - 4 eta / "
                 "((eta + 1)^2 + kappa^2) is quadratic at 0 and saturates: even spacing. "
                 "kappa = 0 is a node (dielectric Fresnel) and the next is 0.32: for eta < 1 "
                 "and 0 < kappa << 1 F keeps a near-kink of width ~kappa at the critical "
                 "angle, which the rule in wo.h cannot resolve (a sqrt(kappa) warp halves the "
                 "interpolation error there but puts nodes at kappa = 0.01)"),
    ),
    channels=("fgd",), kind="fgd", samples=12,
    switches={"precision": _PRECISION, "dtype": _dtype("float64"), "sampling": _sampling("nodes")},
    notes=("lookups with eta, kappa relative to the medium above (docs/model.md §1.6); cells "
           "with kappa > 0 or eta >= 1 use a 32-node interpolatory rule in wo.h built from "
           "Legendre moments (error < 1e-8), dielectric cells with eta < 1 are integrated "
           "directly (TIR kink)"),
))

_add(LUTSpec(
    name="tir",
    title="TIR: share of a lobe inside the escape cone of the interface above (model LUT)",
    integrand=("tau(mu, alpha, eta) = 1 - integral of D_wi(h) [0 < wi.h < cos(theta_c)] dh, "
               "D_wi(h) = G1(wi) max(0, wi.h) D(h) / mu the visible-normal density (Heitz "
               "2014 eq. 2), cos(theta_c) = sqrt(1 - eta^2), eta = eta_above / eta_below of "
               "the interface the light meets from below; wi is the mean direction of the "
               "upward lobe in the lower medium (mu = its cosine) and alpha its roughness. "
               "tau is the share of that light meeting a microfacet inside the escape cone, "
               "i.e. not totally internally reflected; tau = 1 for eta >= 1. Fresnel "
               "reflection of the escaping share is not included (FGD carries it)"),
    quantity="share of energy, dimensionless, in [0, 1]",
    axes=(
        AxisSpec("cos_theta", 0.0, 1.0, "linear", "nodes", 64,
                 "the TIR edge sits at mu = cos(theta_c), anywhere in [0, 0.97]: even "
                 "spacing, and the axis that limits interpolation most (bench: doubling it "
                 "halves the p99 error, doubling alpha or eta does nothing)"),
        AxisSpec("alpha", 0.0, 1.0, "sqrt", "nodes", 32,
                 _WHY_ALPHA + "; at alpha -> 0 tau becomes the step [mu > cos(theta_c)]"),
        AxisSpec("eta", 0.25, 1.0, "linear", "nodes", 48,
                 "an interface seen from inside: 1/n of a coat in air (n <= 2.6 -> 0.38) or "
                 "the ratio of two media, down to 0.25; eta >= 1 clamps to the eta = 1 node, "
                 "where tau = 1 exactly; cos(theta_c) = sqrt(1 - eta^2) is steepest at 1, "
                 "which no listed warp straightens, so even spacing with more nodes"),
    ),
    channels=("tir",), kind="tir", samples=12,
    switches={"precision": _PRECISION, "dtype": _dtype("float64"), "sampling": _sampling("nodes")},
    notes=("docs/model.md §1.7: used at inner interfaces with eta_rel = eta_above/eta_below; "
           "R_up += (1 - tau) T_up, T_up *= tau"),
))

_add(LUTSpec(
    name="dfg",
    title="split-sum DFG (Karis 2013): scale and bias on F0",
    integrand=("integral of f/F cos(theta_o) d(wo) = F0 * scale + F90 * bias with Schlick "
               "F = F0 + (F90 - F0) Fc, Fc = (1 - wo.h)^5:  scale = integral of (1 - Fc) D(h) "
               "G2(wi, wo) / (4 mu) d(wo), bias = integral of Fc D(h) G2(wi, wo) / (4 mu) d(wo)"),
    quantity="directional albedo weights, dimensionless, in [0, 1]",
    axes=_engine_axes(128, 128), channels=("scale", "bias"), kind="dfg", samples=12,
    switches=dict(_ENGINE_SWITCHES),
    notes="UE4 EnvBRDF (A, B) / Filament single-scatter DFG layout: u = NoV, v = roughness",
))

_add(LUTSpec(
    name="dfg_multiscatter",
    title="multiscatter DFG (Filament DFV_Multiscatter): Fc-weighted and total",
    integrand=("bias = integral of Fc D(h) G2(wi, wo) / (4 mu) d(wo), Fc = (1 - wo.h)^5 (the "
               "Fc-weighted term, Filament's x); E = integral of D(h) G2(wi, wo) / (4 mu) "
               "d(wo) = scale + bias (the total, Filament's y). Shaders: specular = "
               "mix(bias, E, f0), energy compensation 1 + f0 (1/E - 1)"),
    quantity="directional albedo weights, dimensionless, in [0, 1]",
    axes=_engine_axes(128, 128), channels=("bias", "E"), kind="dfg_multiscatter", samples=12,
    switches=dict(_ENGINE_SWITCHES),
    notes="channel order as Filament's dfg.inc (x = Fc-weighted, y = total)",
))

_add(LUTSpec(
    name="kulla_conty",
    title="Kulla-Conty E(mu, alpha): single-scatter albedo with F = 1",
    integrand=_ALBEDO,
    quantity="directional albedo, dimensionless, in [0, 1]",
    axes=_engine_axes(32, 64), channels=("E",), kind="albedo", samples=12,
    switches=dict(_ENGINE_SWITCHES),
    notes="f_ms = (1 - E(mu_o)) (1 - E(mu_i)) / (pi (1 - E_avg)) (Kulla & Conty 2017)",
))

_add(LUTSpec(
    name="kulla_conty_avg",
    title="Kulla-Conty E_avg(alpha) = 2 integral of E(mu) mu d(mu)",
    integrand=("E_avg(alpha) = 2 integral over mu in [0, 1] of E(mu, alpha) mu d(mu) with "
               "E of LUT kulla_conty; the mu integral is a %d-node Gauss-Legendre rule in "
               "t = sqrt(mu) (2 mu d(mu) = 4 t^3 dt) over the same E integral, not the "
               "table" % AVG_MU_NODES),
    quantity="hemispherical albedo, dimensionless, in [0, 1]",
    axes=(_engine_axes(32, 32)[0],), channels=("E_avg",), kind="albedo_avg", samples=12,
    switches=dict(_AVG_SWITCHES), fixed={"mu_nodes": AVG_MU_NODES},
))

_add(LUTSpec(
    name="kulla_conty_dielectric",
    title="dielectric E(mu, alpha, eta): reflected + transmitted albedo",
    integrand=("E(mu, alpha, eta) = R + T, R = integral over the upper hemisphere of "
               "F(wi.h; eta) D(h) G2(wi, wo) / (4 mu) d(wo), T = integral over the lower "
               "hemisphere of f_t(wi, wt) |cos(theta_t)| d(wt) with Walter et al. 2007 eq. 21 "
               "(the energy albedo: 1 - F of the flux enters for a smooth surface, no "
               "(eta_t/eta_i)^2 radiance factor), eta = eta_below / eta_above, wi above"),
    quantity="directional albedo (reflection + transmission), dimensionless, in [0, 1]",
    axes=(AxisSpec("eta", 1.0, 3.0, "linear", "centers", 32,
                   "one slice per eta; range per the side switch (OSPRay: [1/3, 1] and "
                   "[1, 3], UE5 glass: [1, 3])"),) + _engine_axes(32, 64),
    channels=("E",), kind="dielectric", samples=12,
    switches={**_ENGINE_SWITCHES, "side": _SIDE}, fixed={"eta_range": _ETA_RANGES},
))

_add(LUTSpec(
    name="kulla_conty_dielectric_avg",
    title="dielectric E_avg(alpha, eta) = 2 integral of E(mu) mu d(mu)",
    integrand=("E_avg(alpha, eta) = 2 integral over mu in [0, 1] of E(mu, alpha, eta) mu "
               "d(mu), E of LUT kulla_conty_dielectric (reflection + transmission), with a "
               "%d-node Gauss-Legendre rule in t = sqrt(mu)" % AVG_MU_NODES),
    quantity="hemispherical albedo (reflection + transmission), dimensionless, in [0, 1]",
    axes=(AxisSpec("eta", 1.0, 3.0, "linear", "centers", 32,
                   "range per the side switch"), _engine_axes(32, 32)[0]),
    channels=("E_avg",), kind="dielectric_avg", samples=12,
    switches={**_AVG_SWITCHES, "side": _SIDE},
    fixed={"eta_range": _ETA_RANGES, "mu_nodes": AVG_MU_NODES},
))

_WHY_ETA_BOTH = ("relative eta of a dielectric interface seen from above (eta > 1: a coat "
                 "in air, 1.5) or from below (eta < 1: light inside a coat going up, 1/1.5), "
                 "down to 1/4 and up to 4; log spacing resolves eta and 1/eta alike and "
                 "puts eta = 1 (no interface) on node 16")

_add(LUTSpec(
    name="fgt",
    title="FGT: reflected and transmitted energy of one rough dielectric (model LUT)",
    integrand=("R(mu, alpha, eta) = integral over the hemisphere of wi of F(wi.h; eta) D(h) "
               "G2(wi, wo) / (4 mu) d(wo); T(mu, alpha, eta) = integral over the other "
               "hemisphere of the rough dielectric BTDF (Walter et al. 2007 eq. 21, "
               "height-correlated G2) times |cos(theta_t)| d(wt) without the (eta_t/eta_i)^2 "
               "radiance factor: the energy that gets through, masking and totally "
               "reflected facets excluded; eta = eta_beyond / eta_incident; for eta >= 1 "
               "mu is the incident cosine, for eta < 1 the cosine of the transmitted "
               "direction (the light meets the interface at sqrt(1 - eta^2 (1 - mu^2)), "
               "so the total-internal-reflection edge sits at mu = 0)"),
    quantity="directional albedos of reflection and transmission, dimensionless, R + T <= 1",
    axes=(
        AxisSpec("cos_theta", 0.0, 1.0, "sqrt", "nodes", 32, _WHY_MU_GRAZING),
        AxisSpec("alpha", 0.0, 1.0, "sqrt", "nodes", 32, _WHY_ALPHA),
        AxisSpec("eta", 0.25, 4.0, "log", "nodes", 33, _WHY_ETA_BOTH),
    ),
    channels=("reflected", "transmitted"), kind="dielectric_rt", samples=12,
    switches={"precision": _PRECISION, "dtype": _dtype("float64"), "sampling": _sampling("nodes")},
    notes=("docs/accuracy.md (the refracted lobes): the energy a deeper lobe receives through "
           "a rough coat (T from above at the coat's cosine) and returns through it (T from "
           "below at the refracted cosine), and the coat's reflection from below (R)"),
))

_add(LUTSpec(
    name="spread",
    title="transmitted spread of one rough dielectric as reflection roughness (model LUT)",
    integrand=("kappa_par, kappa_perp (mu, alpha, eta) = beta / alpha, beta the roughness of "
               "the single GGX reflection lobe whose projected-disc variance (an integral of "
               "the squared disc coordinate over the lobe) along (par) or "
               "across (perp) the plane of incidence equals that of the directions the rough "
               "dielectric transmits (visible normals, Snell, weight (1 - F) G2/G1), both in "
               "the medium below the interface: for eta >= 1 light going down at cos(theta) = "
               "mu, matched at the refracted cosine; for eta < 1 light inside going up whose "
               "transmitted direction has cosine mu (as in fgt), the exit spread brought "
               "into the inner disc (times eta^2) and matched at the inner cosine "
               "(brdfgen/lut/spread.py)"),
    quantity="roughness ratios, dimensionless, >= 0",
    axes=(
        AxisSpec("cos_theta", 0.0, 1.0, "linear", "nodes", 33,
                 "the ratios change slowly with mu except near grazing and the critical "
                 "angle; even spacing"),
        AxisSpec("alpha", 0.0, 1.0, "sqrt", "nodes", 17,
                 _WHY_ALPHA + "; the ratio is smooth in alpha (it falls from the first-order "
                 "value at alpha -> 0 as the tail is truncated)"),
        AxisSpec("eta", 0.25, 4.0, "log", "nodes", 33, _WHY_ETA_BOTH),
    ),
    channels=("kappa_par", "kappa_perp"), kind="transmission_spread", samples=12,
    switches={"precision": Switch(("float64",), "float64", "computed in float64 on the "
                                  "host"),
              "dtype": _dtype("float64"), "sampling": _sampling("nodes")},
    notes=("estimated on a 48 x 48 stratified lattice of visible normals (no random numbers) "
           "in NumPy, inverted against tabulated reflection-lobe variances; the samples "
           "setting is not used"),
))

#: The layered model's own LUTs (brdfgen.lut.model_lut).
MODEL_LUTS = ("fgd", "tir", "fgt", "spread")
