"""Safe writes and interruptions at the scene level (issue 8 §3): a ``brdfgen bake`` killed
with SIGKILL (or interrupted with Ctrl-C) leaves every output absent, the old version or the
complete new one — never a truncated file under a final name — and a valid manifest; the
next run resumes the table from its journalled chunks and ends with the data hashes of an
uninterrupted bake."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path


from brdfgen.cli import main
from brdfgen.io import read
from brdfgen.io.atomic import TEMP_PREFIX
from brdfgen.manifest import data_digest
from scene_files import materials

ROOT = Path(__file__).resolve().parent.parent

MATERIALS = materials("rough", "brushed", "coated_cu")


def _out(material, fmt, res, path):
    return (f'\n[[outputs]]\nmaterial = "{material}"\nkind = "table"\nformat = "{fmt}"\n'
            f'resolution = {res}\npath = "{path}"\n')


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


#: ``brdfgen bake`` with a table writer slowed down and journalling every chunk, so a test
#: can interrupt it after a known number of chunks.
SLOW_BAKE = r"""
import sys, time
from brdfgen.tables import bake as tbake
real = tbake.TableBake.write
def slow(bake, start, planes, **kw):
    lease = real(bake, start, planes, **kw)
    bake.sync()
    print("chunk", start, flush=True)
    time.sleep(0.15)
    return lease
