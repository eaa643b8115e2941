"""The bounded on-disk caches (brdfgen/caches.py): least recently used entries go first,
the limit's setting, readers that lose an entry to eviction compute it again, every cache
writer prunes, and ``brdfgen cache info|clear``."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import brdfgen.caches as caches
import brdfgen.host_tables as ht
from brdfgen.cli import main
from brdfgen.errors import InputError

MIB = 1 << 20


def _entry(folder, key, size, mtime, sidecar=False):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{key}.npz"
    path.write_bytes(b"x" * size)
    paths = [path]
    if sidecar:
        paths.append(folder / f"{key}.npz.json")
        paths[-1].write_bytes(b"{}")
    for p in paths:
        os.utime(p, (mtime, mtime))
    return path


def test01_least_recently_used_entries_go_first(tmp_path):
    for i, key in enumerate(["c", "a", "d", "b"]):       # mtimes 1000, 1001, 1002, 1003
        _entry(tmp_path, key, 100, 1000 + i, sidecar=key == "a")
    assert caches.prune(tmp_path, limit=402) == []       # 4 x 100 + 2 bytes of sidecar
    assert caches.prune(tmp_path, limit=250) == ["c", "a"]
    # an entry is the file and its sidecar: both went
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.npz", "d.npz"]
    caches.entry_used(tmp_path / "d.npz")                # a read: d is now the newest
    assert caches.prune(tmp_path, limit=100) == ["b"]
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"]


def test02_the_entry_just_written_is_kept_and_others_make_room(tmp_path, monkeypatch):
    monkeypatch.setenv(caches.LIMIT_ENV, "1M")
    old = _entry(tmp_path, "old", 600_000, 1000)
    new = _entry(tmp_path, "new", 600_000, 900)           # older mtime, but just written
    assert caches.entry_written(new) == ["old"]
    assert new.exists() and not old.exists()
    big = _entry(tmp_path, "big", 2 * MIB, 2000)          # alone above the limit: stays
    assert caches.entry_written(big) == ["new"] and big.exists()


def test03_stale_temporary_files_go_live_ones_stay(tmp_path):
    from brdfgen.io.atomic import TEMP_PREFIX
    live = tmp_path / f"{TEMP_PREFIX}live.npz"
    stale = tmp_path / f"{TEMP_PREFIX}stale.npz"
    for p in (live, stale):
        p.write_bytes(b"x" * 1000)
    old = os.path.getmtime(live) - caches.STALE_TEMP_SECONDS - 10
    os.utime(stale, (old, old))
    assert caches.prune(tmp_path, limit=MIB) == []
    assert live.exists() and not stale.exists()


@pytest.mark.parametrize("text, size", [("1048576", MIB), ("2G", 2 << 30), ("500M", 500 * MIB),
                                        ("1.5GiB", 3 << 29), (" 64 mb ", 64 * MIB),
                                        ("1T", 1 << 40)])
def test04_limit_parsing(monkeypatch, text, size):
    monkeypatch.setenv(caches.LIMIT_ENV, text)
    assert caches.cache_limit() == size


@pytest.mark.parametrize("text", ["12", "0", "-1G", "lots", "2X", "1e9", "2P5", "2048P"])
def test05_a_bad_limit_is_an_input_error_naming_the_variable(monkeypatch, text):
    monkeypatch.setenv(caches.LIMIT_ENV, text)
    with pytest.raises(InputError, match=caches.LIMIT_ENV) as exc:
        caches.cache_limit()
    assert exc.value.parameter == caches.LIMIT_ENV


def test06_default_limit_and_folders(monkeypatch, tmp_path):
    monkeypatch.delenv(caches.LIMIT_ENV, raising=False)
    assert caches.cache_limit() == caches.DEFAULT_LIMIT
    monkeypatch.setenv("BRDFGEN_CACHE_DIR", str(tmp_path))
    from brdfgen.calibrated.cache import cache_dir as calibrations_dir
    from brdfgen.lut.model import cache_dir as luts_dir
    assert (luts_dir(), ht.host_tables_dir(), calibrations_dir()) == \
        tuple(tmp_path / n for n in caches.CACHE_NAMES)
    monkeypatch.delenv("BRDFGEN_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert caches.cache_folder("luts") == tmp_path / "xdg" / "brdfgen" / "luts"
    with pytest.raises(InputError, match="cache"):
        caches.cache_folder("pocl")


@pytest.fixture
def host_cache(tmp_path, monkeypatch):
    d = tmp_path / "host-tables"
    monkeypatch.setattr(ht, "host_tables_dir", lambda: d)
    monkeypatch.setattr(ht, "_MEMO", {})
    monkeypatch.setenv(caches.LIMIT_ENV, "1M")
    return d


def _tables(seed):
    return (np.full(50_000, float(seed)),)                 # 400 kB per entry


def test07_host_table_writes_keep_the_folder_within_the_limit(host_cache):
    for seed in range(5):
        ht.cached_host_tables("t", (seed,), ("a",), lambda s=seed: _tables(s), __file__)
    assert len(list(host_cache.glob("t-*.npz"))) == 2    # 2 x 400 kB fit in 1 MiB
    # the newest two stay: reading them costs no computation
    ht._MEMO.clear()
    for seed in (3, 4):
        got = ht.cached_host_tables("t", (seed,), ("a",), lambda: pytest.fail("computed"),
                                    __file__)
        assert got[0][0] == seed


def test08_a_host_table_evicted_under_its_reader_is_computed_again(host_cache, monkeypatch):
    ht.cached_host_tables("t", (7,), ("a",), lambda: _tables(7), __file__)
    ht._MEMO.clear()
    real_read = ht._read

    def evicted_then_read(path, names):
        path.unlink()                  # another process evicts it after is_file() said yes
        return real_read(path, names)
    monkeypatch.setattr(ht, "_read", evicted_then_read)
    calls = []
    got = ht.cached_host_tables("t", (7,), ("a",), lambda: calls.append(1) or _tables(7),
                                __file__)
    assert calls == [1] and got[0][0] == 7.0


def test09_a_model_lut_evicted_under_its_reader_is_baked_again(runtime, tmp_path, monkeypatch):
    import brdfgen.lut.model as model
    monkeypatch.setenv("BRDFGEN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(model, "_MEMO", {})
    a = model.model_lut("tir", resolution=(5, 4, 3), samples=6)
    monkeypatch.setattr(model, "_MEMO", {})
    path = model.cache_path("tir", (5, 4, 3), 6)
    real_read = model._read

    def evicted_then_read(p, spec_hash):
        for f in (p, p.with_name(p.name + ".json")):
            f.unlink()
        return real_read(p, spec_hash)
    monkeypatch.setattr(model, "_read", evicted_then_read)
    b = model.model_lut("tir", resolution=(5, 4, 3), samples=6)
    assert b.data.tobytes() == a.data.tobytes() and path.is_file()


def test09b_a_model_lut_in_memory_is_written_back_not_baked_again(runtime, tmp_path,
                                                                   monkeypatch):
    """A LUT this process holds in memory whose cache file was evicted is written back
    from memory (before: baked again, seconds for the default sizes)."""
    import brdfgen.lut.model as model
    monkeypatch.setenv("BRDFGEN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(model, "_MEMO", {})
    a = model.model_lut("tir", resolution=(5, 4, 3), samples=6)
    path = model.cache_path("tir", (5, 4, 3), 6)
    for f in (path, path.with_name(path.name + ".json")):
        f.unlink()

    def no_bake(*args, **kwargs):
        raise AssertionError("baked again")
    monkeypatch.setattr(model, "bake_spec", no_bake)
    b = model.model_lut("tir", resolution=(5, 4, 3), samples=6)
    assert b is a and path.is_file()
    assert model._read(path, a.meta["spec_hash"]).data.tobytes() == a.data.tobytes()


_WORKER = """
import sys
from pathlib import Path
import numpy as np
import brdfgen.host_tables as ht
ht.host_tables_dir = lambda: Path(sys.argv[1])
start = int(sys.argv[2])
for i in range(60):
    seed = (start + i) % 9           # both workers write and read the same nine keys
    ht._MEMO.clear()
    got = ht.cached_host_tables("t", (seed,), ("a",),
                                lambda: (np.full(50_000, float(seed)),), ht.__file__)
    assert got[0].shape == (50_000,) and np.all(got[0] == seed), seed
