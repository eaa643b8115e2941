"""Table specs: isotropy detection, the symmetries claimed per material and option set,
each claim checked numerically against direct evaluation, folds that agree with them,
MERL's inexact fold refused, bad input named."""

import math
import warnings

import numpy as np
import pytest

import brdfgen
from brdfgen import Material
from brdfgen.errors import InputError
from brdfgen.material import BrdfgenWarning
from brdfgen.options import ModelOptions
from brdfgen.reference.table_param import half_diff_to_directions
from brdfgen.conventions import spherical_to_direction
from brdfgen.tables import spec as tspec
from brdfgen.tables import table_spec, table_symmetries
from brdfgen.tables.sample import table_coordinates
from brdfgen.io import Dataset


def _m(name, *layers):
    return Material.from_dict({"layers": list(layers)}, name=name)


GOLD = {"type": "conductor", "ior": "Au"}
#: the view-driven model with exact Fresnel energies (not reciprocal; not the default)
VIEW = ModelOptions(lobes="statistical", energy="fresnel", s_mode="normal", cosine="view")

SINGLE = {
    "brushed_rotated": _m("brushed_rotated", {**GOLD, "alpha": [0.4, 0.08], "rotation_deg": 30}),
    "rough_gold": _m("rough_gold", {**GOLD, "alpha": 0.3}),
    "glass": _m("glass", {"type": "dielectric", "ior": 1.5, "alpha": 0.2}),
    "aniso_glass": _m("aniso_glass", {"type": "dielectric", "ior": 1.33, "alpha": [0.1, 0.5],
                                      "rotation_deg": 70}),
}
COATED = _m("coated", {"type": "dielectric", "ior": 1.5, "alpha": 0.05},
            {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0]},
            {**GOLD, "alpha": [0.3, 0.1], "rotation_deg": 45})
COATED_ISO = _m("coated_iso", {"type": "dielectric", "ior": 1.5, "alpha": 0.05},
                {**GOLD, "alpha": 0.2})


def test01_isotropy_detected_3d_tables():
    iso = table_spec(SINGLE["rough_gold"], verify=False)
    assert iso.names == ("theta_h", "theta_d", "phi_d") and iso.shape == (90, 90, 180)
    th, td, pd = iso.axes
    assert th.warp == "sqrt" and th.range == (0.0, math.pi / 2) and td.warp == "linear"
    assert pd.range == (0.0, math.pi) and pd.periodic          # reciprocal: MERL's range
    assert iso.folds == ("isotropy", "reciprocity")
    # a 4-entry resolution for an isotropic material drops its azimuth entry
    assert table_spec(SINGLE["rough_gold"], (16, 99, 8, 32), verify=False).shape == (16, 8, 32)
    an = table_spec(SINGLE["brushed_rotated"], (16, 32, 8, 24), verify=False)
    assert an.names == ("theta_h", "phi_h", "theta_d", "phi_d") and an.shape == (16, 32, 8, 24)
    assert an.axes[1].range == (0.0, math.pi) and an.axes[1].periodic       # half turn
    assert an.axes[3].range == (0.0, math.pi) and an.folds == ("half_turn", "reciprocity")
    # bin centres of MERL's θh warp: ((j + 0.5)/n)² π/2
    np.testing.assert_allclose(th.values, ((np.arange(90) + 0.5) / 90) ** 2 * math.pi / 2,
                               rtol=1e-14)
    sph = table_spec(SINGLE["brushed_rotated"], (8, 16, 8, 32), "spherical", verify=False)
    assert sph.names == ("theta_i", "phi_i", "theta_o", "phi_o")
    assert sph.axes[1].range == (0.0, math.pi) and sph.axes[3].range == (0.0, 2 * math.pi)
    sph_iso = table_spec(SINGLE["glass"], (8, 8, 16), "spherical", verify=False)
    assert sph_iso.names == ("theta_i", "theta_o", "phi_o")
    assert sph_iso.axes[2].range == (0.0, math.pi) and not sph_iso.axes[2].periodic
    assert sph_iso.folds == ("isotropy", "mirror")


def test02_claims_per_material_and_options():
    full = ("isotropy", "half_turn", "mirror", "reciprocity")
    assert table_symmetries(SINGLE["rough_gold"]) == full
    assert table_symmetries(SINGLE["brushed_rotated"]) == ("half_turn", "reciprocity")
    # the view-driven layered model is not reciprocal; the half-vector-driven one (the
    # default) is
    assert ModelOptions().reciprocal and not VIEW.reciprocal
    assert table_symmetries(COATED, VIEW) == ("half_turn",)
    assert table_symmetries(COATED) == ("half_turn", "reciprocity")
    assert table_symmetries(COATED_ISO, VIEW) == ("isotropy", "half_turn", "mirror")
    assert table_symmetries(COATED_ISO) == ("isotropy", "half_turn", "mirror", "reciprocity")
    # a single interface as a statistical lobe is not claimed reciprocal either
    # (view-driven), and is in half mode
    assert "reciprocity" not in table_symmetries(SINGLE["glass"], ModelOptions(
        lobes="statistical", s_mode="angular", energy="fresnel", cosine="view", exact_top=False))
    assert "reciprocity" in table_symmetries(SINGLE["glass"], ModelOptions(
        lobes="statistical", s_mode="angular", exact_top=False))
    spec = table_spec(COATED, (8, 16, 8, 16), options=VIEW, verify=False)
    assert spec.axes[3].range == (0.0, 2 * math.pi) and spec.folds == ("half_turn",)
    iso = table_spec(COATED_ISO, (8, 8, 16), options=VIEW, verify=False)
    assert iso.folds == ("isotropy", "mirror")
    assert iso.axes[2].range == (0.0, math.pi) and not iso.axes[2].periodic


