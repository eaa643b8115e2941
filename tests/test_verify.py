"""``brdfgen verify MANIFEST`` (issue 8 §2, docs/design.md §6): passes on an unchanged bake,
fails with a diff naming the output and the cell when one value of one file changed,
re-bakes bit-identically on the same device and precision, compares within the declared
tolerance across devices, and runs from the manifest alone (the CI case)."""

from __future__ import annotations

import json
import math
import re
import shutil

import numpy as np
import pytest

from brdfgen import scene as bscene
from brdfgen.cli import main
from brdfgen.io import read, write
from brdfgen.io import merl4d
from brdfgen.manifest import data_digest, write_manifest
from scene_files import scene

SCENE = scene("verify", "brushed", "coated")


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    d = tmp_path_factory.mktemp("verify")
    (d / "scene.toml").write_text(SCENE)
    assert main(["bake", str(d / "scene.toml"), "--no-progress"]) == 0
    return d


@pytest.fixture
def folder(baked, tmp_path):
    d = tmp_path / "v"
    shutil.copytree(baked, d)
    return d


def verify(capsys, folder, *args):
    capsys.readouterr()
    rc = main(["verify", str(folder / "scene.manifest.json"), "--no-progress", *args])
    return rc, capsys.readouterr().out


def test01_unchanged_bake_passes(folder, capsys):
    rc, out = verify(capsys, folder)
    assert rc == 0, out
    lines = out.splitlines()
    assert lines[0].startswith("ok   out/brushed.brdf4d (outputs[0], brushed): data hash ")
    assert lines[0].endswith("… matches")
    assert sum(ln.startswith("ok   ") for ln in lines) == 3
    assert lines[-1] == "verify: all 3 output(s) match"


def test02_one_altered_cell_fails_with_a_diff_naming_output_and_cell(folder, capsys):
    # flip one float32 in the data section of the merl4d file: plane G, cell (2, 5, 3, 7)
    path = folder / "out/brushed.brdf4d"
    ds = read(path)
    raw = bytearray(path.read_bytes())
    h = merl4d.header_length(bytes(raw[:32]))
    shape = ds.data.shape[:-1]
    flat = np.ravel_multi_index((2, 5, 3, 7), shape)
    off = h + (1 * int(np.prod(shape)) + flat) * 4
    old = np.frombuffer(bytes(raw[off:off + 4]), "<f4")[0]
    new = np.float32(old * 1.5 + 0.25)
    raw[off:off + 4] = new.tobytes()
    path.write_bytes(bytes(raw))
    rc, out = verify(capsys, folder)
    assert rc == 1, out
    fail = [ln for ln in out.splitlines() if ln.startswith("FAIL")]
    assert len(fail) == 1 and fail[0].startswith("FAIL out/brushed.brdf4d (outputs[0], "
                                                 "brushed): file's data hash ")
    a = ds.axes
    cell = (f"theta_h[2]={math.degrees(a[0].values[2]):.6g}°, "
            f"phi_h[5]={math.degrees(a[1].values[5]):.6g}°, "
            f"theta_d[3]={math.degrees(a[2].values[3]):.6g}°, "
            f"phi_d[7]={math.degrees(a[3].values[7]):.6g}°, channel G")
    assert (f"against a re-bake (which reproduces the manifest): 1 of {ds.data.size} values "
            f"differ (tolerance rtol=0, atol=0); worst at {cell}: expected {old:.9g}, got "
            f"{new:.9g}") in out, out
    assert re.search(r"summary statistics differ: G (max|mean) ", out), out
    assert out.splitlines()[-1] == "verify: 1 of 3 output(s) drifted: out/brushed.brdf4d"
    # without locating: the hash mismatch alone, no re-bake
    rc, out = verify(capsys, folder, "--no-locate")
    assert rc == 1 and "against a re-bake" not in out


def test03_a_cell_rewritten_through_the_writer_is_found_too(folder, capsys):
    path = folder / "out/coated.npy"
    ds = read(path)
    ds.data[4, 1, 9, 2] = ds.data[4, 1, 9, 2] + 0.5
    write(path, ds)                                   # valid file, sidecar updated
    rc, out = verify(capsys, folder)
    assert rc == 1
    assert "FAIL out/coated.npy (outputs[1], coated)" in out
    assert re.search(r"worst at theta_h\[4\]=[\d.]+°, theta_d\[1\]=[\d.]+°, phi_d\[9\]=[\d.]+°, "
                     r"channel B: expected [\d.e-]+, got [\d.e-]+ \(\|Δ\| = 0\.5", out), out


