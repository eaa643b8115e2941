"""Tracebacks that became clear errors (issue 15): --chunk-mb / --memory-limit-mb that are
not finite, a LUT cache folder that cannot be written, the alpha-clamp warning's source
line, and ``brdfgen eval`` on a scene that is not UTF-8, a folder, or has
``materials = 5``."""

from __future__ import annotations

import warnings

import pytest

from brdfgen import Material
from brdfgen.cli import main
from brdfgen.lut import model as lut_model
from brdfgen.material import BrdfgenWarning

SCENE = """[materials.a]
layers = [{ type = "conductor", ior = "Au", alpha = 0.3 }]

[[outputs]]
material = "a"
kind = "table"
format = "merl4d"
resolution = [4, 4, 8]
path = "a.brdf4d"
"""


@pytest.mark.parametrize("flag", ["--chunk-mb", "--memory-limit-mb"])
@pytest.mark.parametrize("value", ["inf", "-inf", "nan", "0", "-3", "1e300"])
def test01_budgets_must_be_finite_and_positive(tmp_path, capsys, flag, value):
    (tmp_path / "s.toml").write_text(SCENE)
    assert main(["bake", str(tmp_path / "s.toml"), "--dry-run", f"{flag}={value}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"brdfgen: error: {flag}: must be a finite number of MiB in (0, ")
    assert err.count("\n") == 1


def test02_an_unwritable_lut_cache_falls_back_to_memory(tmp_path, monkeypatch):
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the cache folder should be")
    monkeypatch.setenv("BRDFGEN_CACHE_DIR", str(blocker))
    monkeypatch.setattr(lut_model, "_MEMO", {})
    monkeypatch.setattr(lut_model, "_UNCACHED", set())
    monkeypatch.setattr(lut_model, "_WARNED", set())
    bakes = []
    real = lut_model.bake_spec
    monkeypatch.setattr(lut_model, "bake_spec", lambda *a: bakes.append(1) or real(*a))
    with pytest.warns(BrdfgenWarning, match=r"LUT cache .* cannot be written .* kept in memory "
                      r"for this process only \(set BRDFGEN_CACHE_DIR"):
        ds = lut_model.model_lut("fgd", resolution=(4, 4, 4, 4), samples=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                   # warned once, not again
        again = lut_model.model_lut("fgd", resolution=(4, 4, 4, 4), samples=4)
    assert again is ds and len(bakes) == 1               # the memory copy, not a re-bake
    assert blocker.read_text().startswith("a file")


def test03_the_alpha_clamp_warning_names_the_caller_not_brdfgen(tmp_path, capsys):
    with pytest.warns(BrdfgenWarning, match="clamped to 0.0001") as got:
        Material.from_dict({"layers": [{"type": "conductor", "ior": "Au", "alpha": 1e-6}]})
    assert got[0].filename == __file__
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace("alpha = 0.3", "alpha = 1e-6"))
    assert main(["eval", str(scene), "--material", "a", "--backend", "numpy",
                 "--theta-o", "30"]) == 0
    err = capsys.readouterr().err
    assert err == ("brdfgen: warning: a.layers[0].alpha: alpha 1e-06 clamped to 0.0001 (the "
                   "model's floor)\n")


def test04_eval_on_bad_scene_files(tmp_path, capsys):
    cases = [(b"\xff\xfe[materials]\n", "not UTF-8 text (invalid start byte at byte 0)"),
             (b"materials = 5\n", "materials: must be tables [materials.NAME], got int 5"),
             (b"materials = [1, 2]\n", "got list"),
             (b'[materials]\na = 5\n', "a material must be a table/dict, got int")]
    for raw, text in cases:
        (tmp_path / "s.toml").write_bytes(raw)
        assert main(["eval", str(tmp_path / "s.toml"), "--material", "a",
                     "--backend", "numpy"]) == 2
        err = capsys.readouterr().err
        assert text in err and err.count("\n") == 1, err
    assert main(["eval", str(tmp_path), "--material", "a", "--backend", "numpy"]) == 2
    assert "is a folder, not a scene file" in capsys.readouterr().err
