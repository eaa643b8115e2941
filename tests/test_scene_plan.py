"""Scene-driven baking (issue 8 §1): the dependency graph, identical outputs baked once,
isotropy, skip when up to date (no kernel work at all), the reasons a re-bake gives,
--force, --dry-run, and the manifest every bake writes."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from brdfgen import scene as bscene
from brdfgen.cli import main
from brdfgen.io import read
from brdfgen.manifest import data_digest
from brdfgen.scene import jobs
from brdfgen.scene import outputs as scene_outputs
from brdfgen.tables.bake import TableBake
from scene_files import materials, outputs

MATERIALS = materials("brushed", "brushed_copy", "rough")
OUTPUTS = outputs("plan")


def _scene(tmp_path, text=MATERIALS + OUTPUTS) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(text)
    return p


def _manifest(scene: Path) -> dict:
    return json.loads(scene.with_name(scene.stem + ".manifest.json").read_text())


class KernelWork(AssertionError):
    pass


def forbid_kernels(monkeypatch):
    """Make every way to OpenCL kernel work — builds, kernel retrieval, the table baker,
    the symmetry check, LUT bakes — raise, so a test proves none happens."""
    from brdfgen.cl import runtime

    def refuse(*a, **k):
        raise KernelWork("kernel work during a bake that should do none")
    for name in ("program", "build_source", "kernel", "inline_kernel"):
        monkeypatch.setattr(runtime.Runtime, name, refuse)
    monkeypatch.setattr(TableBake, "compute", refuse)
    monkeypatch.setattr(jobs, "verified_spec", refuse)
    monkeypatch.setattr(jobs, "bake_lut_dataset", refuse)


def test01_first_bake_writes_everything_and_the_manifest(tmp_path, capsys):
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.count(" baked (") == 3 and out.count(" copied from outputs[0]") == 1
    doc = _manifest(scene)
    assert doc["brdfgen_manifest"] == 1 and doc["scene"] == "scene.toml"
    entries = doc["outputs"]
    assert sorted(entries) == ["out/brushed.brdf4d", "out/brushed_copy.brdf4d",
                               "out/rough.exr", "out/rough.npy"]
    for key, e in entries.items():
        ds = read(tmp_path / key)
        assert e["data_hash"] == data_digest(ds), key
        assert e["hash_of"] == "decoded data" and e["precision"] == "float32"
        assert e["device"] and e["device_id"].startswith(e["device"])
        assert e["summary"]["R"]["max"] == pytest.approx(float(ds.data[..., 0].max()))
        assert e["tolerance"] == {"rtol": 1e-3, "atol": 1e-6}
        assert len(e["spec_hash"]) == 64 and set(e["spec_parts"]) == {
            "material", "spec", "options", "precision", "code"}
    # identical materials under two names: one bake, one copy with its own metadata
    a, b = entries["out/brushed.brdf4d"], entries["out/brushed_copy.brdf4d"]
    assert a["spec_hash"] == b["spec_hash"] and a["data_hash"] == b["data_hash"]
    assert a["source"] == "baked" and b["source"].startswith("copied from outputs[0]")
    assert read(tmp_path / "out/brushed_copy.brdf4d").meta["material"]["name"] == "brushed_copy"
    assert read(tmp_path / "out/brushed_copy.brdf4d").meta["material"]["description"]
    # the isotropic material drops phi_h although 4 sample counts were given
    assert read(tmp_path / "out/rough.npy").data.shape == (6, 6, 12, 3)
    # the same table in two formats: two bakes (the format is part of the content), equal data
    assert entries["out/rough.npy"]["spec_hash"] != entries["out/rough.exr"]["spec_hash"]
    assert np.array_equal(read(tmp_path / "out/rough.npy").data,
                          read(tmp_path / "out/rough.exr").data)


def test02_rerun_of_an_unchanged_scene_does_no_kernel_work(tmp_path, capsys, monkeypatch):
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    capsys.readouterr()
    manifest = scene.with_name("scene.manifest.json")
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in tmp_path.rglob("*")
              if p.is_file()}
    calls = []
    from brdfgen.cl import runtime
    for name in ("program", "build_source", "kernel", "inline_kernel"):
        monkeypatch.setattr(runtime.Runtime, name,
                            lambda *a, _n=name, **k: calls.append(_n) or pytest.fail(_n))
    monkeypatch.setattr(TableBake, "compute", lambda *a, **k: calls.append("compute"))
    assert main(["bake", str(scene), "--no-progress"]) == 0
    out = capsys.readouterr()
    assert calls == []
    assert out.out.count("skipped, up to date (content hash") == 4
    assert "baked 0, copied 0, skipped 4" in out.err
    after = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in tmp_path.rglob("*")
             if p.is_file()}
    assert after == before                       # not even the manifest is rewritten
    assert manifest in after


def test03_dry_run_prints_the_plan_with_reasons_and_writes_nothing(tmp_path, capsys,
                                                                    monkeypatch):
    scene = _scene(tmp_path)
    forbid_kernels(monkeypatch)
    assert main(["bake", str(scene), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("outputs[0] brushed -> out/brushed.brdf4d: bake (not baked "
                               "yet); merl4d, rusinkiewicz 6×12×6×12")
    assert lines[1] == ("outputs[1] brushed_copy -> out/brushed_copy.brdf4d: copy from "
                        "outputs[0] (not baked yet; material identical to 'brushed', same "
                        "spec); no kernel work")
    assert "outputs[2] rough -> out/rough.npy: bake (not baked yet); npy, rusinkiewicz " \
           "6×6×12 (theta_h, theta_d, phi_d), float32 (rough is isotropic: phi_h dropped)" \
           in lines[2]
    assert lines[-1] == ("plan: 3 to bake, 1 to copy, 0 up to date (about under 0.1 s); "
                         "manifest scene.manifest.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.toml"]


def test04_changes_are_rebaked_with_their_reason_the_rest_skipped(tmp_path, capsys):
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    old = _manifest(scene)["outputs"]
    capsys.readouterr()
    # change the material of one output, the resolution of another, delete a third file,
    # rewrite one cell of a fourth (through the writer: a valid file with other data)
    text = (MATERIALS + OUTPUTS).replace('ior = "Ag", alpha = 0.3', 'ior = "Ag", alpha = 0.25')
    text = text.replace("resolution = [6, 12, 6, 12]\npath = \"out/brushed_copy",
                        "resolution = [6, 12, 6, 10]\npath = \"out/brushed_copy")
    scene.write_text(text)
    (tmp_path / "out/brushed.brdf4d").unlink()
    assert main(["bake", str(scene), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert "outputs[0] brushed -> out/brushed.brdf4d: bake (file missing)" in plan
    assert "outputs[1] brushed_copy -> out/brushed_copy.brdf4d: bake (changed since the " \
           "last bake: spec)" in plan
    assert "outputs[2] rough -> out/rough.npy: bake (changed since the last bake: " \
           "material)" in plan
    assert "outputs[3] rough -> out/rough.exr: bake (changed since the last bake: " \
           "material)" in plan
    assert main(["bake", str(scene), "--no-progress"]) == 0
    new = _manifest(scene)["outputs"]
    assert new["out/brushed.brdf4d"]["data_hash"] == old["out/brushed.brdf4d"]["data_hash"]
    assert new["out/rough.npy"]["data_hash"] != old["out/rough.npy"]["data_hash"]
    assert read(tmp_path / "out/brushed_copy.brdf4d").data.shape == (6, 12, 6, 10, 3)
    capsys.readouterr()
    # a file whose data changed on disk (same content hash) is re-baked, and a touched
    # but unchanged file is skipped after re-hashing it
    from brdfgen.io import write
    ds = read(tmp_path / "out/rough.npy")
    ds.data[1, 2, 3, 0] += 1.0
    write(tmp_path / "out/rough.npy", ds)
    os.utime(tmp_path / "out/rough.exr")
    assert main(["bake", str(scene), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert "out/rough.npy: bake (file on disk differs from the manifest (data hash))" in plan
    assert "out/rough.exr: skip, up to date (content hash" in plan and "file touched, " \
        "data unchanged" in plan
    assert main(["bake", str(scene), "--no-progress", "--force"]) == 0
    out = capsys.readouterr().out
    assert out.count("baked (") == 4 and "--force" in out
    assert _manifest(scene)["outputs"]["out/rough.npy"]["data_hash"] == \
        new["out/rough.npy"]["data_hash"]


def test05_a_missing_output_is_copied_from_its_up_to_date_twin(tmp_path, capsys,
                                                                 monkeypatch):
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    first = _manifest(scene)["outputs"]["out/brushed.brdf4d"]
    (tmp_path / "out/brushed.brdf4d").unlink()       # the one that was baked
    capsys.readouterr()
    forbid_kernels(monkeypatch)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "outputs[0]: brushed -> out/brushed.brdf4d copied from outputs[1]" in out
    entry = _manifest(scene)["outputs"]["out/brushed.brdf4d"]
    assert entry["data_hash"] == first["data_hash"]
    assert entry["source"] == "copied from outputs[1] (out/brushed_copy.brdf4d)"
    ds = read(tmp_path / "out/brushed.brdf4d")
    assert ds.meta["material"]["name"] == "brushed" and "description" not in ds.meta["material"]


def test06_manifest_drops_removed_outputs_and_honours_manifest_option(tmp_path, capsys):
    scene = _scene(tmp_path)
    elsewhere = tmp_path / "ci" / "tables.json"
    elsewhere.parent.mkdir()
    assert main(["bake", str(scene), "--no-progress", "--manifest", str(elsewhere)]) == 0
    doc = json.loads(elsewhere.read_text())
    assert doc["scene"] == "../scene.toml" and "../out/rough.npy" in doc["outputs"]
    assert not scene.with_name("scene.manifest.json").exists()
    scene.write_text(MATERIALS + OUTPUTS.split("[[outputs]]\nmaterial = \"rough\"\n"
                                               "kind = \"table\"\nformat = \"exr\"")[0])
    capsys.readouterr()
    assert main(["bake", str(scene), "--no-progress", "--manifest", str(elsewhere)]) == 0
    assert "dropped from the manifest: ../out/rough.exr" in capsys.readouterr().err
    assert sorted(json.loads(elsewhere.read_text())["outputs"]) == [
        "../out/brushed.brdf4d", "../out/brushed_copy.brdf4d", "../out/rough.npy"]


def _packed(ndim, value):
    """A valid packed LUT (brdfgen.reference.lut_lookup layout): 2 nodes per axis over
    [0, 1], every value ``value``."""
    head = [float(ndim)]
    for _ in range(ndim):
        head += [2.0, 0.0, 1.0, 0.0, 1.0]
    return np.array(head + [value] * 2 ** ndim)


def test07_fgd_tables_share_one_model_lut_bake(tmp_path, capsys, monkeypatch):
    calls = []

    def packed_model_lut(name):
        calls.append(name)
        return _packed(4 if name == "fgd" else 3, 0.9)

    monkeypatch.setattr(jobs, "packed_model_lut", packed_model_lut)
    text = MATERIALS + materials("coated_cu") + """
