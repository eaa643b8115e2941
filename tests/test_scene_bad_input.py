"""Bad scene input (issue 8 §4, docs/design.md §7): every class of mistake gets one message
naming the file, the key and the allowed values, exit status 2, and leaves the disk as it
was — checked against a folder holding a previous bake (outputs, sidecars, manifest), by
listing, bytes and modification times."""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
from pathlib import Path

import pytest

from brdfgen.cli import main
from brdfgen.scene import plan as scene_plan
from scene_files import materials, outputs

MATERIALS = materials("brushed", "coated")
GOOD = outputs("bad_input")


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """A folder after a good bake: scene, two outputs with a sidecar, manifest."""
    d = tmp_path_factory.mktemp("baked")
    (d / "scene.toml").write_text(MATERIALS + GOOD)
    assert main(["bake", str(d / "scene.toml"), "--no-progress"]) == 0
    return d


def snapshot(root: Path) -> dict:
    """Every file and folder under root: bytes (files) and mtime."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.lstat()
        out[p.relative_to(root).as_posix()] = (p.read_bytes() if p.is_file() else None,
                                               st.st_mtime_ns, st.st_mode)
    return out


def run_bad(folder: Path, text: str, *args) -> str:
    """Write the scene, run ``brdfgen bake`` on it; assert exit 2 and an unchanged disk;
    return the one-line error (after 'brdfgen: error: ')."""
    scene = folder / "scene.toml"
    scene.write_text(text)
    before = snapshot(folder)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["bake", str(scene), "--no-progress", *args])
    assert rc == 2, err.getvalue()
    assert snapshot(folder) == before
    text = err.getvalue()
    assert text.startswith(f"brdfgen: error: {scene}: "), text
    return text[len("brdfgen: error: "):].strip()


@pytest.fixture
def folder(baked, tmp_path):
    d = tmp_path / "scene"
    shutil.copytree(baked, d)
    return d


def _out(**kw) -> str:
    entry = {"material": '"brushed"', "kind": '"table"', "format": '"merl4d"',
             "resolution": "[4, 8, 4, 8]", "path": '"out/third.brdf4d"'}
    entry.update(kw)
    return "\n[[outputs]]\n" + "\n".join(f"{k} = {v}" for k, v in entry.items() if v is not None)


def _line(text: str, line: str, k: int = 0) -> int:
    """The 1-based number of the (k+1)-th line of ``text`` equal to ``line``."""
    return [i for i, ln in enumerate(text.splitlines(), 1) if ln == line][k]


_TOML = MATERIALS + GOOD + "\n[[outputs]]\nmaterial = brushed\n"
_KIND_LUT = 'kind = "lut"'
_DUPLICATE = MATERIALS + GOOD.replace('kind = "table"\nformat = "merl4d"',
                                      'kind = "table"\nkind = "lut"', 1)

CASES = {
    # malformed TOML: line and column, the line quoted
    "toml": (_TOML, rf"line {_line(_TOML, 'material = brushed')}, column 12: malformed TOML: "
             r"Invalid value\n    material = brushed\n               \^"),
    "toml-duplicate": (_DUPLICATE, rf"line {_line(_DUPLICATE, _KIND_LUT)}, column \d+: "
                       r"malformed TOML: Cannot overwrite a value"),
    # unknown keys, the nearest valid one suggested
    "top-key": ("[material.gold]\nlayers = []\n" + MATERIALS + GOOD,
                r"material: unknown key \(did you mean 'materials'\?\); valid keys: "
                r"materials, outputs"),
    "output-key": (MATERIALS + GOOD + _out(resolutoin="[4, 8, 4, 8]"),
                   r"outputs\[2\]\.resolutoin: unknown key \(did you mean 'resolution'\?\)"),
    "layer-key": (MATERIALS.replace("rotation_deg = 10", "rotation = 10") + GOOD,
                  r"materials\.brushed\.layers\[0\]\.rotation: unknown key \(did you mean "
                  r"'rotation_deg'\?\); valid keys: type, ior, k, alpha, rotation_deg"),
    "material-key": (MATERIALS.replace("[materials.brushed]\nlayers",
                                       "[materials.brushed]\nlayer = 1\nlayers") + GOOD,
                     r"materials\.brushed\.layer: unknown key \(did you mean 'layers'\?\)"),
    "tolerance-key": (MATERIALS + GOOD + _out(tolerance="{ rtl = 1e-3 }"),
                      r"outputs\[2\]\.tolerance\.rtl: unknown key \(did you mean 'rtol'\?\); "
                      r"valid keys: rtol, atol"),
    "material-name": (MATERIALS + GOOD + _out(material='"brushd"'),
                      r"outputs\[2\]\.material: no material 'brushd' in the scene \(did you "
                      r"mean 'brushed'\?\) \(it has: brushed, coated\)"),
    "format-name": (MATERIALS + GOOD + _out(format='"merl4"'),
                    r"outputs\[2\]\.format: 'merl4' is not one of merl, merl4d, exr, npy, rgl "
                    r"\(did you mean 'merl4d'\?\)"),
    # wrong types
    "type-ior": (MATERIALS.replace("ior = 1.5", 'ior = "1.5"') + GOOD,
                 r"materials\.coated\.layers\[0\]\.ior: expected a number, got str '1\.5'"),
    "type-resolution": (MATERIALS + GOOD + _out(resolution='"90"'),
                        r"outputs\[2\]\.resolution: expected a list of sample counts, got '90'"),
    "type-count": (MATERIALS + GOOD + _out(resolution="[4, 8.5, 4, 8]"),
                   r"outputs\[2\]\.resolution\[1\]: sample counts must be integers >= 1, got 8\.5"),
    "type-options": (MATERIALS + GOOD + _out(options="3"),
                     r"outputs\[2\]\.options: expected a table of model options"),
    "type-precision": (MATERIALS + GOOD + _out(precision="64"),
                       r"outputs\[2\]\.precision: expected a non-empty string, got 64; one of "
                       r"float32, float64"),
    "type-layers": (MATERIALS.replace("[materials.brushed]\nlayers = [",
                                      "[materials.brushed]\nlayers = [3, ") + GOOD,
                    r"materials\.brushed\.layers\[0\]: each layer must be a table/dict, got int"),
    # NaN and infinity
    "nan-alpha": (MATERIALS.replace("alpha = [0.35, 0.08]", "alpha = [nan, 0.08]") + GOOD,
                  r"materials\.brushed\.layers\[0\]\.alpha\[0\]: must be finite, got nan"),
    "inf-thickness": (MATERIALS.replace("thickness = 0.5", "thickness = inf") + GOOD,
                      r"materials\.coated\.layers\[1\]\.thickness: must be finite, got inf"),
    "inf-count": (MATERIALS + GOOD + _out(resolution="[4, inf, 4, 8]"),
                  r"outputs\[2\]\.resolution\[1\]: sample counts must be integers >= 1, got inf"),
    "nan-tolerance": (MATERIALS + GOOD + _out(tolerance="{ rtol = nan }"),
                      r"outputs\[2\]\.tolerance\.rtol: must be finite and >= 0, got nan"),
    # negative and out of range
    "negative-alpha": (MATERIALS.replace("alpha = 0.05", "alpha = -0.05") + GOOD,
                       r"materials\.coated\.layers\[0\]\.alpha: -0\.05 is out of range: must be "
                       r">= 0\.0 and <= 1\.0"),
    "alpha-above-1": (MATERIALS.replace("alpha = [0.35, 0.08]", "alpha = [0.35, 1.5]") + GOOD,
                      r"materials\.brushed\.layers\[0\]\.alpha\[1\]: 1\.5 is out of range: must be "
                      r"<= 1\.0 and >= 0\.0"),
    "negative-sigma": (MATERIALS.replace("sigma_a = [0.2, 0.5, 1.0]", "sigma_a = [0.2, -0.5, 1]")
                       + GOOD, r"materials\.coated\.layers\[1\]\.sigma_a\[1\]: -0\.5 is out of "
                       r"range: must be >= 0\.0"),
    "zero-ior": (MATERIALS.replace("ior = 1.5", "ior = 0") + GOOD,
                 r"materials\.coated\.layers\[0\]\.ior: 0\.0 is out of range: must be > 0\.0"),
    "zero-count": (MATERIALS + GOOD + _out(resolution="[4, 0, 4, 8]"),
                   r"outputs\[2\]\.resolution\[1\]: sample counts must be integers >= 1, got 0"),
    "negative-tolerance": (MATERIALS + GOOD + _out(tolerance="{ atol = -1 }"),
                           r"outputs\[2\]\.tolerance\.atol: must be finite and >= 0, got -1"),
    # a conductor above another layer
    "conductor-on-top": (MATERIALS.replace(
        '{ type = "dielectric", ior = 1.5, alpha = 0.05 },',
        '{ type = "conductor", ior = "Cu", alpha = 0.05 },\n  '
        '{ type = "dielectric", ior = 1.5, alpha = 0.05 },') + GOOD,
        r"materials\.coated\.layers\[0\]: a conductor must be the last layer"),
    # memory: an OpenEXR table is assembled whole in memory
    "memory": (MATERIALS + GOOD + _out(format='"exr"', resolution="[90, 180, 90, 180]",
                                       path='"out/big.exr"'),
               r"outputs\[2\]\.format: exr: a rusinkiewicz 90×180×90×180 .* needs about "
               r"9\.\d+ GB in memory .* over the 1\.07 GB limit; use format 'merl4d'"),
    # paths
    "absolute": (MATERIALS + GOOD + _out(path='"/tmp/brdfgen-elsewhere.brdf4d"'),
                 r"outputs\[2\]\.path: '/tmp/brdfgen-elsewhere\.brdf4d' is an absolute path; "
                 r"outputs go inside the output folder"),
    "dotdot": (MATERIALS + GOOD + _out(path='"out/../../escape.brdf4d"'),
               r"outputs\[2\]\.path: 'out/\.\./\.\./escape\.brdf4d' resolves to .*escape\.brdf4d, "
               r"outside the output folder"),
    "extension": (MATERIALS + GOOD + _out(path='"out/third.exr"'),
                  r"outputs\[2\]\.path: 'out/third\.exr' does not end in the merl4d extension "
                  r"\(\.brdf4d, \.merl4d\)"),
    "folder": (MATERIALS + GOOD + _out(path='"out/"'),
               r"outputs\[2\]\.path: 'out/' names a folder"),
    "parent-is-file": (MATERIALS + GOOD + _out(path='"scene.toml/x.brdf4d"'),
                       r"outputs\[2\]\.path: cannot create .*scene\.toml: .*scene\.toml is a "
                       r"file, not a folder"),
    "duplicate-path": (MATERIALS + GOOD + _out(path='"./out/brushed.brdf4d"'),
                       r"outputs\[2\]\.path: .*out/brushed\.brdf4d is also the path of outputs\[0\]"),
    # other shapes
    "no-outputs": (MATERIALS, r"outputs: scene\.toml lists no \[\[outputs\]\]"),
    "kind": (MATERIALS + GOOD + _out(kind='"image"'),
             r"outputs\[2\]\.kind: 'image' is not one of table, lut"),
    "merl-aniso": (MATERIALS + GOOD + _out(format='"merl"', path='"out/g.binary"'),
                   r"outputs\[2\]\.format: merl holds isotropic tables only"),
    "option-value": (MATERIALS + GOOD + _out(options='{ energy = "exact" }'),
                     r"outputs\[2\]\.options\.energy: 'exact' is not one of fresnel, fgd, "
                     r"fgd_tir"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test01_bad_input_is_named_and_touches_nothing(folder, case):
    text, pattern = CASES[case]
    message = run_bad(folder, text)
    assert re.search(pattern, message), message


def test02_a_bad_unused_material_is_refused_too(folder):
    """The whole scene is validated, not just what the outputs use."""
    text = MATERIALS + "[materials.spare]\nlayers = [{ type = \"dielectric\", ior = -1 }]\n" + GOOD
    assert re.search(r"materials\.spare\.layers\[0\]\.ior: -1\.0 is out of range",
                     run_bad(folder, text))


def test03_output_that_would_not_fit_on_disk(folder, monkeypatch):
    free = 50 << 20
    monkeypatch.setattr(scene_plan, "_free_bytes", lambda p: free)
    text = MATERIALS + GOOD + _out(resolution="[64, 128, 64, 64]", precision='"float64"')
    msg = run_bad(folder, text)
    assert re.search(r"outputs\[2\]\.resolution: the output out/third\.brdf4d \(merl4d, "
                     r"rusinkiewicz 64×128×64×64 .* float64\) would take about 768\.\d MiB on "
                     r"disk, more than the 50\.0 MiB free on the file system of ", msg), msg
    # each fits, together they do not
    monkeypatch.setattr(scene_plan, "_free_bytes", lambda p: 60 << 20)
    text = MATERIALS + GOOD + _out(resolution="[32, 64, 32, 64]") + \
        _out(resolution="[32, 64, 32, 60]", path='"out/fourth.brdf4d"')
    msg = run_bad(folder, text)
    assert re.search(r"scene\.toml: outputs: the outputs to bake would take about 93\.\d MiB "
                     r"together \(outputs\[2\] 48\.\d MiB, outputs\[3\] 45\.\d MiB, …\), more "
                     r"than the 60\.0 MiB free on the file system of ", msg), msg


def test04_memory_limit_option_and_chunk_budget(folder):
    text = MATERIALS + GOOD + _out(format='"exr"', resolution="[16, 32, 16, 32]",
                                   path='"out/mid.exr"')
    msg = run_bad(folder, text, "--memory-limit-mb", "8", "--chunk-mb", "1")
    assert re.search(r"outputs\[2\]\.format: exr: a rusinkiewicz 16×32×16×32 .* needs about "
                     r"9\.4 MB in memory .*over the 8\.4 MB limit", msg), msg
    err = io.StringIO()
    before = snapshot(folder)
    with contextlib.redirect_stderr(err):
        assert main(["bake", str(folder / "scene.toml"), "--chunk-mb", "64",
                     "--memory-limit-mb", "32"]) == 2
    assert "brdfgen: error: --chunk-mb: 64 MiB exceeds --memory-limit-mb 32 MiB" in err.getvalue()
    assert snapshot(folder) == before


def test05_outside_paths_are_accepted_with_an_explicit_allowance(folder, tmp_path, capsys):
    text = MATERIALS + GOOD + _out(path='"../side/third.brdf4d"')
    assert "outside the output folder" in run_bad(folder, text)
    capsys.readouterr()
    assert main(["bake", str(folder / "scene.toml"), "--no-progress", "--allow-outside"]) == 0
    assert (tmp_path / "side" / "third.brdf4d").is_file()
    # --out-dir moves the root: relative paths start there and must stay inside it
    other = tmp_path / "elsewhere"
    (folder / "scene.toml").write_text(MATERIALS + GOOD)
    assert main(["bake", str(folder / "scene.toml"), "--no-progress", "--out-dir", str(other),
                 "--manifest", str(other / "m.json")]) == 0
    assert (other / "out" / "brushed.brdf4d").is_file() and (other / "m.json").is_file()
    (folder / "scene.toml").write_text(MATERIALS + GOOD + _out(path='"../x.brdf4d"'))
    capsys.readouterr()
    assert main(["bake", str(folder / "scene.toml"), "--out-dir", str(other)]) == 2
    assert f"outside the output folder {other}" in capsys.readouterr().err


def test06_unwritable_folder(folder, monkeypatch):
    ro = folder / "ro"
    ro.mkdir()
    if os.geteuid() == 0:
        # root writes through permission bits: let access() answer as for another user
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, mode, **k: False if Path(p) == ro
                            else real(p, mode, **k))
    os.chmod(ro, 0o555)
    try:
        msg = run_bad(folder, MATERIALS + GOOD + _out(path='"ro/sub/x.brdf4d"'))
        assert re.search(r"outputs\[2\]\.path: .*/ro is not writable \(permission denied\); "
                         r"cannot write the output .*ro/sub/x\.brdf4d", msg), msg
    finally:
        os.chmod(ro, 0o755)


def test07_unwritable_manifest_and_corrupt_manifest(folder, capsys):
    msg = run_bad(folder, MATERIALS + GOOD, "--manifest", str(folder / "scene.toml" / "m.json"))
    assert re.search(r"--manifest: cannot create .*scene\.toml: .* is a file, not a folder", msg)
    manifest = folder / "scene.manifest.json"
    manifest.write_text("{ not json")
    capsys.readouterr()
    before = snapshot(folder)
    assert main(["bake", str(folder / "scene.toml"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"brdfgen: error: .*scene\.manifest\.json: not a JSON manifest: .*; move it "
                     r"away or pass --force to rebuild it", err), err
    assert snapshot(folder) == before
    assert main(["bake", str(folder / "scene.toml"), "--no-progress", "--force"]) == 0
    assert '"brdfgen_manifest": 1' in manifest.read_text()


def test08_missing_and_unreadable_scene_files(tmp_path, capsys):
    assert main(["bake", str(tmp_path / "nope.toml")]) == 2
    assert capsys.readouterr().err == f"brdfgen: error: {tmp_path / 'nope.toml'}: scene file " \
                                      "not found\n"
    assert main(["bake", str(tmp_path)]) == 2
    assert "is a folder, not a scene file" in capsys.readouterr().err
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe[materials]")
    assert main(["bake", str(tmp_path / "bin.toml")]) == 2
    assert "bin.toml: not UTF-8 text" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin.toml"]
