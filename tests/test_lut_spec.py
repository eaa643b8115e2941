"""The LUT catalogue as declared specs, and bad input raising InputError that names the
parameter (docs/design.md §7)."""

import pytest

from brdfgen.errors import InputError
from brdfgen.io.dataset import AXIS_NAMES, SAMPLINGS, WARPS
from brdfgen.lut import LUTS, MODEL_LUTS, bake_lut, model_lut, resolve

CHANNELS = {"scale", "bias", "E", "E_avg", "fgd", "tir"}     # docs/design.md §4
#: the refracted lobes' model LUTs (docs/accuracy.md): fgt's energies, spread's ratios
CHANNELS |= {"reflected", "transmitted", "kappa_par", "kappa_perp"}


@pytest.mark.parametrize("name", sorted(LUTS))
def test01_every_lut_is_fully_declared(name):
    spec = LUTS[name]
    assert spec.name == name and spec.title and spec.quantity
    assert "integral" in spec.integrand and len(spec.integrand) > 80
    assert set(spec.channels) <= CHANNELS
    assert 2 <= spec.samples <= 64
    for a in spec.axes:
        assert a.name in AXIS_NAMES and a.warp in WARPS and a.sampling in SAMPLINGS
        assert a.lo < a.hi and a.size >= 1 and a.why
    doc = spec.resolve().to_json()
    for key in ("integrand", "axes", "channels", "dtype", "estimator", "precision"):
        assert doc[key]
    assert doc["estimator"]["samples"] == spec.samples


def test02_model_luts():
    assert MODEL_LUTS == ("fgd", "tir", "fgt", "spread")
    assert LUTS["fgd"].channels == ("fgd",) and LUTS["tir"].channels == ("tir",)
    assert LUTS["fgt"].channels == ("reflected", "transmitted")
    assert LUTS["spread"].channels == ("kappa_par", "kappa_perp")


def test03_hash_follows_the_spec():
    a, b = resolve("dfg"), resolve("dfg")
    assert a.hash() == b.hash()
    assert resolve("dfg", resolution=(64, 64)).hash() != a.hash()
    assert resolve("dfg", samples=10).hash() != a.hash()
    assert resolve("dfg", nov="sqrt").hash() != a.hash()
    assert a.hash("code-1") != a.hash("code-2")
    assert resolve("dfg", nov="linear").hash() == a.hash()     # the default, spelled out
    import dataclasses
    reworded = dataclasses.replace(a, notes="other words", axes=tuple(
        dataclasses.replace(x, why="because") for x in a.axes))
    assert reworded.hash() == a.hash()


@pytest.mark.parametrize("call,param", [
    (lambda: bake_lut("nope"), "name"),
    (lambda: bake_lut(42), "name"),
    (lambda: bake_lut("dfg", resolution=(8,) * 3), "resolution"),
    (lambda: bake_lut("dfg", resolution=(8, 0)), "resolution"),
    (lambda: bake_lut("dfg", resolution=(8, 2.5)), "resolution"),
    (lambda: bake_lut("dfg", resolution="big"), "resolution"),
    (lambda: bake_lut("dfg", resolution=(1 << 13, 1 << 13)), "resolution"),
    (lambda: bake_lut("fgd", resolution=(1, 4, 4, 4)), "resolution"),     # nodes need 2
    (lambda: bake_lut("dfg", samples=1), "samples"),
    (lambda: bake_lut("dfg", samples=65), "samples"),
    (lambda: bake_lut("dfg", samples=8.0), "samples"),
    (lambda: bake_lut("dfg", nov="cubic"), "nov"),
    (lambda: bake_lut("dfg", roughness="linear"), "roughness"),
    (lambda: bake_lut("dfg", row_order="left_right"), "row_order"),
    (lambda: bake_lut("dfg", side="exit"), "side"),                       # not a dfg switch
    (lambda: bake_lut("fgd", nov="sqrt"), "nov"),
    (lambda: bake_lut("kulla_conty_dielectric", side="inside"), "side"),
    (lambda: bake_lut("dfg", dtype="int8"), "dtype"),
    (lambda: bake_lut("dfg", precision="float16"), "precision"),
    (lambda: bake_lut("dfg", colour="red"), "colour"),
    (lambda: model_lut("dfg"), "name"),
])
def test04_bad_input_names_the_parameter(call, param):
    with pytest.raises(InputError) as exc:
        call()
    assert exc.value.parameter == param
    assert str(exc.value).startswith(f"{param}: ")