[[outputs]]
material = "coated_cu"
kind = "table"
format = "merl4d"
resolution = [4, 8, 4, 8]
options = { energy = "fgd_tir" }
path = "out/a.brdf4d"
[[outputs]]
material = "coated_cu"
kind = "table"
format = "npy"
resolution = [4, 8, 4, 8]
options = { energy = "fgd" }
path = "out/b.npy"
[[outputs]]
material = "coated_cu"
kind = "table"
format = "npy"
resolution = [4, 8, 4, 8]
options = { energy = "fresnel" }
path = "out/c.npy"
"""
    scene = _scene(tmp_path, text)
    assert main(["bake", str(scene), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert "outputs[0] coated_cu -> out/a.brdf4d: bake (not baked yet); merl4d" in plan
    assert "needs model LUT fgd, tir" in plan and "needs model LUT fgd\n" in plan
    assert "model LUT fgd: computed once, in memory, for outputs[0], outputs[1]" in plan
    assert "model LUT tir: computed once, in memory, for outputs[0]" in plan
    assert calls == []                                     # planning computes no LUT
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert sorted(calls) == ["fgd", "tir"]                 # one bake per LUT for 2 tables
    doc = _manifest(scene)["outputs"]
    assert doc["out/a.brdf4d"]["spec_parts"]["code"] != doc["out/c.npy"]["spec_parts"]["code"]
    # a different LUT code version re-bakes the FGD tables only
    monkeypatch.setattr(scene_outputs, "_lut_code_digest", lambda: "0" * 64)
    capsys.readouterr()
    assert main(["bake", str(scene), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert "out/a.brdf4d: bake (changed since the last bake: code)" in plan
    assert "out/b.npy: bake (changed since the last bake: code)" in plan
    assert "out/c.npy: skip, up to date" in plan


def test08_python_api(tmp_path):
    scene = bscene.load_scene(_scene(tmp_path))
    plan = bscene.plan_bake(scene)
    assert [s.action for s in plan.steps] == ["bake", "copy", "bake", "bake"]
    lines = []
    res = bscene.bake_scene(plan, progress=False, report=lines.append)
    assert res.baked == ["outputs[0]", "outputs[2]", "outputs[3]"] and res.copied == ["outputs[1]"]
    assert len(lines) == 4
    again = bscene.plan_bake(bscene.load_scene(scene.path))
    assert [s.action for s in again.steps] == ["skip"] * 4
    assert all(s.hash == p.hash for s, p in zip(again.steps, plan.steps))


def test09_identical_lut_requests_are_one_bake(tmp_path, capsys, monkeypatch):
    calls = []
    real = jobs.lut.bake_lut
    monkeypatch.setattr(jobs.lut, "bake_lut",
                        lambda name, **k: calls.append(name) or real(name, **k))
    text = MATERIALS + """