def _deviation(material, name, wi, wo, rng, backend):
    angle = rng.uniform(0, 2 * math.pi, len(wi)) if name == "isotropy" else None
    ti, to = tspec.symmetry_transform(name, wi, wo, angle)
    a = brdfgen.evaluate(material, wi, wo, backend=backend)
    b = brdfgen.evaluate(material, ti, to, backend=backend)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


@pytest.mark.parametrize("name", sorted(SINGLE))
def test03_claimed_symmetries_hold_numerically(name, rng):
    """Every claim against brdfgen.evaluate (NumPy float64 and OpenCL float64), on pairs
    that include the peaks; the claims not made fail, so the check can tell."""
    m = SINGLE[name]
    wi, wo = tspec.symmetry_test_pairs(rng, 3000)
    claims = table_symmetries(m)
    for backend in ("numpy", "opencl"):
        for sym in claims:
            assert _deviation(m, sym, wi, wo, rng, backend) < 1e-10, (sym, backend)
    for sym in set(tspec.SYMMETRIES) - set(claims):
        assert _deviation(m, sym, wi, wo, rng, "numpy") > 1e-3, sym


def test04_device_verification_agrees(runtime):
    dev = tspec.verify_symmetries(SINGLE["brushed_rotated"], None, tspec.SYMMETRIES)
    assert dev["half_turn"] < 1e-9 and dev["reciprocity"] < 1e-9
    assert dev["isotropy"] > 1e-2 and dev["mirror"] > 1e-2


def test04b_device_sees_the_layered_model_is_not_reciprocal(runtime):
    """The bake-time check runs the device's material_brdf, i.e. what gets baked: for the
    view-driven layered model it confirms every claim and refutes reciprocity."""
    dev = tspec.verify_symmetries(COATED_ISO, VIEW, tspec.SYMMETRIES)
    assert dev["isotropy"] < 1e-7 and dev["half_turn"] < 1e-7 and dev["mirror"] < 1e-7
    assert dev["reciprocity"] > 1e-4
    half = tspec.verify_symmetries(COATED, None, tspec.SYMMETRIES)    # the default
    assert half["reciprocity"] < 1e-7 and half["half_turn"] < 1e-7


def _rebuild(spec, coords):
    """Direction pairs of folded table coordinates (the inverse of table_coordinates)."""
    c = dict(coords)
    if spec.parameterization == "rusinkiewicz":
        return half_diff_to_directions(c["theta_h"], c.get("phi_h", 0.0), c["theta_d"],
                                       c["phi_d"])
    return (spherical_to_direction(c["theta_i"], c.get("phi_i", 0.0)),
            spherical_to_direction(c["theta_o"], c["phi_o"]))


@pytest.mark.parametrize("name,param", [("rough_gold", "rusinkiewicz"),
                                        ("brushed_rotated", "rusinkiewicz"),
                                        ("coated_iso", "rusinkiewicz"),
                                        ("coated", "rusinkiewicz"),
                                        ("aniso_glass", "spherical"),
                                        ("glass", "spherical")])
def test05_folds_map_pairs_to_equivalent_pairs(name, param, rng):
    """A pair's folded coordinates lie in the table's ranges and describe a pair with the
    same f: the folds agree with the symmetries they claim (coated_iso: the mirror fold of
    a non-reciprocal isotropic stack, φd over [0, π]; coated: the half turn alone)."""
    m = {**SINGLE, "coated_iso": COATED_ISO, "coated": COATED}[name]
    spec = table_spec(m, None, param, verify=False)
    ds = Dataset(np.zeros(spec.shape + (3,), np.float32), list(spec.axes), spec.channels,
                 {"table": spec.table_meta()})
    wi, wo = tspec.symmetry_test_pairs(rng, 3000)
    coords = table_coordinates(ds, wi, wo)
    for a in spec.axes:
        x = coords[a.name]
        assert np.all(x >= a.range[0]) and np.all(x <= a.range[1] + (0 if a.periodic else 1e-12))
        if a.periodic:
            assert np.all(x < a.range[1])
    ti, to = _rebuild(spec, coords)
    f0 = brdfgen.evaluate(m, wi, wo, backend="numpy")
    f1 = brdfgen.evaluate(m, ti, to, backend="numpy")
    assert np.max(np.abs(f0 - f1)) <= 1e-9 * np.max(f0)
    # the folds really fold: some pairs were moved
    moved = np.linalg.norm(ti - wi, axis=1) + np.linalg.norm(to - wo, axis=1) > 1e-6
    assert moved.mean() > 0.3


