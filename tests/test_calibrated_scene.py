"""The calibrated model in scene files, the manifest and ``brdfgen verify --rebake``, the
plot sources and ``brdfgen eval`` (docs/calibrated.md, docs/scenes.md)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import brdfgen
from brdfgen import scene as bscene
from brdfgen.calibrated import build, cache as cache_mod
from brdfgen.cli import main
from brdfgen.io import read

SCENE = """
[materials.coated]
layers = [
  { type = "dielectric", ior = 1.5, alpha = 0.08 },
  { type = "medium", thickness = 0.4, sigma_a = [0.2, 0.5, 1.0] },
  { type = "conductor", ior = "Au", alpha = 0.25 },
]

[[outputs]]
material = "coated"
kind = "table"
format = "npy"
resolution = [6, 6, 12]
model = "calibrated"
calibration = { samples = 16384, nodes = [4, 1], bins = [8, 16] }
path = "out/calibrated.npy"

[[outputs]]
material = "coated"
kind = "table"
format = "npy"
resolution = [6, 6, 12]
path = "out/analytic.npy"
"""


@pytest.fixture(scope="module")
def calib_cache(tmp_path_factory):
    d = tmp_path_factory.mktemp("calibrations")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cache_mod, "cache_dir", lambda: d)
        mp.setattr(build, "_MEMO", {})
        yield d


@pytest.fixture(scope="module")
def baked(tmp_path_factory, calib_cache):
    d = tmp_path_factory.mktemp("scene")
    (d / "scene.toml").write_text(SCENE)
    assert main(["bake", str(d / "scene.toml"), "--no-progress"]) == 0
    return d


def test01_recipe_hash_and_file_record_the_model(baked, calib_cache):
    doc = json.loads((baked / "scene.manifest.json").read_text())
    cal, ana = doc["outputs"]["out/calibrated.npy"], doc["outputs"]["out/analytic.npy"]
    assert cal["recipe"]["model"] == "calibrated"
    assert cal["recipe"]["calibration"] == {"samples": 16384, "nodes": [4, 1],
                                            "bins": [8, 16], "seed": 0}
    assert "model" not in ana["recipe"]
    # no options given: the calibrated output corrects the calibrated model's base, the
    # analytic one is ModelOptions()
    from brdfgen.calibrated import BASE_OPTIONS
    from brdfgen.options import ModelOptions
    assert cal["recipe"]["options"] == ModelOptions.from_dict(BASE_OPTIONS).to_dict()
    assert ana["recipe"]["options"] == ModelOptions().to_dict()
    assert cal["spec_hash"] != ana["spec_hash"]
    a, c = read(baked / "out/analytic.npy"), read(baked / "out/calibrated.npy")
    assert c.meta["model"] == "calibrated" and a.meta["model"] == "analytic"
    assert c.meta["calibration"]["samples"] == 16384
    ok = a.data >= 0
    assert np.max(np.abs(c.data[ok] - a.data[ok])) > 1e-3
    assert np.all(c.data[ok] >= 0) and np.all(np.isfinite(c.data))
    assert len(list(calib_cache.glob("calibration-*.npz"))) == 1


def test02_verify_rebake_is_bit_identical_even_without_the_cache(baked, calib_cache,
                                                                 tmp_path, capsys,
                                                                 monkeypatch):
    d = tmp_path / "v"
    shutil.copytree(baked, d)
    capsys.readouterr()
    assert main(["verify", str(d / "scene.manifest.json"), "--rebake", "--no-progress"]) == 0
    assert capsys.readouterr().out.count("re-bake bit-identical to the manifest") == 2
    # a CI machine without the cached calibration recomputes it: the same bits
    empty = tmp_path / "empty"
    monkeypatch.setattr(cache_mod, "cache_dir", lambda: empty)
    monkeypatch.setattr(build, "_MEMO", {})
    assert main(["verify", str(d / "scene.manifest.json"), "--rebake", "--no-progress"]) == 0
    assert capsys.readouterr().out.count("re-bake bit-identical to the manifest") == 2
    assert len(list(empty.glob("calibration-*.npz"))) == 1


def test03_changed_settings_rebake_only_that_output(baked, calib_cache, tmp_path):
    d = tmp_path / "s"
    shutil.copytree(baked, d)
    text = SCENE.replace("samples = 16384", "samples = 20480")
    (d / "scene.toml").write_text(text)
    plan = bscene.plan_bake(bscene.load_scene(d / "scene.toml"))
    actions = {s.output.label: (s.action, s.reason) for s in plan.steps}
    assert actions["outputs[1]"][0] == "skip"
    assert actions["outputs[0]"][0] == "bake" and "model" in actions["outputs[0]"][1]


@pytest.mark.parametrize("entry, key", [
    ('calibration = { samples = 1000 }', "outputs[0].calibration.samples"),
    ('calibration = { nodes = [4] }', "outputs[0].calibration.nodes"),
    ('calibration = { speed = 1 }', "outputs[0].calibration.speed"),
    ('calibration = 3', "outputs[0].calibration"),
    ('model = "measured"', "outputs[0].model"),
])
def test04_bad_settings_exit_2_naming_the_key(tmp_path, capsys, entry, key):
    text = SCENE.replace('calibration = { samples = 16384, nodes = [4, 1], bins = [8, 16] }',
                         entry)
    if entry.startswith("model"):
        text = text.replace('model = "calibrated"\n', "")
    (tmp_path / "scene.toml").write_text(text)
    assert main(["bake", str(tmp_path / "scene.toml"), "--no-progress"]) == 2
    assert key in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test05_analytic_output_with_calibration_settings_is_refused(tmp_path, capsys):
    text = SCENE.replace('model = "calibrated"\n', "")
    (tmp_path / "scene.toml").write_text(text)
    assert main(["bake", str(tmp_path / "scene.toml"), "--no-progress"]) == 2
    assert "outputs[0].calibration" in capsys.readouterr().err


def test06_eval_and_plot_sources(baked, calib_cache, capsys):
    from brdfgen.plot import load_source
    scene = str(baked / "scene.toml")
    capsys.readouterr()
    assert main(["eval", scene, "--material", "coated", "--model", "calibrated",
                 "--calibration", "samples=16384", "--calibration", "nodes=4,1",
                 "--calibration", "bins=8,16", "--theta-o", "20", "60"]) == 0
    rows = [ln.split() for ln in capsys.readouterr().out.splitlines()
            if not ln.startswith("#")]
    got = np.array([[float(x) for x in r[4:]] for r in rows])
    src = load_source(scene, "coated", model="calibrated",
                      calibration={"samples": 16384, "nodes": [4, 1], "bins": [8, 16]})
    assert src.kind == "calibrated" and "calibrated" in src.label
    t = np.radians([[30.0, 0.0, 20.0, 180.0], [30.0, 0.0, 60.0, 180.0]])
    wi = np.stack([np.sin(t[:, 0]), np.zeros(2), np.cos(t[:, 0])], -1)
    wo = np.stack([-np.sin(t[:, 2]), np.zeros(2), np.cos(t[:, 2])], -1)
    want = src.evaluate(wi, wo)
    np.testing.assert_allclose(got, want, rtol=1e-5)
    assert np.max(np.abs(want - load_source(scene, "coated").evaluate(wi, wo))) > 1e-4
    assert main(["eval", scene, "--material", "coated", "--model", "calibrated",
                 "--calibration", "samples=100"]) == 2
    assert "calibration.samples" in capsys.readouterr().err
    with pytest.raises(brdfgen.InputError):
        load_source(scene, "coated", calibration={"samples": 16384})


def test07_the_plan_counts_the_calibration_once(tmp_path, capsys):
    """brdfgen bake --dry-run prints the calibration's estimated time beside a calibrated
    output (walks × SECONDS_PER_WALK; before: the plan left it out), and the total counts
    one calibration for two outputs of the same material and settings."""
    from brdfgen.calibrated.settings import SECONDS_PER_WALK, CalibrationSettings
    from brdfgen.scene import calibration_seconds, estimated_seconds, load_scene
    text = SCENE.replace('path = "out/analytic.npy"', 'path = "out/analytic.npy"\n'
                         'model = "calibrated"\n'
                         'calibration = { samples = 16384, nodes = [4, 1], bins = [8, 16] }')
    (tmp_path / "scene.toml").write_text(text)
    assert main(["bake", str(tmp_path / "scene.toml"), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    s = load_scene(tmp_path / "scene.toml")
    want = CalibrationSettings(samples=16384, nodes=[4, 1], bins=[8, 16]).walks(True) \
        * SECONDS_PER_WALK
    assert calibration_seconds(s.outputs[0]) == pytest.approx(want) and want > 0
    assert "; calibration about " in lines[0] and "unless cached" in lines[0]
    total = estimated_seconds(s.outputs[0]) + estimated_seconds(s.outputs[1]) + want
    from brdfgen.scene.plan import format_seconds
    assert f"(about {format_seconds(total)})" in lines[-1], lines[-1]
    assert not (tmp_path / "out").exists()