tbake.TableBake.write = slow
from brdfgen.cli import main
sys.exit(main(["bake", sys.argv[1], "--no-progress", "--chunk-mb", sys.argv[2]]))
"""


def _run_until_chunks(scene: Path, chunk_mb: str, chunks: int, sig) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", SLOW_BAKE, str(scene), chunk_mb],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())
    try:
        seen = 0
        deadline = time.monotonic() + 120
        while seen < chunks and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            seen += line.startswith("chunk")
        assert seen == chunks, proc.stderr.read()
        os.kill(proc.pid, sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    return proc


def _files(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*")
            if p.is_file()}


def _temps(folder: Path) -> list:
    return sorted(p.name for p in folder.rglob(TEMP_PREFIX + "*"))


def test01_sigkill_mid_table_keeps_old_versions_and_the_rerun_resumes(tmp_path, capsys):
    v1 = MATERIALS + _out("rough", "npy", "[4, 4, 8]", "out/a.npy") + \
        _out("brushed", "merl4d", "[16, 32, 16, 32]", "out/b.brdf4d") + \
        _out("coated_cu", "merl4d", "[8, 16, 8, 16]", "out/c.brdf4d")
    scene = tmp_path / "scene.toml"
    scene.write_text(v1)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    old = _files(tmp_path)
    v2 = v1.replace("alpha = [0.35, 0.08]", "alpha = [0.3, 0.08]").replace(
        "alpha = [0.3, 0.1]", "alpha = [0.25, 0.1]")
    scene.write_text(v2)
    old["scene.toml"] = v2.encode()
    # 0.05 MiB of chunk buffers: about a thousand cells per chunk, 240 chunks for b
    proc = _run_until_chunks(scene, "0.05", 3, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    now = _files(tmp_path)
    temps = [k for k in now if Path(k).name.startswith(TEMP_PREFIX)]
    assert sorted(Path(k).name.split(".")[0:3] for k in temps) == [
        ["", "brdfgen-tmp-b", "brdf4d"]] * 2                 # the .part and its journal
    assert {k: v for k, v in now.items() if k not in temps} == old   # old versions, old manifest
    for k in ("out/a.npy", "out/b.brdf4d", "out/c.brdf4d"):
        read(tmp_path / k)                                    # complete, readable
    journal = [k for k in temps if k.endswith(".journal")][0]
    ranges = (tmp_path / journal).read_text().splitlines()[1:]
    assert len(ranges) >= 3
    # the next run finishes the work, resuming b from its journalled chunks
    capsys.readouterr()
    assert main(["bake", str(scene), "--no-progress", "--chunk-mb", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "outputs[0]: out/a.npy skipped, up to date" in out
    entry = json.loads((tmp_path / "scene.manifest.json").read_text())["outputs"]
    resumed = entry["out/b.brdf4d"]["local"]["resumed_cells"]
    journalled = sum(int(e) - int(s) for s, e in (r.split() for r in ranges))
    assert resumed == journalled and f"resumed {resumed}" in out
    assert _temps(tmp_path) == []
    # ... with the data of an uninterrupted bake
    ref = tmp_path / "ref"
    ref.mkdir()
    (ref / "scene.toml").write_text(v2)
    assert main(["bake", str(ref / "scene.toml"), "--no-progress"]) == 0
    want = json.loads((ref / "scene.manifest.json").read_text())["outputs"]
    for k in ("out/a.npy", "out/b.brdf4d", "out/c.brdf4d"):
        assert entry[k]["data_hash"] == want[k]["data_hash"] == \
            data_digest(read(tmp_path / k)), k
    before = json.loads(old["scene.manifest.json"])["outputs"]
    assert entry["out/b.brdf4d"]["data_hash"] != before["out/b.brdf4d"]["data_hash"]
    assert entry["out/a.npy"]["data_hash"] == before["out/a.npy"]["data_hash"]


def test02_ctrl_c_exits_130_keeps_the_partial_and_resumes(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(MATERIALS + _out("brushed", "npy", "[16, 32, 16, 32]", "out/g.npy"))
    proc = _run_until_chunks(scene, "0.05", 2, signal.SIGINT)
    err = proc.stderr.read()
    proc.stderr.close()
    assert proc.returncode == 130, err
    assert "brdfgen: bake interrupted; the outputs completed so far are in the manifest and " \
           "an interrupted table's partial file is kept: the next run resumes it" in err
    assert err.endswith("brdfgen: interrupted\n")
    assert not (tmp_path / "out" / "g.npy").exists()
    assert not (tmp_path / "out" / "g.npy.json").exists()
    assert len(_temps(tmp_path)) == 2
    capsys.readouterr()
    assert main(["bake", str(scene), "--no-progress", "--chunk-mb", "0.05"]) == 0
    assert ", resumed " in capsys.readouterr().out
    assert _temps(tmp_path) == []
    read(tmp_path / "out" / "g.npy")


def _check_invariants(folder: Path, want: dict) -> int:
    """Every output under its final name is complete with the expected data; the manifest
    parses and lists only complete outputs.  Returns how many outputs are complete."""
    complete = 0
    for key, digest in want.items():
        p = folder / key
        if p.exists():
            assert data_digest(read(p)) == digest, key
            complete += 1
    m = folder / "scene.manifest.json"
    if m.exists():
        doc = json.loads(m.read_text())
        for key, e in doc["outputs"].items():
            assert e["data_hash"] == want[key], key
            assert (folder / key).is_file(), key
    return complete


def test03_sigkill_at_any_moment_of_a_real_bake(tmp_path):
    """The unmodified command, killed at three moments spread over its run time: after each
    kill the invariants hold; the last run completes with the reference data."""
    text = MATERIALS + _out("brushed", "merl4d", "[32, 64, 32, 48]", "out/g.brdf4d") + \
        _out("coated_cu", "npy", "[16, 32, 16, 32]", "out/c.npy") + \
        _out("coated_cu", "merl4d", "[24, 48, 24, 48]", "out/c.brdf4d")
    ref, work = tmp_path / "ref", tmp_path / "work"
    for d in (ref, work):
        d.mkdir()
        (d / "scene.toml").write_text(text)
    cmd = [sys.executable, "-m", "brdfgen.cli", "bake", "--no-progress", "--chunk-mb", "4"]
    t0 = time.monotonic()
    subprocess.run(cmd + [str(ref / "scene.toml")], check=True, env=_env(),
                   capture_output=True)
    total = time.monotonic() - t0
    want = {k: e["data_hash"] for k, e in
            json.loads((ref / "scene.manifest.json").read_text())["outputs"].items()}
    assert len(want) == 3
    done = []
    for frac in (0.35, 0.6, 0.85):
        proc = subprocess.Popen(cmd + [str(work / "scene.toml")], env=_env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(frac * total)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
        done.append(_check_invariants(work, want))
    subprocess.run(cmd + [str(work / "scene.toml")], check=True, env=_env(),
                   capture_output=True)
    assert _check_invariants(work, want) == 3
    assert _temps(work) == []
    assert done == sorted(done)            # progress is never lost between kills
