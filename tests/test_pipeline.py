"""The bake pipeline (issues 14 and 15): fingerprints computed while tables are written
(bit for bit today's), the manifest journalled per output and written once, its commit
order under a kill right after a rename, orphaned partial files, damaged outputs, the
manifest path, write errors, the plan's time estimate, and the no-op bake's imports.
No timing is asserted (the bench reports times)."""

from __future__ import annotations

import errno
import hashlib
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from brdfgen import manifest as bmanifest
from brdfgen.cli import main
from brdfgen.io import read
from brdfgen.io.atomic import TEMP_PREFIX
from brdfgen.io.dataset import Axis, Dataset
from scene_files import materials, outputs

ROOT = Path(__file__).resolve().parent.parent
MATERIALS = materials("brushed", "brushed_copy", "rough")
SCENE = MATERIALS + outputs("pipeline")
KEYS = ["out/brushed.brdf4d", "out/rough.npy", "out/rough.exr", "out/rough.binary",
        "out/brushed_copy.brdf4d", "out/dfg.npy"]


def todays_fingerprint(ds):
    """brdfgen.manifest.fingerprint as the main branch computed it before the streamed
    fingerprint: the oracle every fingerprint must reproduce bit for bit."""
    data = ds.data
    le = data.dtype.newbyteorder("<")
    h = hashlib.sha256(bmanifest._preamble(ds, le))
    c = len(ds.channels)
    lo, hi, tot = [math.inf] * c, [-math.inf] * c, [0.0] * c
    fin, nonf, neg = [0] * c, [0] * c, [0] * c
    for _, block in bmanifest._blocks(data):
        h.update(memoryview(np.ascontiguousarray(block, dtype=le)).cast("B"))
        flat = np.asarray(block, np.float64).reshape(-1, block.shape[-1])
        for k in range(c):
            x = flat[:, k]
            xf = x[np.isfinite(x)]
            nonf[k] += int(x.size - xf.size)
            if xf.size:
                lo[k] = min(lo[k], float(xf.min()))
                hi[k] = max(hi[k], float(xf.max()))
                tot[k] += float(xf.sum())
                fin[k] += int(xf.size)
                neg[k] += int((xf < 0).sum())
    return h.hexdigest(), {name: {"min": lo[k] if fin[k] else None,
                                  "max": hi[k] if fin[k] else None,
                                  "mean": tot[k] / fin[k] if fin[k] else None,
                                  "non_finite": nonf[k], "negative": neg[k]}
                           for k, name in enumerate(ds.channels)}


def _scene(tmp_path, text=SCENE) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(text)
    return p


def _manifest(scene: Path) -> dict:
    return json.loads(scene.with_name(scene.stem + ".manifest.json").read_text())["outputs"]


def _files(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*")
            if p.is_file() and not p.is_symlink()}


def _temps(folder: Path) -> list:
    return sorted(p.name for p in folder.rglob(TEMP_PREFIX + "*"))


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


# -- fingerprints while writing ----------------------------------------------------------------

@pytest.mark.parametrize("block_bytes,sum_leaf", [(4096, 128), (1 << 16, 1000),
                                                  (32 << 20, 128), (32 << 20, 1 << 15)])
