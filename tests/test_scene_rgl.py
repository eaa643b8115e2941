"""RGL .bsdf outputs of a scene (a table output with ``format = "rgl"``, brdfgen.io.rgl):
validation naming the key, the content parts a re-bake names, the file size estimate,
the data hash over every field the renderer reads, copies under another name, skips
without kernel work, and ``brdfgen verify`` (re-read, drift in a sampling field,
``--rebake`` bit-identical on the same device and precision)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from brdfgen import scene as bscene
from brdfgen.cli import main
from brdfgen.io import read, rgl, tensor_file
from brdfgen.manifest import data_digest
from brdfgen.scene import RGLOutput, SceneError
from scene_files import materials, outputs

SCENE = materials("brushed", "brushed_copy", "rough", "coated_cu") + outputs("rgl")


def _scene(folder: Path, text: str = SCENE) -> Path:
    p = folder / "scene.toml"
    p.write_text(text)
    return p


def _manifest(scene: Path) -> dict:
    return json.loads(scene.with_name(scene.stem + ".manifest.json").read_text())


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rgl_scene")
    scene = _scene(folder)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    return folder


def test_rgl_outputs_are_validated_and_sized(tmp_path):
    sc = bscene.load_scene(_scene(tmp_path))
    out = sc.outputs[0]
    assert isinstance(out, RGLOutput) and out.kind == "table" and out.format == "rgl"
    r = out.layout.resolution
    assert (r.theta_i, r.phi_i, r.grid) == (6, 4, 16) and out.layout.reduction == 2
    iso = sc.outputs[2]
    assert iso.layout.isotropic and iso.layout.resolution.phi_i == 1
    assert "isotropic" in iso.describe() and "spectral every 20 nm" in iso.describe()
    assert out.precision == "float64" and sc.outputs[3].precision == "float32"
    assert out.tolerance == {"rtol": 1e-6, "atol": 1e-9}
    assert set(bscene.content_parts(out)) == {"material", "resolution", "options",
                                              "spectral", "precision", "code"}
    # the copy has the same content; the spectral and the layered outputs another
    hashes = [bscene.content_hash(bscene.content_parts(o)) for o in sc.outputs]
    assert hashes[0] == hashes[1] and len(set(hashes)) == 3


def test_first_bake_writes_the_files_and_the_manifest(baked):
    doc = _manifest(baked / "scene.toml")["outputs"]
    assert sorted(doc) == ["out/brushed.bsdf", "out/brushed_copy.bsdf",
                           "out/coated_cu.bsdf", "out/rough.bsdf"]
    for key, e in doc.items():
        path = baked / key
        ds = read(path)
        assert e["kind"] == "table" and e["format"] == "rgl"
        assert e["data_hash"] == data_digest(ds), key
        assert e["shape"] == list(ds.data.shape)
        # the estimate is the file's size to within its text fields
        est = RGLOutput.estimated_bytes(
            bscene.output_from_recipe(e, path, "manifest"))
        assert path.stat().st_size <= est <= path.stat().st_size + (80 << 10)
        assert rgl.check_fields(ds.fields) is None
    a, b = doc["out/brushed.bsdf"], doc["out/brushed_copy.bsdf"]
    assert a["source"] == "baked" and b["source"].startswith("copied from outputs[0]")
    assert a["data_hash"] == b["data_hash"]
    copy = read(baked / "out/brushed_copy.bsdf")
    assert copy.meta["material"]["name"] == "brushed_copy"
    assert copy.meta["rgl"]["description"].startswith("brushed_copy: the same stack")
    orig = read(baked / "out/brushed.bsdf")
    for k in orig.digest_fields():
        assert np.array_equal(orig.fields[k], copy.fields[k])
    assert read(baked / "out/rough.bsdf").meta["rgl"]["form"] == "spectral"
    assert doc["out/coated_cu.bsdf"]["tolerance"] == {"rtol": 1e-3, "atol": 1e-6}


def test_data_hash_covers_the_sampling_fields_not_the_text(baked, tmp_path):
    src = baked / "out/brushed.bsdf"
    fields = tensor_file.read_tensor_file(src)
    base = data_digest(read(src))
    text = dict(fields, description=np.frombuffer(b"renamed", np.uint8).copy())
    tensor_file.write_tensor_file(tmp_path / "text.bsdf", text)
    assert data_digest(read(tmp_path / "text.bsdf")) == base
    for name in ("luminance", "vndf", "ndf", "sigma"):
        changed = dict(fields)
        changed[name] = fields[name].copy()
        changed[name].flat[5] *= 1.25
        tensor_file.write_tensor_file(tmp_path / f"{name}.bsdf", changed)
        assert data_digest(read(tmp_path / f"{name}.bsdf")) != base, name


def test_rerun_skips_without_kernel_work_and_changes_name_their_part(baked, tmp_path,
                                                                     capsys, monkeypatch):
    import shutil
    folder = tmp_path / "s"
    shutil.copytree(baked, folder)
    scene = folder / "scene.toml"
    from brdfgen.scene import bake as bake_mod
    monkeypatch.setattr(bake_mod, "rgl_fields", lambda *a, **k: pytest.fail("baked"))
    capsys.readouterr()
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert capsys.readouterr().out.count("skipped, up to date (content hash") == 4
    monkeypatch.undo()
    text = scene.read_text()
    text = text.replace("resolution = [6, 4, 16]\npath = \"out/brushed.bsdf\"",
                        "resolution = [6, 6, 16]\npath = \"out/brushed.bsdf\"")
    text = text.replace("wavelength_step = 20", "wavelength_step = 10")
    text = text.replace('precision = "float32"\npath = "out/coated_cu.bsdf"',
                        'precision = "float32"\noptions = { s_mode = "normal" }\n'
                        'path = "out/coated_cu.bsdf"')
    scene.write_text(text)
    assert main(["bake", str(scene), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert "outputs[0] brushed -> out/brushed.bsdf: bake (changed since the last bake: " \
           "resolution)" in plan
    assert "outputs[1] brushed_copy -> out/brushed_copy.bsdf: skip" in plan
    assert "outputs[2] rough -> out/rough.bsdf: bake (changed since the last bake: " \
           "spectral)" in plan
    assert "outputs[3] coated_cu -> out/coated_cu.bsdf: bake (changed since the last " \
           "bake: options)" in plan


def test_verify_rereads_finds_a_changed_sampling_field_and_rebakes_bit_identically(
        baked, tmp_path, capsys):
    import shutil
    folder = tmp_path / "v"
    shutil.copytree(baked, folder)
    manifest = folder / "scene.manifest.json"
    capsys.readouterr()
    assert main(["verify", str(manifest)]) == 0
    assert capsys.readouterr().out.count("matches") == 4
    assert main(["verify", "--rebake", str(manifest)]) == 0
    assert capsys.readouterr().out.count("re-bake bit-identical to the manifest") == 4
    path = folder / "out/brushed.bsdf"
    fields = tensor_file.read_tensor_file(path)
    fields["luminance"] = fields["luminance"].copy()
    fields["luminance"][1, 2, 3, 4] *= 1.5
    tensor_file.write_tensor_file(path, fields)
    assert main(["verify", str(manifest)]) == 1
    out = capsys.readouterr().out
    assert "FAIL out/brushed.bsdf" in out and "field luminance: 1 of" in out
    assert "worst at index [1, 2, 3, 4]" in out


@pytest.mark.parametrize("extra, key, text", [
    ('parameterization = "spherical"', "outputs[0].parameterization", "unknown key"),
    ("resolution = [6, 4]", "outputs[0].resolution", "[theta_i, phi_i, grid]"),
    ("resolution = [6, 4, 2]", "outputs[0].resolution[2]", "grid must be in [4, 512]"),
    ("spectral = 1", "outputs[0].spectral", "true or false"),
    ("spectral = true\nwavelength_step = 7", "outputs[0].wavelength_step", "7"),
    ('ndf = "modle"', "outputs[0].ndf", "did you mean 'model'"),
    ("reduction = 4", "outputs[0].reduction", "not one of 1, 2"),
    ('precision = "half"', "outputs[0].precision", "float32, float64"),
])
def test_bad_rgl_entries_name_the_key(tmp_path, extra, key, text):
    entry = ('[[outputs]]\nmaterial = "brushed"\nkind = "table"\nformat = "rgl"\n'
             f'path = "out/b.bsdf"\n{extra}\n')
    if "resolution" not in extra:
        entry += "resolution = [4, 4, 8]\n"
    with pytest.raises(SceneError) as exc:
        bscene.load_scene(_scene(tmp_path, materials("brushed") + entry))
    assert exc.value.parameter == key and text in str(exc.value)
    assert not (tmp_path / "out").exists()


def test_layered_model_ndf_memory_and_extension_are_refused(tmp_path):
    def load(extra, mat="coated_cu", path="out/c.bsdf", **kw):
        entry = (f'[[outputs]]\nmaterial = "{mat}"\nkind = "table"\nformat = "rgl"\n'
                 f'path = "{path}"\n{extra}\n')
        return bscene.load_scene(_scene(tmp_path, materials(mat) + entry), **kw)
    with pytest.raises(SceneError) as exc:
        load('ndf = "model"\nresolution = [4, 4, 8]')
    assert exc.value.parameter == "outputs[0].ndf" and "layered recursion" in str(exc.value)
    with pytest.raises(SceneError) as exc:
        load("resolution = [64, 128, 256]", memory_limit=1 << 30)
    assert exc.value.parameter == "outputs[0].resolution" and "in memory" in str(exc.value)
    with pytest.raises(SceneError) as exc:
        load("resolution = [4, 4, 8]", path="out/c.brdf4d")
    assert exc.value.parameter == "outputs[0].path" and ".bsdf" in str(exc.value)


def test_a_truncated_file_is_changed_on_disk_and_its_shape_comes_from_the_header(
        baked, tmp_path, capsys):
    import shutil

    from brdfgen.tables.fingerprint import UnreadableOutput, readable_shape
    assert readable_shape(baked / "out/rough.bsdf") == read(baked / "out/rough.bsdf").data.shape
    folder = tmp_path / "t"
    shutil.copytree(baked, folder)
    path = folder / "out/brushed.bsdf"
    path.write_bytes(path.read_bytes()[:-1000])
    with pytest.raises(UnreadableOutput, match="truncated"):
        readable_shape(path)
    capsys.readouterr()
    # its twin under another name is up to date: the file is copied back from it
    assert main(["bake", str(folder / "scene.toml"), "--dry-run"]) == 0
    assert "outputs[0] brushed -> out/brushed.bsdf: copy from outputs[1] (changed on " \
           "disk: file unreadable" in capsys.readouterr().out
    assert main(["bake", str(folder / "scene.toml"), "--no-progress"]) == 0
    back = read(path)
    assert back.meta["material"]["name"] == "brushed"
    assert data_digest(back) == _manifest(folder / "scene.toml")["outputs"][
        "out/brushed.bsdf"]["data_hash"] == data_digest(read(baked / "out/brushed.bsdf"))
