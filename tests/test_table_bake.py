"""The streamed baker: cell values against direct evaluation, every format, off-grid
lookups, bounded memory, atomic writes under exceptions and SIGKILL, resume, progress."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import brdfgen
from brdfgen import Material
from brdfgen.options import PAPER_DEFAULTS
from brdfgen.errors import InputError
from brdfgen.io import read
from brdfgen.io.atomic import TEMP_PREFIX
from brdfgen.reference.table_param import table_cell_directions, table_value
from brdfgen.tables import bake as tbake
from brdfgen.tables import bake_table, sample_table, table_spec
from brdfgen.tables.journal import PartialFile, missing_ranges
from brdfgen.tables.progress import Progress
from brdfgen.tables.spec import symmetry_test_pairs

ROOT = Path(__file__).resolve().parent.parent
EXT = {"merl4d": ".brdf4d", "npy": ".npy", "exr": ".exr", "merl": ".binary"}


def _m(name, *layers):
    return Material.from_dict({"layers": list(layers)}, name=name)


ANISO = _m("aniso", {"type": "conductor", "ior": "Au", "alpha": [0.5, 0.2], "rotation_deg": 25})
ISO = _m("iso", {"type": "conductor", "ior": "Cu", "alpha": 0.35})
GLASS = _m("glass", {"type": "dielectric", "ior": 1.5, "alpha": [0.3, 0.6]})
COATED = _m("coated", {"type": "dielectric", "ior": 1.5, "alpha": 0.1},
            {"type": "medium", "thickness": 0.3, "sigma_a": [0.2, 0.5, 1.0]},
            {"type": "conductor", "ior": "Au", "alpha": [0.35, 0.1], "rotation_deg": 30})


def _cells_reference(material, spec, precision="float64"):
    """What every cell must hold: direct evaluation at the cell's direction pair."""
    cells = np.arange(spec.n_cells)
    wi, wo = table_cell_directions(cells, spec.param_code, *spec.logical_sizes(), spec.trig())
    above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    f = np.zeros((spec.n_cells, 3))
    f[above] = brdfgen.evaluate(material, wi[above], wo[above], precision=precision)
    return table_value(f, wi, wo).reshape(spec.shape + (3,))


@pytest.mark.parametrize("material,param,res", [
    (ANISO, "rusinkiewicz", (6, 10, 5, 12)), (ISO, "rusinkiewicz", (7, 6, 13)),
    (GLASS, "spherical", (5, 9, 6, 11)), (ISO, "spherical", (6, 5, 9)),
    (COATED, "rusinkiewicz", (5, 8, 5, 8))])
def test01_cells_equal_direct_evaluation(tmp_path, precision, material, param, res):
    spec = table_spec(material, res, param)
    # exact recursion per cell here; the default lobe cache is bounded in test01b
    r = bake_table(material, spec, tmp_path / "t.brdf4d", "merl4d", precision=precision,
                   progress=False, lobe_cache_nodes=0)
    ds = read(tmp_path / "t.brdf4d")
    assert ds.data.dtype == np.dtype(precision) and ds.data.shape == spec.shape + (3,)
    assert r.cells == spec.n_cells and r.computed_cells == spec.n_cells
    want = _cells_reference(material, spec)
    invalid = want[..., 0] < 0
    assert np.array_equal(ds.data[..., 0] < 0, invalid)
    assert np.all(ds.data[invalid] == -1.0) and np.all(np.isfinite(ds.data))
    rtol = 2e-5 if precision == "float32" else 1e-12
    np.testing.assert_allclose(ds.data[~invalid], want[~invalid], rtol=rtol, atol=1e-12)
    if param == "rusinkiewicz":
        assert 0.05 < invalid.mean() < 0.5        # θh + θd > 90° puts a direction below
    meta = ds.meta
    assert meta["material"]["name"] == material.name and meta["precision"] == precision
    assert meta["table"]["folds"] == list(spec.folds) and meta["options"] == brdfgen.ModelOptions().to_dict()