def test01_streamed_fingerprint_is_todays_fingerprint(monkeypatch, block_bytes, sum_leaf):
    """FingerprintStream fed in random cuts, with and without its threads, with and
    without a read-back for the summary's slow path, gives the data hash and summary of
    today's fingerprint, NaN, ±inf and all-zero blocks included, whatever the cuts
    between calls, the summary's blocks (small blocks: many partial ones) and the leaves
    its sums are rebuilt from (sum_leaf)."""
    monkeypatch.setattr(bmanifest, "BLOCK_BYTES", block_bytes)
    monkeypatch.setattr(bmanifest, "SUM_LEAF", sum_leaf)
    rng = np.random.default_rng(7)
    for shape, dtype in (((7, 9, 5, 11), np.float32), ((3, 50, 40), np.float64),
                         ((6, 10, 6, 10), np.float32)):
        # values over twelve decades: any other order of the summary's additions shows
        data = ((rng.random(shape + (3,)) * 10 - 1)
                * 10.0 ** rng.integers(-6, 7, shape + (3,))).astype(dtype)
        data.flat[rng.integers(0, data.size, 5)] = np.nan
        data.flat[rng.integers(0, data.size, 3)] = np.inf
        data.flat[rng.integers(0, data.size, 2)] = -np.inf
        data[-1] = 0.0                          # a zero max: the summary's slow path
        axes = [Axis.regular(f"a{i}", 0.0, 1.0, n) for i, n in enumerate(shape)]
        ds = Dataset(data, axes, "RGB")
        want = todays_fingerprint(ds)
        assert bmanifest.fingerprint(ds) == want
        flat = data.reshape(-1, 3)
        reads = []

        def reread(start, n):
            reads.append((start, n))
            return [flat[start:start + n, c].copy() for c in range(3)]
        for threads, back in ((False, None), (True, None), (False, reread), (True, reread)):
            stream = bmanifest.FingerprintStream(data.shape, dtype, "RGB", axes,
                                                 threads=threads, reread=back)
            at = 0
            while at < len(flat):
                k = int(rng.integers(1, 900))
                part = flat[at:at + k]
                stream.add([part[:, c].copy() for c in range(3)])
                at += k
            assert stream.result() == want, (shape, threads, back)
        assert reads, "the slow path was not taken"
    with pytest.raises(ValueError, match="fingerprint of 1 of"):
        s = bmanifest.FingerprintStream((2, 1), np.float32, "R", [Axis.regular("a", 0, 1, 2)])
        s.add([np.zeros(1)])
        s.result()


def test02_a_bake_never_reads_back_its_outputs_and_hashes_as_today(tmp_path, monkeypatch):
    """Every format, a copy and a LUT: the manifest's fingerprints are today's for the
    files on disk, and none was computed by reading a published output back (tables
    are fingerprinted as they are written; LUTs, copies and OpenEXR tables from their
    temporary file, before the rename)."""
    from brdfgen.tables import fingerprint as tfp
    read_paths = []
    real_file, real_read = tfp.fingerprint_file, tfp.read_quietly

    def spy_file(path):
        read_paths.append(Path(path))
        return real_file(path)

    def spy_read(path):
        read_paths.append(Path(path))
        return real_read(path)
    for module in ("brdfgen.tables.fingerprint", "brdfgen.scene.jobs", "brdfgen.scene.bake",
                   "brdfgen.scene.plan", "brdfgen.scene", "brdfgen.tables.bake"):
        mod = sys.modules.get(module) or __import__(module, fromlist=["x"])
        for name, spy in (("fingerprint_file", spy_file), ("read_quietly", spy_read)):
            if hasattr(mod, name):
                monkeypatch.setattr(mod, name, spy)
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    monkeypatch.undo()
    finals = {(tmp_path / k).resolve() for k in KEYS}
    assert not [p for p in read_paths if p.resolve() in finals]
    entries = _manifest(scene)
    assert sorted(entries) == sorted(KEYS)
    for key, entry in entries.items():
        ds = read(tmp_path / key)
        digest, stats = todays_fingerprint(ds)
        assert (entry["data_hash"], entry["summary"]) == (digest, stats), key
        assert entry["shape"] == list(ds.data.shape) and entry["dtype"] == ds.data.dtype.name
        # and what verify and the skip check compute (merl4d and npy read in pieces)
        again = real_file(tmp_path / key)
        assert (again["data_hash"], again["summary"]) == (digest, stats), key