def test06_merl_fold_refused_without_reciprocity():
    with pytest.raises(InputError, match=r"^format: .*not reciprocal.*allow_inexact_fold"):
        table_spec(COATED_ISO, options=VIEW, format="merl", verify=False)
    with pytest.warns(BrdfgenWarning, match="not reciprocal"):
        forced = table_spec(COATED_ISO, options=VIEW, format="merl", verify=False,
                            allow_inexact_fold=True)
    assert forced.inexact_folds == ("reciprocity",) and forced.shape == (90, 90, 180)
    assert forced.axes[2].range == (0.0, math.pi) and forced.axes[2].periodic
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = table_spec(COATED_ISO, format="merl", verify=False)   # default: half vector
    assert ok.folds == ("isotropy", "reciprocity") and not ok.inexact_folds
    with pytest.raises(InputError, match=r"^format: merl holds isotropic tables only"):
        table_spec(SINGLE["brushed_rotated"], format="merl", verify=False)


def _layered_deviation(material, options, name, wi, wo, rng):
    angle = rng.uniform(0, 2 * math.pi, len(wi)) if name == "isotropy" else None
    ti, to = tspec.symmetry_transform(name, wi, wo, angle)
    a = brdfgen.evaluate(material, wi, wo, backend="numpy", options=options)
    b = brdfgen.evaluate(material, ti, to, backend="numpy", options=options)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


@pytest.mark.parametrize("cosine", ["view", "half"])
def test07_layered_claims_hold_numerically(cosine, rng):
    """Multi-interface stacks through the layered model's float64 twin: the claims made
    hold, and the view-driven recursion really is not reciprocal (why MERL is refused)."""
    pytest.importorskip("brdfgen.layered", reason="the analytic layered model is not in "
                        "this checkout")
    options = ModelOptions(lobes="statistical", energy="fresnel", s_mode="normal", cosine=cosine)
    wi, wo = tspec.symmetry_test_pairs(rng, 400)
    for m in (COATED_ISO, COATED):
        claims = table_symmetries(m, options)
        for sym in claims:
            assert _layered_deviation(m, options, sym, wi, wo, rng) < 1e-9, (m.name, sym)
        if cosine == "view":
            assert "reciprocity" not in claims
            # far above the claims' 1e-9 (8.5e-5 on coated_iso since the statistical
            # lobes' energy cap scales them down at grazing light: it was > 1e-4)
            assert _layered_deviation(m, options, "reciprocity", wi, wo, rng) > 1e-6


def test08_failing_claim_is_dropped_with_warning(monkeypatch, runtime):
    """The safety net: a claim the device evaluation contradicts is not folded by."""
    monkeypatch.setattr(tspec, "table_symmetries", lambda m, o=None: tspec.SYMMETRIES)
    with pytest.warns(BrdfgenWarning) as caught:
        spec = table_spec(SINGLE["brushed_rotated"], (8, 16, 8, 16))
    text = " ".join(str(w.message) for w in caught)
    assert "isotropy symmetry claimed" in text and "mirror symmetry claimed" in text
    assert "fails numerically" in text and "reciprocity symmetry" not in text
    assert spec.names == ("theta_h", "phi_h", "theta_d", "phi_d")
    assert "mirror" not in spec.symmetries and "isotropy" not in spec.folds


@pytest.mark.parametrize("kwargs,needle", [
    (dict(resolution=(8, 8, 8)), r"^resolution: brushed_rotated is anisotropic: give 4"),
    (dict(resolution=(8, 8, 0, 8)), r"^resolution\[2\]: sample counts must be integers"),
    (dict(resolution=(8, 8.5, 8, 8)), r"^resolution\[1\]"),
    (dict(resolution="90"), r"^resolution: expected a list"),
    (dict(parameterization="polar"), r"^parameterization: 'polar' is not one of"),
    (dict(resolution=(2000, 2000, 2000, 2000)), r"^resolution: .* at most"),
    (dict(options={"cosine": "both"}), r"^options.cosine"),
])
def test09_bad_input_names_the_parameter(kwargs, needle):
    with pytest.raises(InputError, match=needle):
        table_spec(SINGLE["brushed_rotated"], verify=False, **kwargs)


def test10_merl_layout_is_fixed():
    with pytest.raises(InputError, match=r"^resolution: MERL's layout is fixed"):
        table_spec(SINGLE["rough_gold"], (90, 90, 90), format="merl", verify=False)
    with pytest.raises(InputError, match=r"^parameterization: merl is a Rusinkiewicz"):
        table_spec(SINGLE["rough_gold"], None, "spherical", format="merl", verify=False)
    spec = table_spec(SINGLE["rough_gold"], [90, 90, 180], format="merl", verify=False)
    from brdfgen.io import merl
    merl.check_layout(spec.axes, spec.channels)
    assert spec == table_spec(SINGLE["rough_gold"], format="merl", verify=False)
