"""Material validation at the boundary: every invalid parameter raises an error naming it;
and material.h's material_brdf, the one device function of a material, against its twin."""

import re
import warnings

import numpy as np
import pytest

import brdfgen
from brdfgen import material as mat
from brdfgen.cl import kernels_dir
from brdfgen.errors import InputError
from brdfgen.lut import model_luts
from brdfgen.model import device_brdf, material_args, tabulate_lobe_cache
from brdfgen.options import ModelOptions
from brdfgen.reference.layered import layered_lobe_records
from brdfgen.reference.material import material_brdf
from brdfgen.refracted import refracted_tables
from brdfgen.statistical_cap import material_statistical_cap
from conftest import random_directions

GOOD = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.05, 0.01], "rotation_deg": 10},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0]},
    {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 45},
]}


def _with(layer_index, **changes):
    d = {"layers": [dict(x) for x in GOOD["layers"]]}
    d["layers"][layer_index].update(changes)
    return d


def test01_layout_matches_kernel_header():
    text = (kernels_dir() / "layer_layout.h").read_text()
    defines = dict(re.findall(r"#define (LAYER_\w+) (\d+)", text))
    assert defines, "no LAYER_ defines parsed"
    for name, value in defines.items():
        assert getattr(mat, name) == int(value), name


def test02_good_material_round_trips():
    m = brdfgen.Material.from_dict(GOOD, name="coated_gold")
    assert len(m.layers) == 3 and len(m.interfaces) == 2 and not m.is_isotropic
    assert brdfgen.Material.from_dict(m.to_dict(), name="x") == m
    p = m.pack()
    assert p.shape == (3, mat.LAYER_STRIDE)
    assert p[0, mat.LAYER_COS_PHI] == pytest.approx(np.cos(np.radians(10)))
    assert p[2, mat.LAYER_KIND] == mat.LAYER_KIND_CONDUCTOR


@pytest.mark.parametrize("d,param", [
    (_with(0, ior=-1.0), "layers[0].ior"),
    (_with(0, ior=0.0), "layers[0].ior"),
    (_with(0, ior=float("nan")), "layers[0].ior"),
    (_with(0, ior="glass"), "layers[0].ior"),
    (_with(0, alpha=-0.1), "layers[0].alpha"),
    (_with(0, alpha=[0.1, 1.5]), "layers[0].alpha[1]"),
    (_with(0, alpha=[0.1, 0.2, 0.3]), "layers[0].alpha"),
    (_with(0, alpha=float("inf")), "layers[0].alpha"),
    (_with(0, rotation_deg=float("nan")), "layers[0].rotation_deg"),
    (_with(0, rotation_deg="45"), "layers[0].rotation_deg"),
    (_with(0, roughness=0.1), "layers[0].roughness"),
    (_with(0, type="plastic"), "layers[0].type"),
    (_with(2, ior="Unobtainium"), "layers[2].ior"),
    (_with(2, ior=[0.2, 0.4, 1.4]), "layers[2].k"),
    (_with(2, ior=[0.2, 0.4, 1.4], k=[3.0, -1.0, 2.0]), "layers[2].k[1]"),
    (_with(2, k=[3.0, 2.0, 1.0]), "layers[2].k"),
    (_with(1, thickness=-1.0), "layers[1].thickness"),
    (_with(1, sigma_a=[0.1, -0.2, 0.3]), "layers[1].sigma_a[1]"),
    (_with(1, g=1.5), "layers[1].g"),
    ({"layers": []}, "layers"),
    ({"layer": []}, "layer"),
    ({"layers": [GOOD["layers"][2], GOOD["layers"][0]]}, "layers[0]"),
    ({"layers": [GOOD["layers"][1], GOOD["layers"][2]]}, "layers[0]"),
    ({"layers": [GOOD["layers"][0], GOOD["layers"][1]]}, "layers[1]"),
])
def test03_bad_input_names_the_parameter(d, param):
    with pytest.raises(InputError) as exc:
        brdfgen.Material.from_dict(d, name="m")
    assert exc.value.parameter == f"m.{param}", str(exc.value)
    assert str(exc.value).startswith(f"m.{param}: ")


def test04_unknown_key_suggests_and_lists():
    with pytest.raises(InputError, match=r"did you mean 'rotation_deg'.*valid keys: type, ior"):
        brdfgen.Material.from_dict(_with(0, rotaton_deg=3), name="m")


def test05_tiny_alpha_is_clamped_with_a_warning():
    with pytest.warns(mat.BrdfgenWarning, match="clamped"):
        m = brdfgen.Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5,
                                                    "alpha": [0.0, 1e-6]}]})
    assert m.layers[0].alpha_x == m.layers[0].alpha_y == 1e-4
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        brdfgen.Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 1e-4}]})


def test06_from_toml(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[materials.gold]\nlayers = [{ type = "conductor", ior = "Au", alpha = 0.2 }]\n')
    m = brdfgen.Material.from_toml(p, "gold")
    assert m.layers[0].preset == "Au"
    with pytest.raises(InputError, match="no such material; the file has: gold"):
        brdfgen.Material.from_toml(p, "silver")
    bad = tmp_path / "bad.toml"
    bad.write_text('[materials.gold]\nlayers = [{ type = "conductor" ior = "Au" }]\n')
    with pytest.raises(InputError, match=r"malformed TOML: .*line 2, column"):
        brdfgen.Material.from_toml(bad, "gold")


def test07_explicit_conductor_and_scalar_rgb():
    m = brdfgen.Material.from_dict({"layers": [{"type": "conductor", "ior": 0.2, "k": 3.0}]})
    assert m.layers[0].eta == (0.2, 0.2, 0.2) and m.layers[0].k == (3.0, 3.0, 3.0)


_STAT = {"lobes": "statistical", "s_mode": "angular"}


@pytest.mark.parametrize("name,options,nodes", [
    ("rough_gold", {}, 0), ("car_paint", {}, 0), ("car_paint", _STAT, 0),
    ("car_paint", {**_STAT, "cosine": "view"}, 64),
    ("lacquered_brushed_gold", {**_STAT, "exact_top": False, "energy": "fresnel"}, 64)],
    ids=["single-interface", "refracted", "statistical", "statistical-cached",
         "statistical-top-cached"])
def test08_material_brdf_kernel_matches_twin(runtime, rng, name, options, nodes):
    """material_brdf (material.h, through eval_material) against its twin
    brdfgen/reference/material.py on each of its three paths."""
    m = brdfgen.Material.from_toml("examples/scene.toml", name)
    opts = ModelOptions.coerce(options)
    wi, wo = random_directions(rng, 4000, 0), random_directions(rng, 4000, 0)
    luts = model_luts(opts, m)
    fgd, tir = luts.get("fgd", np.zeros(1)), luts.get("tir", np.zeros(1))
    args = material_args(m, opts, runtime, "float64")
    cache = np.zeros(1)
    if nodes:
        args = tabulate_lobe_cache(args, runtime, "float64", nodes)
        cache = layered_lobe_records(m.pack(), np.arange(nodes) / (nodes - 1), opts.bits(),
                                     fgd, tir)
    weights = np.zeros(1)
    if opts.lobes == "statistical" and opts.runs_recursion(m):
        weights = material_statistical_cap(m, opts)
    if opts.lobes == "refracted" and opts.runs_recursion(m):
        cache, weights = refracted_tables(m, opts)
        nodes = cache.shape[0]
    got = device_brdf(m, wi, wo, opts, args=args)
    want = material_brdf(wi, wo, m.pack(), len(m.layers), fgd, tir, opts.bits(), cache, nodes,
                         weights)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
