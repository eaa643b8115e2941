"""Temporary and journal files created safely (issue 15): the partial file and journal of
a streamed bake have predictable names, so links or files planted there are never
written through, a resume trusts only a private regular file, the final rename never
publishes a link, temporary names always fit the file system's limit, and paths with a
NUL character are refused."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from brdfgen import Material
from brdfgen.cli import main
from brdfgen.errors import InputError
from brdfgen.io import read, write
from brdfgen.io.atomic import TEMP_PREFIX, atomic_path, atomic_write_bytes
from brdfgen.tables import bake as tbake
from brdfgen.tables import bake_table, table_spec
from brdfgen.tables.journal import PartialFile

from damaged_files import small_dataset

ANISO = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                        "alpha": [0.5, 0.2], "rotation_deg": 25}]},
                           name="aniso")
RES = (6, 8, 6, 8)
SCENE = """[materials.paint]
layers = [{ type = "conductor", ior = "Au", alpha = [0.5, 0.2], rotation_deg = 25 }]

[[outputs]]
material = "paint"
kind = "table"
format = "merl4d"
resolution = [6, 8, 6, 8]
path = "out/paint.brdf4d"
"""


class Boom(Exception):
    pass


def _interrupted(monkeypatch, path: Path, spec, after: int = 2) -> list:
    """Bake ``path`` and fail after ``after`` chunks, keeping the partial file and its
    journal; returns their paths."""
    real = tbake.TableBake.write
    count = {"n": 0}

    def failing(bake, start, planes, **kw):
        if count["n"] == after:
            raise Boom()
        count["n"] += 1
        lease = real(bake, start, planes, **kw)
        bake.sync()
        return lease
    monkeypatch.setattr(tbake.TableBake, "write", failing)
    with pytest.raises(Boom):
        bake_table(ANISO, spec, path, "merl4d", progress=False, chunk_bytes=16 << 10)
    monkeypatch.undo()
    found = sorted(path.parent.glob(TEMP_PREFIX + "*"))
    assert [p.suffix for p in found] == [".part", ".journal"] or \
        sorted(p.suffix for p in found) == [".journal", ".part"]
    return sorted(found, key=lambda p: p.suffix != ".part")


def test01_planted_links_are_never_written_through(tmp_path, monkeypatch, capsys):
    """Both temporary names replaced by links to files elsewhere: bake --force leaves
    the targets alone and publishes a regular file (issue 15's attack)."""
    (tmp_path / "k.toml").write_text(SCENE)
    out = tmp_path / "out"
    spec = table_spec(ANISO, RES)
    part, journal = _interrupted(monkeypatch, out / "paint.brdf4d", spec)
    victims = [tmp_path / "victim-part", tmp_path / "victim-journal"]
    for victim, planted in zip(victims, (part, journal)):
        victim.write_text(f"precious {victim.name}")
        planted.unlink()
        planted.symlink_to(victim)
    assert main(["bake", str(tmp_path / "k.toml"), "--force", "--no-progress"]) == 0
    for victim in victims:
        assert victim.read_text() == f"precious {victim.name}"
    final = out / "paint.brdf4d"
    assert final.is_file() and not final.is_symlink()
    fresh = tmp_path / "fresh.brdf4d"
    bake_table(ANISO, spec, fresh, "merl4d", progress=False, resume=False)
    assert np.array_equal(read(final).data, read(fresh).data)
    assert not list(out.glob(TEMP_PREFIX + "*"))
    # and the next bake accepts the scene (the output is not a link to the victim)
    capsys.readouterr()
    assert main(["bake", str(tmp_path / "k.toml"), "--no-progress"]) == 0
    assert "skipped 1" in capsys.readouterr().err


@pytest.mark.parametrize("how", ["symlink", "hardlink", "foreign-size"])
def test02_a_resume_trusts_only_a_private_partial_file(tmp_path, monkeypatch, how):
    spec = table_spec(ANISO, RES)
    final = tmp_path / "t.brdf4d"
    part, journal = _interrupted(monkeypatch, final, spec)
    elsewhere = tmp_path / "elsewhere"
    before = part.read_bytes()
    if how == "symlink":
        part.rename(elsewhere)
        part.symlink_to(elsewhere)
    elif how == "hardlink":
        os.link(part, elsewhere)
    else:
        with open(part, "ab") as f:
            f.write(b"x")
    r = bake_table(ANISO, spec, final, "merl4d", progress=False, chunk_bytes=16 << 10)
    assert r.resumed_cells == 0 and r.computed_cells == spec.n_cells
    assert final.is_file() and not final.is_symlink()
    if how != "foreign-size":
        assert elsewhere.read_bytes() == before          # the other name was not written
    fresh = tmp_path / "fresh.brdf4d"
    bake_table(ANISO, spec, fresh, "merl4d", progress=False, resume=False)
    assert final.read_bytes() == fresh.read_bytes()


def test03_a_journal_that_is_a_link_or_a_fifo_is_replaced_not_used(tmp_path, monkeypatch):
    spec = table_spec(ANISO, RES)
    final = tmp_path / "t.brdf4d"
    part, journal = _interrupted(monkeypatch, final, spec)
    copy = tmp_path / "journal-copy"
    copy.write_bytes(journal.read_bytes())
    journal.unlink()
    journal.symlink_to(copy)
    r = bake_table(ANISO, spec, final, "merl4d", progress=False, chunk_bytes=16 << 10)
    assert r.resumed_cells == 0                           # a linked journal is not trusted
    assert copy.read_bytes().count(b"\n") >= 2            # and not written to
    part, journal = _interrupted(monkeypatch, tmp_path / "u.brdf4d", spec)
    journal.unlink()
    os.mkfifo(journal)
    r = bake_table(ANISO, spec, tmp_path / "u.brdf4d", "merl4d", progress=False)
    assert r.resumed_cells == 0 and not journal.exists()
    part, journal = _interrupted(monkeypatch, tmp_path / "v.brdf4d", spec)
    journal.unlink()
    journal.mkdir()
    with pytest.raises(InputError, match="journal"):
        bake_table(ANISO, spec, tmp_path / "v.brdf4d", "merl4d", progress=False)
    assert not (tmp_path / "v.brdf4d").exists()


def test04_the_rename_never_publishes_a_swapped_file(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    final = tmp_path / "x.bin"
    with pytest.raises(InputError, match="replaced"):
        with atomic_path(final) as tmp:
            tmp.write_bytes(b"new")
            tmp.unlink()
            tmp.symlink_to(victim)
    assert not final.exists() and not final.is_symlink()
    assert victim.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["victim"]
    p = PartialFile(tmp_path / "y.bin", "k" * 64, b"HEAD", 64, 4).open()
    p.pwrite(4, b"data")
    p.record(0, 4, force=True)
    os.unlink(p.tmp)
    p.tmp.symlink_to(victim)
    with pytest.raises(InputError, match="replaced"):
        p.commit()
    assert not (tmp_path / "y.bin").exists() and victim.read_text() == "precious"


@pytest.mark.parametrize("other", ["file", "gone", "link"])
def test04b_a_shared_cache_entry_may_be_replaced_or_evicted_by_another_process(
        tmp_path, monkeypatch, other):
    """In the instant after the rename another process may write the same cache entry (a
    regular file under the name) or evict it (no file): for a ``shared`` write that is
    their entry, kept as it is; for any other write it is an error and a foreign file is
    removed; a link under the name is removed in both cases."""
    import brdfgen.io.atomic as atomic
    victim = tmp_path / "victim"
    victim.write_text("precious")
    real_replace = os.replace

    def replace_then_race(src, dst):
        real_replace(src, dst)
        real_replace(dst, str(dst) + ".ours")   # kept: a new file may not reuse its inode
        if other == "file":
            Path(dst).write_bytes(b"their entry")
        elif other == "link":
            os.symlink(victim, dst)
    monkeypatch.setattr(atomic.os, "replace", replace_then_race)
    for shared in (True, False):
        final = tmp_path / f"entry-{shared}.bin"
        if shared and other != "link":
            atomic_write_bytes(final, b"ours", shared=True)
            assert (final.read_bytes() == b"their entry") if other == "file" \
                else not final.exists()
        else:
            with pytest.raises(InputError, match="swapped|removed"):
                atomic_write_bytes(final, b"ours", shared=shared)
            assert not final.exists() and not final.is_symlink()
    assert victim.read_text() == "precious"


@pytest.mark.parametrize("fmt,ext", [("merl4d", ".brdf4d"), ("npy", ".npy"),
                                     ("exr", ".exr"), ("header", ".h")])
def test05_long_legal_file_names(tmp_path, fmt, ext):
    """A 220-character name works for every format (temporary names are shortened to
    the file system's limit); the longest legal name works where no sidecar is needed."""
    limit = os.pathconf(tmp_path, "PC_NAME_MAX")
    ds = small_dataset()
    names = ["n" * (220 - len(ext)) + ext]
    if fmt != "npy":                                   # npy's sidecar adds ".json"
        names.append("l" * (limit - len(ext)) + ext)
    for name in names:
        assert len(os.fsencode(name)) <= limit
        write(tmp_path / name, ds, format=fmt)
        assert read(tmp_path / name).data.shape == ds.data.shape
    assert not list(tmp_path.glob(TEMP_PREFIX + "*"))


def test06_long_names_in_a_streamed_bake(tmp_path):
    spec = table_spec(ANISO, RES)
    limit = os.pathconf(tmp_path, "PC_NAME_MAX")
    for name in ("p" * 213 + ".brdf4d", "é" * ((limit - 7) // 2) + ".brdf4d"):
        assert len(os.fsencode(name)) <= limit
        tables = PartialFile(tmp_path / name, "k" * 64, b"", 0, 0)
        assert len(os.fsencode(tables.journal.name)) <= limit
        assert tables.tmp.name.startswith(TEMP_PREFIX) and tables.tmp.suffix == ".part"
        bake_table(ANISO, spec, tmp_path / name, "merl4d", progress=False)
        assert read(tmp_path / name).data.shape == spec.shape + (3,)
    # two long names with one start get different temporary names
    a = PartialFile(tmp_path / ("q" * 240 + "a.brdf4d"), "k" * 64, b"", 0, 0)
    b = PartialFile(tmp_path / ("q" * 240 + "b.brdf4d"), "k" * 64, b"", 0, 0)
    assert a.tmp != b.tmp


def test07_nul_in_a_path_is_an_input_error(tmp_path, capsys):
    ds = small_dataset()
    for call in (lambda: write(str(tmp_path / "a\0.npy"), ds),
                 lambda: read(str(tmp_path / "a\0.npy")),
                 lambda: atomic_write_bytes(str(tmp_path / "a\0b"), b"x"),
                 lambda: PartialFile(str(tmp_path / "a\0.brdf4d"), "k" * 64, b"", 0, 0)):
        with pytest.raises(InputError, match="NUL"):
            call()
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace('path = "out/paint.brdf4d"', 'path = "out/a\\u0000.brdf4d"'))
    assert main(["bake", str(scene), "--dry-run"]) == 2
    assert "outputs[0].path: 'out/a\\x00.brdf4d' contains a NUL character" in \
        capsys.readouterr().err


def test08_scene_bakes_with_long_names_and_finds_their_orphans(tmp_path, capsys):
    """The scene pipeline's staged names (LUTs, OpenEXR tables, copies) fit the name limit
    too, and the orphan clean-up recognises a shortened temporary name as this output's."""
    from brdfgen.scene import load_scene, orphans
    from brdfgen.scene.jobs import staged_name
    table = "t" * 220 + ".exr"
    lut = "l" * 220 + ".npy"
    (tmp_path / "s.toml").write_text(SCENE.replace('format = "merl4d"', 'format = "exr"')
                                     .replace('"out/paint.brdf4d"', f'"out/{table}"') +
                                     f'\n[[outputs]]\nkind = "lut"\nlut = "dfg"\nformat = "npy"\n'
                                     f'resolution = [8, 8]\nsamples = 4\npath = "out/{lut}"\n')
    assert main(["bake", str(tmp_path / "s.toml"), "--no-progress"]) == 0, \
        capsys.readouterr().err
    out = tmp_path / "out"
    assert read(out / table).data.shape == (6, 8, 6, 8, 3)
    assert read(out / lut).data.shape[:2] == (8, 8)
    assert not list(out.glob(TEMP_PREFIX + "*"))
    limit = os.pathconf(out, "PC_NAME_MAX")
    orphan = staged_name(out / table)
    assert len(os.fsencode(orphan.name)) + len(".json") <= limit and "~" in orphan.name
    orphan.write_bytes(b"left by a killed bake")
    assert orphans(load_scene(tmp_path / "s.toml")) == [orphan]