def test01b_default_lobe_cache_stays_close(tmp_path):
    """View-driven tables use the lobe cache (layered.h): within 1e-4 relative of the exact
    recursion for a layered stack, and the file records the node count."""
    material = COATED
    view = brdfgen.ModelOptions(lobes="statistical", s_mode="angular", cosine="view")
    spec = table_spec(material, (10, 12, 10, 12), options=view)
    bake_table(material, spec, tmp_path / "c.brdf4d", "merl4d", view, precision="float64",
               progress=False)
    bake_table(material, spec, tmp_path / "e.brdf4d", "merl4d", view, precision="float64",
               progress=False, lobe_cache_nodes=0)
    c, e = read(tmp_path / "c.brdf4d"), read(tmp_path / "e.brdf4d")
    ok = e.data >= 0
    rel = np.abs(c.data[ok] - e.data[ok]) / np.maximum(e.data[ok], 1e-2)
    assert 0 < rel.max() < 1e-4
    assert c.meta["lobe_cache_nodes"] == 4096 and e.meta["lobe_cache_nodes"] == 0
    assert c.meta["evaluation"] == e.meta["evaluation"] == "cells"


@pytest.mark.parametrize("material", [COATED, ANISO, ISO, GLASS], ids=lambda m: m.name)
def test01c_row_evaluation_is_the_exact_recursion(tmp_path, precision, material):
    """Rusinkiewicz tables with the statistical half-vector options (PAPER_DEFAULTS) are
    baked a row at a time (kernels/table_rows.h) with the lobes at the table's own cos θd:
    the same values as the exact recursion in every cell, to rounding.  Chunks of 7 cells
    (not whole rows) and isotropic tables included."""
    res = (5, 7, 11) if material.is_isotropic else (5, 6, 7, 11)
    spec = table_spec(material, res, options=PAPER_DEFAULTS)
    r = bake_table(material, spec, tmp_path / "r.brdf4d", "merl4d", PAPER_DEFAULTS,
                   precision=precision, progress=False,
                   chunk_bytes=7 * tbake._BUFFERS_PER_CELL * 3 * np.dtype(precision).itemsize)
    bake_table(material, spec, tmp_path / "e.brdf4d", "merl4d", PAPER_DEFAULTS,
               precision=precision, progress=False, lobe_cache_nodes=0)
    rows, exact = read(tmp_path / "r.brdf4d"), read(tmp_path / "e.brdf4d")
    assert rows.meta["evaluation"] == "rows" and exact.meta["evaluation"] == "cells"
    assert r.chunks > spec.n_cells // 11
    np.testing.assert_array_equal(rows.data < 0, exact.data < 0)
    rtol = 2e-5 if precision == "float32" else 1e-12
    np.testing.assert_allclose(rows.data, exact.data, rtol=rtol, atol=1e-12)


def test02_every_format_holds_the_same_table(tmp_path):
    spec = table_spec(ANISO, (6, 8, 6, 10))
    got = {}
    for fmt in ("merl4d", "npy", "exr"):
        p = tmp_path / f"t{EXT[fmt]}"
        bake_table(ANISO, spec, p, fmt, progress=False, chunk_bytes=4096)  # many chunks
        ds = read(p)
        got[fmt] = ds
        assert [a.name for a in ds.axes] == list(spec.names)
        for a, b in zip(ds.axes, spec.axes):
            assert np.array_equal(a.values, b.values) and a.periodic == b.periodic
            assert (a.warp, a.sampling, a.range) == (b.warp, b.sampling, b.range)
    ref = got["merl4d"]
    for fmt in ("npy", "exr"):
        assert np.array_equal(got[fmt].data, ref.data), fmt
        assert got[fmt].meta == ref.meta, fmt
    # rewriting what was read gives the same file content back
    brdfgen.io.write(tmp_path / "again.brdf4d", ref)
    assert (tmp_path / "again.brdf4d").read_bytes() == (tmp_path / "t.brdf4d").read_bytes()
    assert not list(tmp_path.glob(TEMP_PREFIX + "*"))


