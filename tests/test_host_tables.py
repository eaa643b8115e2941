"""The on-disk cache of per-material host tables (brdfgen/host_tables.py): the refracted
lobes' tables come back bit for bit in a new process, a damaged file is computed again,
an unwritable folder keeps them in memory with one warning, and the key follows every
input."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

import brdfgen.host_tables as ht
from brdfgen.material import BrdfgenWarning, Material
from brdfgen.options import ModelOptions

LAYERS = [{"type": "dielectric", "ior": 1.5, "alpha": 0.2},
          {"type": "conductor", "ior": "Au", "alpha": 0.3}]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    # only the host tables move (the model LUTs stay where the suite has them baked)
    d = tmp_path / "host-tables"
    monkeypatch.setattr(ht, "host_tables_dir", lambda: d)
    monkeypatch.setattr(ht, "_MEMO", {})
    return d


def _counted(calls, arrays):
    def compute():
        calls.append(1)
        return arrays
    return compute


def test01_refracted_tables_come_back_bit_for_bit_from_another_process(cache):
    from brdfgen.refracted import refracted_tables
    m = Material.from_dict({"layers": LAYERS})
    cache_a, ms_a = refracted_tables(m, ModelOptions())
    files = list(cache.glob("refracted-*.npz"))
    assert len(files) == 1
    code = ("import sys, numpy as np\nfrom pathlib import Path\n"
            "import brdfgen.host_tables as ht\n"
            "ht.host_tables_dir = lambda: Path(sys.argv[2])\n"
            "from brdfgen.material import Material\nfrom brdfgen.options import ModelOptions\n"
            "import brdfgen.reference.refracted as r\n"
            "r.refracted_cap_table = None   # would fail if the tables were computed\n"
            "from brdfgen.refracted import refracted_tables\n"
            f"c, ms = refracted_tables(Material.from_dict({{'layers': {LAYERS!r}}}), "
            "ModelOptions())\n"
            "np.save(sys.argv[1], np.concatenate([c.ravel(), ms]))\n")
    out = cache.parent / "b.npy"
    subprocess.run([sys.executable, "-c", code, str(out), str(cache)], check=True)
    np.testing.assert_array_equal(np.load(out), np.concatenate([cache_a.ravel(), ms_a]))
    assert not cache_a.flags.writeable and not ms_a.flags.writeable


def test02_a_damaged_file_is_computed_again(cache):
    calls = []
    arrays = (np.arange(6.0), np.ones(3))
    a = ht.cached_host_tables("t", (b"x",), ("a", "b"), _counted(calls, arrays), __file__)
    (path,) = cache.glob("t-*.npz")
    path.write_bytes(path.read_bytes()[:40])          # truncated
    ht._MEMO.clear()
    b = ht.cached_host_tables("t", (b"x",), ("a", "b"), _counted(calls, arrays), __file__)
    assert len(calls) == 2
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    ht._MEMO.clear()
    c = ht.cached_host_tables("t", (b"x",), ("a", "b"), _counted(calls, arrays), __file__)
    assert len(calls) == 2 and np.array_equal(c[0], arrays[0])   # rewritten whole


def test03_an_unwritable_folder_warns_once_and_keeps_them_in_memory(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setattr(ht, "host_tables_dir", lambda: blocker / "host-tables")
    monkeypatch.setattr(ht, "_MEMO", {})
    monkeypatch.setattr(ht, "_WARNED", set())
    calls = []
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        for _ in range(3):
            t = ht.cached_host_tables("t", (b"y",), ("a",), _counted(calls, (np.zeros(2),)),
                                      __file__)
        ht._MEMO.clear()
        ht.cached_host_tables("t", (b"z",), ("a",), _counted(calls, (np.zeros(2),)), __file__)
    assert len(calls) == 2 and t[0].shape == (2,)
    msgs = [str(x.message) for x in w if issubclass(x.category, BrdfgenWarning)]
    assert len(msgs) == 1 and "cannot be written" in msgs[0]


def test04_the_key_follows_every_input(cache):
    calls = []
    lut = np.linspace(0.0, 1.0, 7)
    lut.setflags(write=False)
    parts = [(b"m", 3, lut), (b"m", 3, lut.copy()), (b"n", 3, lut), (b"m", 4, lut),
             (b"m", 3, lut + np.r_[0, 0, 0, 0, 0, 0, 1e-9])]
    for p in parts:
        ht.cached_host_tables("t", p, ("a",), _counted(calls, (np.zeros(1),)), __file__)
    # the copy is the same content: the same key; the others differ
    assert len(calls) == 4
    assert len(list(cache.glob("t-*.npz"))) == 4
    ht.cached_host_tables("u", parts[0], ("a",), _counted(calls, (np.zeros(1),)), __file__)
    assert len(calls) == 5                              # another kind