def _drive(bake, runtime, order, shared_every=0):
    """Compute a TableBake's chunks here in ``order`` (a permutation), writing them with
    write() — or, every ``shared_every``-th, into the shared partial file as a cluster
    worker does, then record() — and finish it; returns its fingerprint."""
    import pyopencl as cl
    from brdfgen.tables.bake import enqueue_chunk
    from brdfgen.tables.kernel import TableKernel
    tk = TableKernel(runtime, bake.material, bake.spec, bake.options, bake.precision,
                     bake.luts, bake.lobe_cache_nodes, bake.evaluation)
    bake.open()
    chunks = bake.chunks(97)
    shared = bake.shared()
    for i in order(len(chunks)):
        start, n = chunks[i]
        dev = [cl.Buffer(runtime.context, cl.mem_flags.WRITE_ONLY, tk.capacity(n) * 4)
               for _ in bake.spec.channels]
        host = [np.empty(n, np.float32) for _ in bake.spec.channels]
        enqueue_chunk(tk, start, n, dev, host, np.dtype(np.float32))
        runtime.queue.finish()
        if shared_every and i % shared_every == 0:
            fd = os.open(shared["tmp"], os.O_RDWR)
            for offset, arr in shared["segments"](start, host):
                os.pwrite(fd, np.ascontiguousarray(arr).tobytes(), offset)
            os.close(fd)
            bake.record(start, n)
        else:
            bake.write(start, host)
    return bake.finish()


@pytest.mark.parametrize("fmt", ["merl4d", "npy"])
def test03_out_of_order_shared_and_resumed_bakes_hash_like_one_pass(tmp_path, runtime, fmt):
    """Chunks finishing in reverse order, a third of them written into the shared partial
    file by 'another process', and a bake resumed from a journal after an interruption:
    each fingerprint, known before the rename, is the one-pass bake's and today's."""
    from brdfgen import Material
    from brdfgen.options import ModelOptions
    from brdfgen.tables import bake_table, table_spec
    from brdfgen.tables import bake as tbake
    m = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                        "alpha": [0.4, 0.1], "rotation_deg": 20}]}, name="m")
    ext = {"merl4d": ".brdf4d", "npy": ".npy"}[fmt]
    spec = table_spec(m, (8, 12, 8, 12))
    options = ModelOptions()
    ref = tmp_path / f"ref{ext}"
    bake_table(m, spec, ref, fmt, progress=False)
    want = todays_fingerprint(read(ref))
    plan = tbake.check_bake(m, spec, fmt, options, "float32", 16 << 10)

    def new(path):
        return tbake.TableBake(m, spec, path, fmt, options, "float32", runtime.name, plan)
    out = tmp_path / f"t{ext}"
    b = new(out)
    fp = _drive(b, runtime, lambda k: range(k - 1, -1, -1), shared_every=3)
    assert not out.exists() and (fp["data_hash"], fp["summary"]) == want
    b.publish()
    assert read(out).data.tobytes() == read(ref).data.tobytes()
    # interrupted after 5 chunks (partial file and journal kept), then resumed
    out2 = tmp_path / f"r{ext}"
    first = new(out2)

    class Stop(Exception):
        pass

    def five(k):
        for i in range(k):
            if i == 5:
                raise Stop
            yield i
    with pytest.raises(Stop):
        try:
            _drive(first, runtime, five)
        except Stop:
            first.sync()
            first.abandon(keep=True)
            raise
    again = new(out2)
    fp = _drive(again, runtime, lambda k: range(k))
    assert again.resumed > 0 and not out2.exists()
    assert (fp["data_hash"], fp["summary"]) == want
    again.publish()
    assert todays_fingerprint(read(out2)) == want


# -- the manifest: O(1) per output, and its commit order ------------------------------------

def test04_the_manifest_is_written_once_per_bake(tmp_path, monkeypatch):
    """A bake of six outputs replaces the manifest file once (the journal takes an O(1)
    append per output), and a no-op bake does not write it at all."""
    scene = _scene(tmp_path)
    manifest = scene.with_name("scene.manifest.json")
    replaced = []
    real = os.replace

    def spy(src, dst, *a, **k):
        if Path(dst) == manifest:
            replaced.append(dst)
        return real(src, dst, *a, **k)
    monkeypatch.setattr(os, "replace", spy)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert len(replaced) == 1
    assert not (tmp_path / "scene.manifest.json.journal").exists()
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert len(replaced) == 1