def _offgrid_error(material, res, param, rng, tmp_path):
    spec = table_spec(material, res, param)
    p = tmp_path / f"e{'x'.join(map(str, res))}.brdf4d"
    bake_table(material, spec, p, "merl4d", progress=False)
    ds = read(p)
    wi, wo = symmetry_test_pairs(rng, 6000)
    f = brdfgen.evaluate(material, wi, wo)
    t = sample_table(ds, wi, wo)
    w = (wi[:, 2] * wo[:, 2])[:, None]          # what a renderer integrates: f cos cos
    rms = np.sqrt(np.mean((w * (t - f)) ** 2)) / np.sqrt(np.mean((w * f) ** 2))
    rel = np.abs(t - f).mean(1) / f.mean(1)
    return float(rms), float(np.median(rel[f.mean(1) > 1e-3 * f.mean(1).max()]))


# (material, parameterisation, resolution, bound on the cos-weighted relative RMS error,
# bound on the median relative error); measured 0.061/0.019, 0.036/0.011, 0.069/0.013 and
# 0.35/0.14: the spherical parameterisation resolves a specular lobe far worse than
# Rusinkiewicz's, which is why Rusinkiewicz is the default.
OFFGRID = [(ANISO, "rusinkiewicz", (12, 24, 12, 24), 0.09, 0.03),
           (ISO, "rusinkiewicz", (16, 16, 32), 0.055, 0.017),
           (ISO, "spherical", (16, 16, 32), 0.1, 0.02),
           (GLASS, "spherical", (12, 24, 12, 24), 0.45, 0.2)]


@pytest.mark.parametrize("material,param,res,max_rms,max_median", OFFGRID)
def test03_offgrid_lookup_error_bounded_and_converging(tmp_path, material, param, res,
                                                       max_rms, max_median):
    """Tables sampled at random off-grid pairs (half near the specular peak) against
    direct evaluation: bounded at a small resolution, and shrinking when it doubles.
    (Errors per resolution for the benchmark material: ``brdfgen bench table``.)"""
    rms, med = _offgrid_error(material, res, param, np.random.default_rng(1), tmp_path)
    rms2, med2 = _offgrid_error(material, tuple(2 * n for n in res), param,
                                np.random.default_rng(1), tmp_path)
    assert rms < max_rms and med < max_median, (rms, med)
    assert rms2 < 0.65 * rms and med2 < 0.5 * med, (rms, rms2, med, med2)


def test04_sample_table_rules(tmp_path, rng):
    spec = table_spec(ISO, (8, 8, 16))
    bake_table(ISO, spec, tmp_path / "t.npy", "npy", progress=False)
    ds = read(tmp_path / "t.npy")
    wi, wo = symmetry_test_pairs(rng, 500)
    base = sample_table(ds, wi, wo)
    # below the horizon: 0; shapes broadcast; nearest returns a stored cell value
    below = wo * np.array([1, 1, -1])
    assert np.all(sample_table(ds, wi, below) == 0)
    assert sample_table(ds, wi[:3].reshape(3, 1, 3), wo[:4]).shape == (3, 4, 3)
    near = sample_table(ds, wi, wo, method="nearest")
    stored = ds.data.reshape(-1, 3)
    assert all(np.any(np.all(stored == row.astype(np.float32), axis=1)) for row in near[:20])
    # the table's symmetries are the material's: rotated and swapped pairs look up alike
    from brdfgen.tables.spec import symmetry_transform
    # (the mirror looks up the mirrored cells, equal up to the float32 rounding of the bake)
    for sym in ("isotropy", "mirror", "reciprocity"):
        ti, to = symmetry_transform(sym, wi, wo, rng.uniform(0, 6.28, len(wi)))
        np.testing.assert_allclose(sample_table(ds, ti, to), base, rtol=2e-6, atol=1e-12)
    with pytest.raises(InputError, match="^method"):
        sample_table(ds, wi, wo, method="cubic")
    with pytest.raises(InputError, match="^wi"):
        sample_table(ds, wi * 2, wo)