[[outputs]]
kind = "lut"
lut = "dfg"
resolution = [16, 16]
path = "out/dfg.exr"

[[outputs]]
kind = "lut"
lut = "dfg"
resolution = [16, 16]
samples = 12
path = "luts/dfg_for_engine.exr"

[[outputs]]
kind = "lut"
lut = "dfg"
resolution = [16, 16]
format = "npy"
path = "out/dfg.npy"
"""
    scene = _scene(tmp_path, text)
    assert main(["bake", str(scene), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    # samples = 12 is the catalogue's default: the same resolved LUT, so a copy
    assert "outputs[1] LUT dfg -> luts/dfg_for_engine.exr: copy from outputs[0]" in plan
    assert "outputs[2] LUT dfg -> out/dfg.npy: bake (not baked yet); npy, LUT dfg 16×16" in plan
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert calls == ["dfg", "dfg"]
    doc = _manifest(scene)["outputs"]
    assert doc["out/dfg.exr"]["data_hash"] == doc["luts/dfg_for_engine.exr"]["data_hash"] == \
        data_digest(read(tmp_path / "luts/dfg_for_engine.exr"))
    assert doc["out/dfg.exr"]["recipe"] == {"kind": "lut", "lut": "dfg", "format": "exr",
                                            "resolution": [16, 16]}
    assert read(tmp_path / "out/dfg.npy").channels == ("scale", "bias")
    capsys.readouterr()
    forbid_kernels(monkeypatch)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert calls == ["dfg", "dfg"]
    assert "baked 0, copied 0, skipped 3" in capsys.readouterr().err
    # a bad LUT request is refused at validation, naming the key
    scene.write_text(text.replace('lut = "dfg"', 'lut = "dgf"', 1))
    assert main(["bake", str(scene)]) == 2
    assert "outputs[0].lut: 'dgf' is not a LUT (did you mean 'dfg'?); one of " in \
        capsys.readouterr().err
    scene.write_text(text.replace("samples = 12", "samples = 1"))
    assert main(["bake", str(scene)]) == 2
    assert "outputs[1].samples: 1 is not an integer in [2, " in capsys.readouterr().err


def test10_a_second_bake_of_the_same_scene_is_refused(tmp_path, capsys):
    """The scene lock (filelock, on .scene.toml.lock): a second bake is refused at once,
    planning needs no lock, and a bake after the first released it runs."""
    from filelock import FileLock
    scene = _scene(tmp_path)
    with FileLock(bscene.lock_path(scene)):          # as a running bake holds it
        assert main(["bake", str(scene), "--no-progress"]) == 2
        assert capsys.readouterr().err.endswith(
            f"brdfgen: error: {scene}: another brdfgen bake of this scene is running (it "
            "holds the lock .scene.toml.lock)\n")
        assert main(["bake", str(scene), "--dry-run"]) == 0       # planning needs no lock
    assert sorted(p.name for p in tmp_path.iterdir()) == [".scene.toml.lock", "scene.toml"]
    assert main(["bake", str(scene), "--no-progress"]) == 0


def test11_a_table_spec_is_built_once_and_rebuilt_only_when_a_claim_fails(tmp_path,
                                                                         monkeypatch):
    """The bake folds by the spec load_scene built once its symmetry claims hold on the
    device; a claim that fails there unfolds the table (a warning, the sizes checked again
    for the larger table)."""
    import warnings
    from brdfgen.material import BrdfgenWarning
    from brdfgen.tables import bake as tbake
    from brdfgen.tables import spec as tspec
    scene = bscene.load_scene(_scene(tmp_path))
    out = scene.outputs[0]
    assert jobs.verified_spec(out) is out.spec
    # claim every symmetry for the anisotropic, rotated brushed material
    monkeypatch.setattr(tspec, "table_symmetries", lambda m, o=None: tspec.SYMMETRIES)
    monkeypatch.setattr(tbake, "table_symmetries", lambda m, o=None: tspec.SYMMETRIES)
    scene = bscene.load_scene(_scene(tmp_path))
    out = scene.outputs[0]
    assert out.spec.is_isotropic and "isotropy" in out.spec.folds     # as claimed
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        bake = jobs.table_bake(out, None, jobs.ModelLuts(), "device")
    assert any(issubclass(w.category, BrdfgenWarning) and "the isotropy symmetry claimed"
               in str(w.message) for w in caught)
    assert "isotropy" not in bake.spec.folds and bake.spec.shape[:2] == (6, 12)
    assert bake.plan.cells_per_chunk == bake.spec.n_cells > out.plan.cells_per_chunk