def test04_missing_file_and_rebake(folder, capsys):
    (folder / "out/coated.exr").unlink()
    rc, out = verify(capsys, folder)
    assert rc == 1 and "FAIL out/coated.exr (outputs[2], coated): file missing" in out
    # --rebake on the unchanged files: bit-identical on this device and precision; with the
    # outputs gone (a CI job holding only the manifest) it compares against the manifest
    rc, out = verify(capsys, folder, "--rebake")
    assert rc == 0, out
    assert out.count("re-bake bit-identical to the manifest") == 3
    shutil.rmtree(folder / "out")
    rc, out = verify(capsys, folder, "--rebake", "--keep", str(folder / "rebaked"))
    assert rc == 0, out
    assert len(list((folder / "rebaked").glob("*.brdf4d"))) == 1


def test05_rebake_catches_drift_in_the_code(folder, capsys):
    """A manifest from the same device whose recorded data no longer matches what the
    code bakes: --rebake fails, naming the cell (exact: same device and precision)."""
    m = folder / "scene.manifest.json"
    doc = json.loads(m.read_text())
    path = folder / "out/coated.npy"
    ds = read(path)
    ds.data[0, 0, 0, 0] += 1e-3
    write(path, ds)
    doc["outputs"]["out/coated.npy"]["data_hash"] = data_digest(read(path))
    write_manifest(m, doc)
    rc, out = verify(capsys, folder, "--rebake")
    assert rc == 1
    assert re.search(r"FAIL out/coated\.npy .*re-bake differs \(same device and precision: "
                     r"bit-identical output expected\): 1 of \d+ values differ .* worst at "
                     r"theta_h\[0\]=[\d.]+°, theta_d\[0\]=[\d.]+°, phi_d\[0\]=[\d.]+°, channel R",
                     out), out


def test06_other_device_is_compared_within_tolerance(folder, capsys):
    """The manifest says another device: a re-bake here is compared with the file within
    the output's tolerance (scene: rtol 0.05, atol 1e-4) instead of bit for bit."""
    m = folder / "scene.manifest.json"
    doc = json.loads(m.read_text())
    for e in doc["outputs"].values():
        e["device_id"] = "Some GPU | OpenCL 3.0 | driver 1"
    path = folder / "out/coated.npy"
    ds = read(path)
    i = np.unravel_index(np.argmax(ds.data[..., 1]), ds.data.shape[:-1])
    ds.data[i + (1,)] *= 1.02                          # 2 %: inside rtol 0.05
    write(path, ds)
    doc["outputs"]["out/coated.npy"]["data_hash"] = data_digest(read(path))
    write_manifest(m, doc)
    rc, out = verify(capsys, folder, "--rebake")
    assert rc == 0, out
    assert "ok   out/coated.npy (outputs[1], coated): re-bake vs the file from device 'Some " \
           "GPU | OpenCL 3.0 | driver 1' / float32: identical within tolerance" in out
    ds.data[i + (1,)] *= 1.1                           # now ~12 %: outside
    write(path, ds)
    doc["outputs"]["out/coated.npy"]["data_hash"] = data_digest(read(path))
    write_manifest(m, doc)
    rc, out = verify(capsys, folder, "--rebake")
    assert rc == 1
    assert re.search(r"FAIL out/coated\.npy .* 1 of \d+ values differ \(tolerance rtol=0\.05, "
                     r"atol=0\.0001\); worst at .*channel G", out), out
    rc, out = verify(capsys, folder, "--rebake", "--rtol", "0.2")
    assert rc == 0, out
    # the file gone: the statistics are all that is left to compare
    path.unlink()
    rc, out = verify(capsys, folder, "--rebake", "--rtol", "0.2")
    assert rc == 0 and "re-bake vs the manifest's statistics from device" in out and \
        "(file not at hand): summary statistics agree" in out


def test07_bad_manifests_exit_2(tmp_path, capsys):
    assert main(["verify", str(tmp_path / "none.json")]) == 2
    assert "none.json: manifest not found" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("[1, 2")
    assert main(["verify", str(tmp_path / "bad.json")]) == 2
    assert "bad.json: not a JSON manifest" in capsys.readouterr().err
    (tmp_path / "other.json").write_text('{"outputs": {}}')
    assert main(["verify", str(tmp_path / "other.json")]) == 2
    assert "not a brdfgen manifest" in capsys.readouterr().err
    assert main(["verify", str(tmp_path / "other.json"), "--rtol", "-1"]) == 2
    assert "--rtol: must be a number >= 0" in capsys.readouterr().err


def test08_python_api(folder):
    lines = []
    res = bscene.verify_manifest(folder / "scene.manifest.json", report=lines.append)
    assert res.ok and set(res.outputs) == {"out/brushed.brdf4d", "out/coated.npy",
                                           "out/coated.exr"}
    assert all(ok for ok, _ in res.outputs.values()) and len(lines) == 3