MEMORY_SCRIPT = r"""
import json, os, sys
from pathlib import Path
from brdfgen import Material
from brdfgen.cl import get_runtime
from brdfgen.options import ModelOptions
from brdfgen.tables import table_spec, bake_table
from brdfgen.tables.bake import TableBake, check_bake
def status(field):
    for line in open("/proc/self/status"):
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
m = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au", "alpha": [0.4, 0.1],
                                    "rotation_deg": 20}]}, name="m")
out, budget, fmt = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
ext = {"merl4d": ".brdf4d", "npy": ".npy"}[fmt]
# warm up with the same spec and chunking: PoCL compiles a kernel per launch geometry at
# its first launch (tens of MB of LLVM memory on a cold cache), which is not the bake's
res = []
for size in ((36, 72, 36, 72), (36, 72, 72, 144)):
    spec = table_spec(m, size)
    bake_table(m, spec, out / ("warm" + ext), fmt, chunk_bytes=budget, progress=False)
    os.unlink(out / ("warm" + ext))
    open("/proc/self/clear_refs", "w").write("5")   # reset the peak RSS (Linux >= 4.0)
    before = status("VmRSS")
    # as brdfgen bake runs it: fingerprinted while written
    plan = check_bake(m, spec, fmt, ModelOptions(), "float32", budget)
    bake = TableBake(m, spec, out / ("big" + ext), fmt, ModelOptions(), "float32",
                     get_runtime().name, plan)
    r = bake.compute(get_runtime(), progress=False)
    assert bake.fingerprint()["data_hash"]
    res.append({"growth": status("VmHWM") - before, "table_bytes": spec.nbytes("float32"),
                "chunks": r.chunks, "size": os.path.getsize(out / ("big" + ext))})
    os.unlink(out / ("big" + ext))
print(json.dumps(res))
"""


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("fmt", ["merl4d", "npy"])
def test05_peak_memory_stays_within_the_chunk_budget(tmp_path, fmt):
    """Tables of 81 and 323 MB baked with a 4 MiB budget and fingerprinted while written
    (as brdfgen bake does): the peak RSS (file-backed pages included) grows by about the
    budget plus the fingerprint's one summary block, the same for both sizes."""
    from brdfgen.manifest import BLOCK_BYTES
    budget = 4 << 20
    out = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, str(tmp_path), str(budget), fmt],
                         capture_output=True, text=True, env=_env(), timeout=300)
    assert out.returncode == 0, out.stderr
    small, large = json.loads(out.stdout.strip().splitlines()[-1])
    for r in (small, large):
        assert r["table_bytes"] > 16 * budget and r["chunks"] > 10
        assert r["size"] >= r["table_bytes"]
        # slack: Python objects, PoCL bookkeeping; the summary block as float64
        assert r["growth"] < budget + 2 * BLOCK_BYTES + (6 << 20), r
    assert large["table_bytes"] == 4 * small["table_bytes"]
    assert large["growth"] < small["growth"] + (6 << 20), (small, large)


class Boom(RuntimeError):
    pass


def _failing_after(k, real=tbake.TableBake.write):
    """TableBake.write failing at its k-th chunk (a disk error, say)."""
    calls = {"n": 0}

    def write(bake, start, planes, **kw):
        if calls["n"] == k:
            raise Boom("injected failure")
        calls["n"] += 1
        return real(bake, start, planes, **kw)
    return write