class Killed(BaseException):
    """A kill at one instant of the bake (raised past every except Exception)."""


def test05_a_fault_right_after_the_rename_leaves_the_manifest_right(tmp_path, monkeypatch,
                                                                    capsys):
    """The new brushed table is renamed into place, then the bake dies before anything
    else: the manifest describes the new file (its entry was journalled before the
    rename), verify passes, and the next bake skips it."""
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    old = _manifest(scene)["out/brushed.brdf4d"]["data_hash"]
    scene.write_text(SCENE.replace("alpha = [0.35, 0.08]", "alpha = [0.3, 0.08]"))
    target = (tmp_path / "out" / "brushed.brdf4d").resolve()
    real = os.replace

    def replace_then_die(src, dst, *a, **k):
        real(src, dst, *a, **k)
        if Path(dst).resolve() == target:
            raise Killed
    monkeypatch.setattr(os, "replace", replace_then_die)
    with pytest.raises(Killed):
        main(["bake", str(scene), "--no-progress"])
    monkeypatch.undo()
    entry = _manifest(scene)["out/brushed.brdf4d"]
    assert entry["data_hash"] != old
    assert entry["data_hash"] == todays_fingerprint(read(target))[0]
    capsys.readouterr()
    assert main(["verify", str(tmp_path / "scene.manifest.json"), "--no-progress"]) == 0
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert "outputs[0]: out/brushed.brdf4d skipped, up to date" in capsys.readouterr().out


KILL_AT_RENAME = r"""
import os, signal, sys
from pathlib import Path
target = Path(sys.argv[2]).resolve()
when = sys.argv[3]
real = os.replace
def replace(src, dst, *a, **k):
    hit = Path(dst).resolve() == target
    if hit and when == "before":
        os.kill(os.getpid(), signal.SIGKILL)
    real(src, dst, *a, **k)
    if hit and when == "after":
        os.kill(os.getpid(), signal.SIGKILL)
os.replace = replace
from brdfgen.cli import main
sys.exit(main(["bake", sys.argv[1], "--no-progress"]))
"""