"""


def test10_processes_sharing_a_cache_survive_each_others_eviction(tmp_path):
    env = dict(os.environ, **{caches.LIMIT_ENV: "1M"})
    procs = [subprocess.Popen([sys.executable, "-c", _WORKER, str(tmp_path), str(k)], env=env,
                              stderr=subprocess.PIPE) for k in (0, 4)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err.decode()
    assert sum(f.stat().st_size for f in tmp_path.iterdir()) <= 2 * MIB


def test11_cli_info_and_clear(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("BRDFGEN_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv(caches.LIMIT_ENV, "3G")
    _entry(tmp_path / "luts", "fgd-1", 1000, 1000, sidecar=True)
    _entry(tmp_path / "host-tables", "refracted-1", 2000, 1000)
    _entry(tmp_path / "host-tables", "refracted-2", 3000, 1000)
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert "limit per cache 3 GiB" in out and str(tmp_path) in out
    lines = {line.split()[0]: line.split()[1:] for line in out.splitlines()[1:]}
    assert lines["luts"][:4] == ["1", "entries", "2", "files"]
    assert lines["host-tables"][:2] == ["2", "entries"] and "4.88 KiB" in " ".join(lines["host-tables"])
    assert lines["calibrations"][:2] == ["0", "entries"]
    assert main(["cache", "clear", "host-tables"]) == 0
    assert "cleared host-tables: 2 entries" in capsys.readouterr().out
    assert not list((tmp_path / "host-tables").iterdir())
    assert len(list((tmp_path / "luts").iterdir())) == 2
    assert main(["cache", "clear"]) == 0
    assert not list((tmp_path / "luts").iterdir())


def test12_cli_bad_name_or_limit_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("BRDFGEN_CACHE_DIR", str(tmp_path))
    _entry(tmp_path / "luts", "fgd-1", 10, 1000)
    assert main(["cache", "clear", "pocl"]) == 2
    assert "'pocl' is not a cache" in capsys.readouterr().err
    monkeypatch.setenv(caches.LIMIT_ENV, "tiny")
    assert main(["cache", "info"]) == 2
    assert caches.LIMIT_ENV in capsys.readouterr().err
    assert (tmp_path / "luts" / "fgd-1.npz").exists()       # nothing lost


def test12b_a_bad_limit_stops_a_bake_before_any_work(tmp_path, monkeypatch, capsys):
    """The limit is checked when a command starts: a bake with a bad limit exits 2 naming
    the variable and writes nothing (before, it failed only at the first cache write)."""
    from pathlib import Path
    scene = tmp_path / "scene.toml"
    scene.write_text((Path(__file__).resolve().parents[1] / "examples" / "scene.toml")
                     .read_text())
    monkeypatch.setenv("BRDFGEN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv(caches.LIMIT_ENV, "2X")
    assert main(["bake", str(scene), "--no-progress"]) == 2
    assert caches.LIMIT_ENV in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.toml"]


def test12_a_write_lists_the_folder_only_when_it_may_be_over_the_limit(tmp_path, monkeypatch):
    """Listing a folder is one stat per file (a cache used for months holds ~10⁴): after
    one listing a process lists it again only once RESCAN_SECONDS have passed or what it
    wrote since could take it over the limit -- the limit still holds for its own writes."""
    monkeypatch.setenv(caches.LIMIT_ENV, "1M")
    listed = []
    real = caches.entries
    monkeypatch.setattr(caches, "entries", lambda folder: listed.append(1) or real(folder))
    first = _entry(tmp_path, "first", 100_000, 1000)
    assert caches.entry_written(first) == [] and len(listed) == 1
    for k in range(5):                                   # 5 × 100 kB more: under 1 MiB
        assert caches.entry_written(_entry(tmp_path, f"e{k}", 100_000, 1001 + k)) == []
    assert len(listed) == 1
    big = _entry(tmp_path, "big", 600_000, 2000)         # 1.2 MB with it: listed, pruned
    assert caches.entry_written(big) == ["first", "e0"] and len(listed) == 2
    assert sum(f.stat().st_size for f in tmp_path.iterdir()) <= MIB
    monkeypatch.setattr(caches.time, "monotonic", lambda: 1e12)   # the interval is over
    caches.entry_written(_entry(tmp_path, "late", 10, 3000))
    assert len(listed) == 3