@pytest.mark.parametrize("fmt", ["merl4d", "npy", "merl", "exr"])
def test06_exception_midway_leaves_no_file_and_resume_completes(tmp_path, monkeypatch, fmt):
    material = ISO if fmt == "merl" else ANISO
    spec = table_spec(material, None if fmt == "merl" else (8, 12, 8, 12),
                      format=fmt)
    final = tmp_path / f"t{EXT[fmt]}"
    small = 16 << 10 if fmt != "merl" else 1 << 20
    monkeypatch.setattr(tbake.TableBake, "write", _failing_after(3))
    with pytest.raises(Boom):
        bake_table(material, spec, final, fmt, progress=False, chunk_bytes=small)
    assert not final.exists()
    monkeypatch.undo()
    partial = list(tmp_path.glob(TEMP_PREFIX + "*"))
    if fmt == "exr":
        assert partial == []          # assembled in memory; nothing was written
        return
    assert sorted(p.suffix for p in partial) == [".journal", ".part"]
    r = bake_table(material, spec, final, fmt, progress=False, chunk_bytes=small)
    assert r.resumed_cells > 0 and r.resumed_cells + r.computed_cells == spec.n_cells
    fresh = tmp_path / "fresh" / final.name
    bake_table(material, spec, fresh, fmt, progress=False, resume=False)
    assert final.read_bytes() == fresh.read_bytes()
    assert not list(tmp_path.glob(TEMP_PREFIX + "*"))
    # without resume, a failure removes the partial file too
    monkeypatch.setattr(tbake.TableBake, "write", _failing_after(2))
    with pytest.raises(Boom):
        bake_table(material, spec, tmp_path / f"u{EXT[fmt]}", fmt, progress=False,
                   chunk_bytes=small, resume=False)
    assert not (tmp_path / f"u{EXT[fmt]}").exists()
    assert not list(tmp_path.glob(TEMP_PREFIX + "*"))


KILL_SCRIPT = r"""
import sys, time
from pathlib import Path
from brdfgen import Material
from brdfgen.tables import bake as tbake, table_spec
real = tbake.TableBake.write
def slow(bake, start, planes, **kw):
    lease = real(bake, start, planes, **kw)
    bake.sync()                         # journal it now, so the parent sees progress
    print("chunk", start, flush=True)
    time.sleep(0.2)
    return lease
tbake.TableBake.write = slow
m = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au", "alpha": [0.5, 0.2],
                                    "rotation_deg": 25}]}, name="aniso")
spec = table_spec(m, (8, 12, 8, 12))
tbake.bake_table(m, spec, Path(sys.argv[1]), "merl4d", progress=False, chunk_bytes=16 << 10)
print("done", flush=True)
"""


def test07_sigkill_midway_leaves_no_file_and_resumes(tmp_path):
    final = tmp_path / "k.brdf4d"
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(final)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())
    try:
        seen = 0
        deadline = time.monotonic() + 120
        while seen < 3 and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            seen += line.startswith("chunk")
        assert seen == 3, proc.stderr.read()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    assert not final.exists()
    assert list(tmp_path.glob(TEMP_PREFIX + "k.brdf4d.*.part"))
    spec = table_spec(ANISO, (8, 12, 8, 12))
    r = bake_table(ANISO, spec, final, "merl4d", progress=False, chunk_bytes=16 << 10)
    assert r.resumed_cells >= 3 * r.cells_per_chunk > 0
    fresh = tmp_path / "fresh.brdf4d"
    bake_table(ANISO, spec, fresh, "merl4d", progress=False, resume=False)
    assert np.array_equal(read(final).data, read(fresh).data)
    assert not list(tmp_path.glob(TEMP_PREFIX + "*"))


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test08_progress_bar_on_a_terminal_only():
    """brdfgen.tables.progress.Progress (now on tqdm): a bar with counts and rate on a
    terminal; silent in a pipe or log, when disabled, and during its delay."""
    out = _Terminal()
    bar = Progress(1000, "baking x", stream=out, delay=0.0)
    bar.update(0)
    bar.update(400)
    bar.update(1000)
    bar.close()
    text = out.getvalue()
    assert "baking x" in text and "100%" in text and "1.00k/1.00k" in text
    assert "cells/s" in text
    resumed = _Terminal()
    bar = Progress(1000, "baking y", stream=resumed, delay=0.0)
    bar.update(600)                         # the first report: work already done
    assert bar.done == 600
    bar.update(1000)
    bar.close()
    assert "1.00k/1.00k" in resumed.getvalue()
    for stream, kwargs in ((io.StringIO(), {}), (_Terminal(), {"enabled": False}),
                           (_Terminal(), {"delay": 3600.0})):
        bar = Progress(10, "x", stream=stream, **kwargs)
        bar.update(5)
        bar.update(10)
        bar.close()
        assert stream.getvalue() == "", kwargs