@pytest.mark.parametrize("when", ["after", "before"])
def test06_sigkill_at_the_rename(tmp_path, capsys, when):
    """SIGKILL just after (or just before) the rename of the new table: verify finds the
    manifest and the files in agreement (the journal is applied), and the next bake
    skips the published table (after) or publishes the complete partial file without
    computing a cell (before), then compacts the journal."""
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    scene.write_text(SCENE.replace("alpha = [0.35, 0.08]", "alpha = [0.3, 0.08]"))
    target = tmp_path / "out" / "brushed.brdf4d"
    proc = subprocess.run([sys.executable, "-c", KILL_AT_RENAME, str(scene), str(target), when],
                          env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    capsys.readouterr()
    assert main(["verify", str(tmp_path / "scene.manifest.json"), "--no-progress"]) == 0
    assert (tmp_path / "scene.manifest.json.journal").exists()    # verify only reads it
    assert main(["bake", str(scene), "--no-progress"]) == 0
    out = capsys.readouterr().out
    if when == "after":
        assert "outputs[0]: out/brushed.brdf4d skipped, up to date" in out
    else:
        assert "resumed 5184" in out
    assert not (tmp_path / "scene.manifest.json.journal").exists()
    assert _manifest(scene)["out/brushed.brdf4d"]["data_hash"] == \
        todays_fingerprint(read(target))[0]
    assert _temps(tmp_path) == []
    assert main(["verify", str(tmp_path / "scene.manifest.json"), "--no-progress"]) == 0


# -- orphans -----------------------------------------------------------------------------------

def test07_a_killed_force_bake_leaves_no_orphan_after_the_next_run(tmp_path, monkeypatch,
                                                                 capsys):
    """A --force bake interrupted midway keeps its partial file for a resume; the next
    (skipping) run removes it and its journal, and any other temporary file of this
    scene's outputs (a planted link too: the link goes, its target stays) — nothing
    else: not a temporary file of a name that is no output, not a folder, not the
    user's files."""
    from brdfgen.tables import bake as tbake
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    real = tbake.TableBake.write
    calls = {"n": 0}

    def fail_later(bake, start, planes, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        lease = real(bake, start, planes, **kw)
        bake.sync()
        return lease
    monkeypatch.setattr(tbake.TableBake, "write", fail_later)
    assert main(["bake", str(scene), "--force", "--no-progress", "--chunk-mb", "0.05"]) == 130
    monkeypatch.undo()
    out = tmp_path / "out"
    kept = [n for n in _temps(tmp_path)]
    assert len(kept) == 2 and any(n.endswith(".part.journal") for n in kept)
    victim = tmp_path / "victim.txt"
    victim.write_text("not brdfgen's")
    (out / f"{TEMP_PREFIX}rough.npy.0123456789abcdef.part.npy").symlink_to(victim)
    (out / f"{TEMP_PREFIX}rough.npy.json.a1b2c3d4.json").write_text("{}")
    (out / f"{TEMP_PREFIX}other.brdf4d.0123456789abcdef.part").write_text("x")
    (out / f"{TEMP_PREFIX}rough.exr.0123456789abcdef.part").mkdir()
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert "baked 0, copied 0, skipped 6" in capsys.readouterr().err
    assert _temps(tmp_path) == [f"{TEMP_PREFIX}other.brdf4d.0123456789abcdef.part",
                                f"{TEMP_PREFIX}rough.exr.0123456789abcdef.part"]
    assert victim.read_text() == "not brdfgen's" and (out / "notes.txt").exists()


# -- damaged outputs ---------------------------------------------------------------------------

def _damage(tmp_path):
    out = tmp_path / "out"
    (out / "rough.exr").write_bytes(b"")                                  # empty EXR
    raw = (out / "rough.npy").read_bytes()
    (out / "rough.npy").write_bytes(raw[: len(raw) // 2])                 # truncated npy
    side = json.loads((out / "dfg.npy.json").read_text())
    del side["layout"]                                                    # no layout
    (out / "dfg.npy.json").write_text(json.dumps(side))
    side = json.loads((out / "rough.binary.json").read_text())
    side["dtype"] = "float17"                                             # unknown dtype
    (out / "rough.binary.json").write_text(json.dumps(side))
    raw = (out / "brushed_copy.brdf4d").read_bytes()
    (out / "brushed_copy.brdf4d").write_bytes(raw[:-100])                 # truncated merl4d
    return ["out/rough.npy", "out/rough.exr", "out/rough.binary", "out/brushed_copy.brdf4d",
            "out/dfg.npy"]


def test08_damaged_outputs_are_changed_on_disk(tmp_path, capsys):
    """Empty or truncated EXR, npy and merl4d files, an npy sidecar without "layout", a
    MERL sidecar with an unknown dtype: verify reports each (no traceback) and every
    later output, exit 1; bake re-bakes exactly those, and verify passes again."""
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    damaged = _damage(tmp_path)
    capsys.readouterr()
    assert main(["verify", str(tmp_path / "scene.manifest.json"), "--no-progress",
                 "--no-locate"]) == 1
    text = capsys.readouterr().out
    for key in KEYS:
        line = next(ln for ln in text.splitlines() if f" {key} (" in ln)
        assert line.startswith("FAIL" if key in damaged else "ok"), line
        if key in damaged:
            assert "changed on disk: unreadable" in line, line
    assert f"verify: {len(damaged)} of 6 output(s) drifted" in text
    assert main(["bake", str(scene), "--no-progress"]) == 0
    text = capsys.readouterr().out
    for key in damaged:
        line = next(ln for ln in text.splitlines() if f"-> {key} " in ln or f" {key} " in ln)
        assert " baked (" in line or " copied from " in line, line
    assert "changed on disk: file unreadable" in text
    assert "outputs[0]: out/brushed.brdf4d skipped" in text
    assert main(["verify", str(tmp_path / "scene.manifest.json"), "--no-progress"]) == 0


# -- the manifest path -------------------------------------------------------------------------

def test09_the_manifest_path_is_a_file_of_its_own(tmp_path, capsys):
    """--manifest naming the scene, an output, an output's sidecar, the lock file, a
    temporary name, a table file or the sidecar of one outside the scene: exit 2 with
    the reason, with or without --force, and nothing on disk changes."""
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    out = tmp_path / "out"
    other = tmp_path / "other.npy"
    other.write_bytes((out / "rough.npy").read_bytes())
    (tmp_path / "other.npy.json").write_bytes((out / "rough.npy.json").read_bytes())
    before = _files(tmp_path)
    bad = {str(scene): "the scene file itself",
           str(out / "rough.npy.json"): "the sidecar of outputs[1]",
           str(out / "rough.binary.json"): "the sidecar of outputs[3]",
           str(out / "brushed.brdf4d"): "the path of outputs[0]",
           str(tmp_path / ".scene.toml.lock"): "the scene's lock file",
           str(out / f"{TEMP_PREFIX}x.json"): "named like brdfgen's temporary files",
           str(tmp_path / "other.npy"): "named like a file brdfgen reads or writes",
           str(tmp_path / "other.npy.json"): "the sidecar of other.npy",
           str(tmp_path / "m.json.journal"): "named like a file brdfgen reads or writes"}
    for path, why in bad.items():
        for force in ([], ["--force"]):
            capsys.readouterr()
            assert main(["bake", str(scene), "--manifest", path, "--no-progress",
                         *force]) == 2, path
            err = capsys.readouterr().err
            assert f"--manifest: {Path(path).resolve()} is {why}" in err, err
            assert "Traceback" not in err
    assert _files(tmp_path) == before
    assert main(["bake", str(scene), "--manifest", str(tmp_path / "m.json"),
                 "--no-progress"]) == 0


# -- one message, exit 2 -----------------------------------------------------------------------

def test10_verify_keep_naming_a_file_is_refused(tmp_path, capsys):
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    before = _files(tmp_path)
    capsys.readouterr()
    assert main(["verify", str(tmp_path / "scene.manifest.json"), "--keep", str(scene),
                 "--rebake", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == (f"brdfgen: error: --keep: {scene} is a file, not "
                                            "a folder; give a folder for the re-baked files")
    assert _files(tmp_path) == before


def _change(scene: Path) -> None:
    scene.write_text(SCENE.replace("alpha = [0.35, 0.08]", "alpha = [0.3, 0.08]"))


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test11_a_write_the_file_system_refuses_stops_the_bake_cleanly(tmp_path, capsys,
                                                                  monkeypatch, err):
    """A full disk (or a read-only / unwritable folder) while a table is written: one
    message, exit 2; the old files and the manifest are kept; on a full disk the
    partial file is removed (its space given back), otherwise kept for a resume."""
    from brdfgen.tables import journal
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    _change(scene)
    before = _files(tmp_path)
    real = journal.PartialFile.pwrite
    calls = {"n": 0}

    def refuse(self, offset, data):
        calls["n"] += 1
        if calls["n"] > 2:
            raise OSError(err, os.strerror(err), str(self.tmp))
        real(self, offset, data)
    monkeypatch.setattr(journal.PartialFile, "pwrite", refuse)
    capsys.readouterr()
    assert main(["bake", str(scene), "--no-progress", "--chunk-mb", "0.05"]) == 2
    err_text = capsys.readouterr().err
    last = err_text.strip().splitlines()[-1]
    assert last.startswith("brdfgen: error: cannot write ") and os.strerror(err) in last
    assert "Traceback" not in err_text and "completed so far are in the manifest" in last
    assert {k: v for k, v in _files(tmp_path).items()
            if not Path(k).name.startswith(TEMP_PREFIX)} == before
    assert (_temps(tmp_path) == []) == (err == errno.ENOSPC)
    monkeypatch.undo()
    assert main(["bake", str(scene), "--no-progress"]) == 0


def test12_an_unwritable_folder_for_a_lut_stops_the_bake_cleanly(tmp_path, capsys,
                                                                monkeypatch):
    import tempfile
    scene = _scene(tmp_path)
    scene.write_text(SCENE.replace("samples = 4", "samples = 5"))
    real = tempfile.mkstemp

    def read_only(*a, dir=None, **k):
        if dir is not None and Path(dir).name == "out":
            raise OSError(errno.EROFS, "Read-only file system", str(dir))
        return real(*a, dir=dir, **k)
    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    assert main(["bake", str(scene), "--no-progress"]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("brdfgen: error: cannot write ") and "Read-only file system" in last


# -- the plan ----------------------------------------------------------------------------------

def test13_the_plan_shows_time_as_well_as_bytes(tmp_path, capsys):
    from brdfgen.scene import estimated_seconds, load_scene
    text = MATERIALS + outputs("pipeline").replace("[6, 12, 6, 12]", "[90, 180, 90, 180]", 1)
    scene = _scene(tmp_path, text)
    assert main(["bake", str(scene), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    import re
    assert re.search(r", about 2\.9 GiB and [\d.]+ s$", lines[0]), lines[0]
    assert lines[-1].startswith("plan: 6 to bake, 0 to copy, 0 up to date (about ")
    s = load_scene(scene)
    big, small = s.outputs[0], s.outputs[4]
    assert estimated_seconds(big) > 100 * estimated_seconds(small) > 0
    assert not (tmp_path / "out").exists()


# -- the bench rows and the no-op bake -----------------------------------------------------------

def test14_bench_pipeline_rows(tmp_path):
    """The pipeline's rows of brdfgen bench perf, at a small size: every row measured."""
    from brdfgen.bench.bake import pipeline_rows
    lines = []
    d = pipeline_rows(lines, tmp_path, (6, 12, 6, 12), (2, 6), repeat=1,
                      noop_scene=_scene(tmp_path))
    assert d["alone_s"] > 0 and d["bake_s"] > 0 and d["ratio"] > 0
    assert d["rss_bake_mib"] > 0 and d["many"][2] > 0 and d["many_ratio"] > 0
    assert d["noop_s"] > 0 and d["cpu_bake_s"] > 0 and d["cpu_alone_s"] > 0
    text = "\n".join(lines)
    for row in ("`bake_table` alone", "by `brdfgen bake --force`", "scene of 2 small outputs",
                "scene of 6 small outputs", "no-op `brdfgen bake`"):
        assert row in text


NOOP = r"""
import sys
from brdfgen.cli import main
code = main(["bake", sys.argv[1], "--no-progress"])
print("MODULES:", " ".join(sorted(m for m in sys.modules if m.split(".")[0] in
                      ("distributed", "dask", "pyopencl", "scipy", "pyvista", "vtk",
                       "matplotlib") or m == "brdfgen.scene.distributed")).rstrip())
sys.exit(code)
"""


def test15_a_no_op_bake_imports_no_cluster_or_device_code(tmp_path):
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    proc = subprocess.run([sys.executable, "-c", NOOP, str(scene)], env=_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "skipped 6" in proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "MODULES:"


def test16_an_npy_read_in_pieces_still_checks_its_sidecar_hash(tmp_path):
    """fingerprint_file reads npy data in pieces (bounded memory) and, as npy.read does,
    refuses data that its sidecar's SHA-256 does not match."""
    from brdfgen.tables.fingerprint import UnreadableOutput, fingerprint_existing
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    path = tmp_path / "out" / "rough.npy"
    raw = bytearray(path.read_bytes())
    raw[-5] ^= 0x40
    path.write_bytes(bytes(raw))
    with pytest.raises(UnreadableOutput, match="does not match the data"):
        fingerprint_existing(path)


def test17_a_skipped_output_keeps_its_label_current(tmp_path):
    """An output inserted before others moves them down the list: the skipped outputs'
    manifest entries name their new place (verify reports by it), not the old one."""
    first = MATERIALS + """
[[outputs]]
material = "rough"
kind = "table"
format = "npy"
resolution = [6, 6, 12]
path = "out/rough.npy"
"""
    scene = _scene(tmp_path, first)
    assert main(["bake", str(scene), "--no-progress"]) == 0
    assert _manifest(scene)["out/rough.npy"]["output"] == "outputs[0]"
    scene.write_text(MATERIALS + """
[[outputs]]
kind = "lut"
lut = "dfg"
format = "npy"
resolution = [8, 8]
samples = 16
path = "out/dfg.npy"
""" + first[len(MATERIALS):])
    assert main(["bake", str(scene), "--no-progress"]) == 0
    doc = _manifest(scene)
    assert doc["out/dfg.npy"]["output"] == "outputs[0]"
    assert doc["out/rough.npy"]["output"] == "outputs[1]"


def test18_lent_planes_are_read_in_place_until_the_lease_ends(monkeypatch):
    """FingerprintStream.add(lend=True) reads contiguous planes of its dtype in place (no
    copy) and its Lease ends only when the stream is done with them: planes overwritten
    after lease.wait() leave the fingerprint today's; planes of another dtype are
    still copied."""
    rng = np.random.default_rng(3)
    shape = (4, 6, 5, 7)
    data = (rng.random(shape + (3,)) * 4 - 1).astype(np.float32)
    axes = [Axis.regular(f"a{i}", 0.0, 1.0, n) for i, n in enumerate(shape)]
    want = todays_fingerprint(Dataset(data, axes, "RGB"))
    copies = []
    real = bmanifest.FingerprintStream._copies
    monkeypatch.setattr(bmanifest.FingerprintStream, "_copies",
                        lambda self, planes: copies.append(len(planes[0])) or
                        real(self, planes))
    flat = data.reshape(-1, 3)
    for threads in (False, True):
        copies.clear()
        stream = bmanifest.FingerprintStream(data.shape, np.float32, "RGB", axes,
                                             threads=threads)
        for at in range(0, len(flat), 100):
            planes = [np.ascontiguousarray(flat[at:at + 100, c]) for c in range(3)]
            stream.add(planes, lend=True).wait()
            for p in planes:
                p[:] = np.nan                  # the caller reuses its buffers
        assert stream.result() == want
        assert copies == []
    stream = bmanifest.FingerprintStream(data.shape, np.float32, "RGB", axes)
    stream.add([flat[:, c].astype(np.float64) for c in range(3)], lend=True).wait()
    assert stream.result() == want and copies == [len(flat)]


def test19_a_bake_lends_its_chunks_to_the_fingerprint(tmp_path, monkeypatch):
    """A table bake's chunks reach the fingerprint without a copy (the bake's host planes
    are lent: brdfgen.tables.bake.HOST_SETS), and the manifest's fingerprint is still
    today's for the file on disk."""
    copies = []
    real = bmanifest.FingerprintStream._copies
    monkeypatch.setattr(bmanifest.FingerprintStream, "_copies",
                        lambda self, planes: copies.append(len(planes[0])) or
                        real(self, planes))
    scene = _scene(tmp_path, MATERIALS + '''
[[outputs]]
material = "brushed"
kind = "table"
format = "merl4d"
resolution = [8, 16, 8, 16]
path = "out/lent.brdf4d"
''')
    assert main(["bake", str(scene), "--no-progress", "--chunk-mb", "0.05"]) == 0
    entry = _manifest(scene)["out/lent.brdf4d"]
    digest, stats = todays_fingerprint(read(tmp_path / "out" / "lent.brdf4d"))
    assert (entry["data_hash"], entry["summary"]) == (digest, stats)
    assert copies == []
