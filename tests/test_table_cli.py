"""``brdfgen bake`` (table outputs of a scene file, validated before any work) and
``brdfgen info`` (every format brdfgen writes).  Scene-level planning, skipping, manifests
and bad input in depth: tests/test_scene_*.py."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from brdfgen.cli import main
from brdfgen.errors import InputError
from brdfgen.io import read
from brdfgen.scene import TableOutput, bake_scene, jobs, load_scene, plan_bake, plan_outputs
from scene_files import materials, outputs

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

MATERIALS = materials("brushed", "rough", "coated")


def _scene(tmp_path, outputs: str, materials: str = MATERIALS) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(materials + outputs)
    return p


ALL_FORMATS = outputs("formats")


def test01_bake_every_format_then_info(tmp_path, capsys):
    scene = _scene(tmp_path, ALL_FORMATS)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.count("outputs[") == 5 and "rusinkiewicz 8×16×8×16" in out
    files = {p.name: p for p in (tmp_path / "out").iterdir()}
    assert {"brushed.brdf4d", "brushed_sph.npy", "rough.exr", "rough.binary",
            "coated.brdf4d"} <= set(files)
    assert files["rough.binary"].stat().st_size == 34992012
    sph = read(files["brushed_sph.npy"])
    assert sph.data.dtype == np.float64 and [a.name for a in sph.axes] == [
        "theta_i", "phi_i", "theta_o", "phi_o"]
    coated = read(files["coated.brdf4d"])
    assert coated.meta["options"]["cosine"] == "half"
    assert coated.meta["table"]["folds"] == ["isotropy", "reciprocity"]
    expect_axes = {"brushed.brdf4d": ("theta_h", "phi_h", "theta_d", "phi_d"),
                   "brushed_sph.npy": ("theta_i", "phi_i", "theta_o", "phi_o"),
                   "rough.exr": ("theta_h", "theta_d", "phi_d"),
                   "rough.binary": ("theta_h", "theta_d", "phi_d")}
    fmt = {"brushed.brdf4d": "merl4d", "brushed_sph.npy": "npy", "rough.exr": "exr",
           "rough.binary": "merl"}
    for name, axes in expect_axes.items():
        assert main(["info", str(files[name])]) == 0
        text = capsys.readouterr().out
        assert f"format: {fmt[name]}" in text
        listed = [ln.split()[0] for ln in text.split("axes:\n")[1].split("channels")[0]
                  .strip().splitlines()]
        assert tuple(listed) == axes, name
        assert "spec: parameterization" in text and "invalid/negative" in text
        for ch in ("R", "G", "B"):
            assert f"\n  {ch} " in text.replace(f"  {ch}      ", f"  {ch} ")
        assert '"name": "' in text and "brdfgen_version" in text


def test02_info_counts_invalid_cells_and_reads_foreign_merl(tmp_path, capsys):
    from brdfgen.io import merl
    scene = _scene(tmp_path, ALL_FORMATS.split("[[outputs]]")[0] + "[[outputs]]" +
                   ALL_FORMATS.split("[[outputs]]")[4])
    assert main(["bake", str(scene), "--no-progress"]) == 0
    capsys.readouterr()
    p = tmp_path / "out" / "rough.binary"
    ds = read(p)
    n_invalid = int((ds.data[..., 0] < 0).sum())
    merl.sidecar(p).unlink()                      # a MERL file from elsewhere
    assert main(["info", str(p)]) == 0
    text = capsys.readouterr().out
    assert f"invalid/negative {n_invalid} of 1458000" in text
    r = ds.data[..., 0][ds.data[..., 0] >= 0].astype(np.float64)
    assert f"R      min {r.min():.6g}  max {r.max():.6g}  mean {r.mean():.6g}" in text
    assert "MERL .binary without a brdfgen sidecar" in text


BAD = [
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"\n'
     'resolutoin = [8, 8, 8, 8]', r"outputs\[0\]\.resolutoin: unknown key \(did you mean "
     r"'resolution'\?\)"),
    ('kind = "table"\nformat = "merl4d"\npath = "a.brdf4d"', r"outputs\[0\]\.material: missing"),
    ('material = "nope"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"',
     r"outputs\[0\]\.material: no material 'nope' in the scene \(it has: brushed, rough"),
    ('material = "brushed"\nkind = "table"\nformat = "tiff"\npath = "a.tiff"',
     r"outputs\[0\]\.format: 'tiff' is not one of merl, merl4d, exr, npy, rgl"),
    ('material = "brushed"\nkind = "picture"\nformat = "merl4d"\npath = "a"',
     r"outputs\[0\]\.kind: 'picture' is not one of table, lut"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"\n'
     'resolution = [8, 8, 8]', r"outputs\[0\]\.resolution: brushed is anisotropic: give 4"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"\n'
     'resolution = [8, 0, 8, 8]', r"outputs\[0\]\.resolution\[1\]: sample counts"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"\n'
     'resolution = 90', r"outputs\[0\]\.resolution: expected a list"),
    ('material = "brushed"\nkind = "table"\nformat = "merl"\npath = "a.binary"',
     r"outputs\[0\]\.format: merl holds isotropic tables only"),
    ('material = "coated"\nkind = "table"\nformat = "merl"\npath = "a.binary"\n'
     'options = { cosine = "view" }',
     r"outputs\[0\]\.format: 'coated' with these options is not reciprocal"),
    ('material = "rough"\nkind = "table"\nformat = "merl"\npath = "a.binary"\n'
     'resolution = [90, 90, 90]', r"outputs\[0\]\.resolution: MERL's layout is fixed"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"\n'
     'options = { cosine = "both" }', r"outputs\[0\]\.options\.cosine: 'both' is not one of"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"\n'
     'options = { colour = 1 }', r"outputs\[0\]\.options\.colour: unknown option"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"\n'
     'precision = "half"', r"outputs\[0\]\.precision: 'half' is not one of float32, float64"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = "a.brdf4d"\n'
     'parameterization = "polar"', r"outputs\[0\]\.parameterization: 'polar' is not one of"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"', r"outputs\[0\]\.path: missing"),
    ('material = "brushed"\nkind = "table"\nformat = "merl4d"\npath = 7',
     r"outputs\[0\]\.path: expected a non-empty string"),
    ('material = "brushed"\nkind = "table"\nformat = "exr"\npath = "a.exr"',
     r"outputs\[0\]\.format: exr: a rusinkiewicz 90×180×90×180 .* needs about 9\.\d+ GB"),
    ('material = "coated"\nkind = "table"\nformat = "merl"\npath = "a.binary"\n'
     'allow_inexact_fold = "yes"', r"outputs\[0\]\.allow_inexact_fold: expected true or false"),
]


@pytest.mark.parametrize("entry,needle", BAD)
def test03_bad_entries_raise_input_error_naming_the_key(tmp_path, capsys, entry, needle):
    good = ('[[outputs]]\nmaterial = "rough"\nkind = "table"\nformat = "merl4d"\n'
            'resolution = [4, 4, 8]\npath = "out/first.brdf4d"\n')
    scene = _scene(tmp_path, good + "\n[[outputs]]\n" + entry.replace("[0]", "[1]") + "\n")
    with pytest.raises(InputError, match=needle.replace(r"\[0\]", r"\[1\]")):
        plan_outputs(scene)
    assert main(["bake", str(scene), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"brdfgen: error: {scene}: outputs[1].") or "materials." in err
    assert not (tmp_path / "out").exists()          # validated before any work


@pytest.mark.parametrize("materials,outputs,needle", [
    (MATERIALS.replace("alpha = 0.3", "alpha = -0.3"),
     '[[outputs]]\nmaterial = "rough"\nkind = "table"\nformat = "npy"\npath = "a.npy"\n',
     r"scene\.toml: materials\.rough\.layers\[0\]\.alpha: -0\.3 is out of range"),
    (MATERIALS, "", r"scene\.toml: outputs: scene\.toml lists no \[\[outputs\]\]"),
    ('outputs = 3\n' + MATERIALS, "", r"scene\.toml: outputs: must be an array of tables"),
    (MATERIALS, '[[outputs]]\nmaterial = "rough"\nkind = "table"\nformat = "npy"\npath = "a.npy"\n'
     '[[outputs]]\nmaterial = "brushed"\nkind = "table"\nformat = "npy"\npath = "./a.npy"\n',
     r"scene\.toml: outputs\[1\]\.path: .*a\.npy is also the path of outputs\[0\]"),
    (MATERIALS + "[broken", "", r"malformed TOML"),
])
def test04_bad_scene_shapes(tmp_path, materials, outputs, needle):
    with pytest.raises(InputError, match=needle):
        plan_outputs(_scene(tmp_path, outputs, materials))


LUT = ('[[outputs]]\nkind = "lut"\nlut = "dfg"\nformat = "exr"\nresolution = [16, 8]\n'
       'path = "out/dfg.exr"\n')


def test05_lut_outputs_go_to_bake_lut(tmp_path, monkeypatch):
    calls = []

    def bake_lut(name, resolution=None, samples=None, device=None, **switches):
        from brdfgen.io import Axis, Dataset
        calls.append(dict(name=name, resolution=resolution, samples=samples, **switches))
        axes = [Axis.regular("cos_theta", 0, 1, resolution[0]),
                Axis.regular("alpha", 0, 1, resolution[1])]
        return Dataset(np.ones(tuple(resolution) + (2,), np.float32), axes, ("scale", "bias"))
    monkeypatch.setattr(jobs.lut, "bake_lut", bake_lut)
    table = ('[[outputs]]\nmaterial = "rough"\nkind = "table"\nformat = "npy"\n'
             'resolution = [4, 4, 8]\npath = "out/t.npy"\n')
    plan = plan_outputs(_scene(tmp_path, LUT + table))
    assert isinstance(plan[1], TableOutput)
    bake_scene(plan_bake(load_scene(tmp_path / "scene.toml")), progress=False,
               report=lambda s: None)
    assert calls == [dict(name="dfg", resolution=[16, 8], samples=None)]
    assert read(tmp_path / "out" / "dfg.exr").channels == ("scale", "bias")
    assert (tmp_path / "out" / "t.npy").is_file()
    with pytest.raises(InputError, match=r"scene\.toml: outputs\[0\]\.sampels: unknown key "
                       r"\(did you mean 'samples'\?\); valid keys: kind, lut, format, "
                       r"resolution, samples, path, tolerance"):
        plan_outputs(_scene(tmp_path, LUT.replace('lut = "dfg"', 'lut = "dfg"\nsampels = 9')))
    with pytest.raises(InputError, match=r"scene\.toml: outputs\[0\]\.resolution: \[16, 8, 4\] "
                       r"has 3 entries; LUT 'dfg' has 2 axes"):
        plan_outputs(_scene(tmp_path, LUT.replace("[16, 8]", "[16, 8, 4]")))


def test06_example_scene_bakes(tmp_path):
    """The example scene's table outputs validate and bake (in a copy of the scene)."""
    shutil.copy(EXAMPLES / "scene.toml", tmp_path / "scene.toml")
    plan = plan_outputs(tmp_path / "scene.toml")
    tables = [o for o in plan if isinstance(o, TableOutput)]
    by_name = {o.material.name: o for o in tables}
    assert by_name["brushed_gold"].format == "merl4d"
    assert by_name["brushed_gold"].spec.shape == (32, 64, 32, 64)
    assert by_name["rough_gold"].format == "merl" and by_name["rough_gold"].material.is_isotropic
    bake_scene(plan_bake(load_scene(tmp_path / "scene.toml")), progress=False,
               report=lambda s: None)
    assert (tmp_path / "out" / "rough_gold.binary").stat().st_size == 34992012
    assert read(tmp_path / "out" / "brushed_gold.brdf4d").data.shape == (32, 64, 32, 64, 3)