def test09_short_bake_prints_no_progress(tmp_path, capsys):
    bake_table(ANISO, table_spec(ANISO, (4, 6, 4, 6)), tmp_path / "s.brdf4d", "merl4d")
    assert capsys.readouterr().err == ""


def test10_bad_bake_input_is_named(tmp_path):
    iso_spec = table_spec(ISO, (4, 4, 8))
    with pytest.raises(InputError, match=r"^spec: the spec folds by isotropy"):
        bake_table(ANISO, iso_spec, tmp_path / "a.brdf4d", "merl4d")
    with pytest.raises(InputError, match=r"^format: 'tiff' is not one of"):
        bake_table(ISO, iso_spec, tmp_path / "a.tiff", "tiff")
    with pytest.raises(InputError, match=r"^chunk_bytes: 10 is below one cell"):
        bake_table(ISO, iso_spec, tmp_path / "a.brdf4d", "merl4d", chunk_bytes=10)
    with pytest.raises(InputError, match=r"^axes: axis 'theta_h' is not MERL's"):
        bake_table(ISO, iso_spec, tmp_path / "a.binary", "merl")
    with pytest.raises(InputError, match=r"^precision: 'half'"):
        bake_table(ISO, iso_spec, tmp_path / "a.brdf4d", "merl4d", precision="half")
    big = table_spec(ANISO, (90, 180, 90, 180), verify=False)
    with pytest.raises(InputError, match=r"^format: exr: a rusinkiewicz 90×180×90×180 .* table "
                       r"needs about 9\.\d+ GB in memory .* use format 'merl4d'"):
        bake_table(ANISO, big, tmp_path / "a.exr", "exr")
    assert not any(tmp_path.iterdir())               # nothing touched


def test11_journal_ranges_and_lock(tmp_path):
    assert missing_ranges([(0, 5), (10, 12), (4, 7)], 15) == [(7, 10), (12, 15)]
    assert missing_ranges([], 3) == [(0, 3)] and missing_ranges([(0, 3)], 3) == []
    a = PartialFile(tmp_path / "x.bin", "k" * 64, b"HEAD", 100, 10).open()
    with pytest.raises(InputError, match="another brdfgen process"):
        PartialFile(tmp_path / "x.bin", "k" * 64, b"HEAD", 100, 10).open()
    a.pwrite(4, b"abc")
    a.record(0, 4, force=True)
    a.abandon(keep=True)
    b = PartialFile(tmp_path / "x.bin", "k" * 64, b"HEAD", 100, 10).open()
    assert b.done == [(0, 4)]
    b.abandon(keep=True)
    # a different key, size or header never resumes another bake's file
    for args in (("j" * 64, b"HEAD", 100), ("k" * 64, b"HEAD", 120), ("k" * 64, b"HEAX", 100)):
        c = PartialFile(tmp_path / "x.bin", args[0], args[1], args[2], 10).open()
        assert c.done == []
        c.abandon(keep=False)


def test12_table_bake_driven_step_by_step_is_bake_table(tmp_path, runtime):
    """TableBake's steps as a cluster coordinator drives them — chunks computed elsewhere
    (here: by hand, out of order), written or recorded after a write into the shared
    partial file — give the file bake_table writes, and its fingerprint is the file's."""
    import pyopencl as cl
    from brdfgen.manifest import fingerprint
    from brdfgen.options import ModelOptions
    from brdfgen.tables.fingerprint import fingerprint_file
    from brdfgen.tables.kernel import TableKernel
    spec = table_spec(ANISO, (8, 12, 8, 12))
    options = ModelOptions()
    plan = tbake.check_bake(ANISO, spec, "merl4d", options, "float32", 16 << 10)
    ref = bake_table(ANISO, spec, tmp_path / "ref.brdf4d", "merl4d", progress=False)
    bake = tbake.TableBake(ANISO, spec, tmp_path / "t.brdf4d", "merl4d", options, "float32",
                           runtime.name, plan)
    with pytest.raises(brdfgen.BrdfgenError, match="not finished"):
        bake.fingerprint()
    assert bake.open() == [] and bake.resumed == 0
    chunks = bake.chunks(500)
    assert len(chunks) > 3 and sum(n for _, n in chunks) == spec.n_cells
    tk = TableKernel(runtime, ANISO, spec, options, "float32", None, bake.lobe_cache_nodes)
    shared = bake.shared()
    for k, (start, n) in enumerate(reversed(chunks)):
        dev = [cl.Buffer(runtime.context, cl.mem_flags.WRITE_ONLY, tk.capacity(n) * 4)
               for _ in spec.channels]
        host = [np.empty(n, np.float32) for _ in spec.channels]
        cl.wait_for_events(tbake.enqueue_chunk(tk, start, n, dev, host, np.dtype("float32")))
        if k % 2:                               # a worker wrote it into the shared file
            fd = os.open(shared["tmp"], os.O_RDWR)
            for offset, arr in shared["segments"](start, host):
                os.pwrite(fd, np.ascontiguousarray(arr).tobytes(), offset)
            os.close(fd)
            bake.record(start, n)
        else:
            bake.write(start, host)
    assert bake.done == spec.n_cells
    bake.commit()
    assert (tmp_path / "t.brdf4d").read_bytes() == ref.path.read_bytes()
    fp = bake.fingerprint()
    assert fp == fingerprint_file(ref.path)
    assert (fp["data_hash"], fp["summary"]) == fingerprint(read(ref.path))
    # abandoning a bake removes its partial file unless it is kept for a resume
    gone = tbake.TableBake(ANISO, spec, tmp_path / "u.brdf4d", "merl4d", options, "float32",
                           runtime.name, plan, resume=False)
    gone.open()
    assert gone.abandon() is False and not list(tmp_path.glob(TEMP_PREFIX + "*"))


@pytest.mark.parametrize("evaluation, options", [
    ("rows", PAPER_DEFAULTS),                                        # bake_table_rows
    ("cells", brdfgen.ModelOptions(**{**PAPER_DEFAULTS.to_dict(), "cosine": "view"})),
    ("rows", brdfgen.ModelOptions())])                               # refracted rows
def test13_work_group_size_changes_no_value(runtime, evaluation, options):
    """Each work item computes its cells alone: the launch's local size (None: the
    driver's choice; brdfgen/tables/kernel.py ROW_GROUP, CELL_GROUP) changes no bit, also
    for a chunk that is not a multiple of it."""
    import pyopencl as cl
    from brdfgen.lut import model_luts
    from brdfgen.model import TABLE_LOBE_CACHE_NODES
    from brdfgen.tables.kernel import TableKernel
    spec = table_spec(COATED, (6, 12, 6, 12), options=options, format="merl4d")
    tk = TableKernel(runtime, COATED, spec, options, "float32", model_luts(options, COATED),
                     lobe_cache_nodes=TABLE_LOBE_CACHE_NODES, evaluation=evaluation)
    start, n = 12 * 7, 12 * 23 + (5 if evaluation == "cells" else 0)
    out = {}
    for group in (None, 1, 8, 64):
        tk.group = group
        assert tk._work(n)[1] == (None if group is None else (group,))
        bufs = [cl.Buffer(runtime.context, cl.mem_flags.READ_WRITE, 4 * tk.capacity(n))
                for _ in range(3)]
        at = tk.enqueue(start, n, bufs)
        host = np.empty((3, tk.capacity(n)), np.float32)
        for c in range(3):
            cl.enqueue_copy(runtime.queue, host[c], bufs[c])
        out[group] = host[:, at:at + n]
    assert np.all(np.isfinite(out[None])) and np.any(out[None] > 0)
    for group in (1, 8, 64):
        assert out[group].tobytes() == out[None].tobytes(), group
