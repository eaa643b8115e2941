"""brdfgen.lut.model_lut: the layered model's FGD/TIR LUTs, baked once, then a cache read."""


import numpy as np
import pytest

import brdfgen.lut.model as model
from brdfgen.errors import InputError
from brdfgen.lut import model_lut, pack_for_device
from brdfgen.reference.lut_lookup import lut_lookup3, lut_lookup4


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BRDFGEN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(model, "_MEMO", {})
    return tmp_path / "luts"


def test01_baked_once_then_read(runtime, cache, monkeypatch):
    ds = model_lut("tir", resolution=(5, 4, 3), samples=6)
    files = sorted(p.name for p in cache.iterdir())
    assert len(files) == 2 and files[0].startswith("tir-") and files[0].endswith(".npy")
    assert files[1] == files[0] + ".json"
    assert model.cache_path("tir", (5, 4, 3), 6).name == files[0]
    monkeypatch.setattr(model, "_MEMO", {})

    def no_bake(*a, **k):
        raise AssertionError("baked again")
    monkeypatch.setattr(model, "bake_spec", no_bake)
    again = model_lut("tir", resolution=(5, 4, 3), samples=6)
    assert again.data.tobytes() == ds.data.tobytes() and again.meta == ds.meta
    assert model_lut("tir", resolution=(5, 4, 3), samples=6) is again      # in memory


def test02_each_setting_has_its_own_file_and_damage_is_rebaked(runtime, cache, monkeypatch):
    a = model_lut("fgd", resolution=(3, 3, 4, 3), samples=5)
    b = model_lut("fgd", resolution=(3, 4, 4, 3), samples=5)
    assert a.data.shape != b.data.shape and len(list(cache.glob("fgd-*.npy"))) == 2
    path = model.cache_path("fgd", (3, 3, 4, 3), 5)
    path.write_bytes(path.read_bytes()[:-8])                  # truncated: sidecar hash fails
    monkeypatch.setattr(model, "_MEMO", {})
    c = model_lut("fgd", resolution=(3, 3, 4, 3), samples=5)
    assert c.data.tobytes() == a.data.tobytes()


def test03_packed_for_the_layered_model(runtime, cache):
    """pack_for_device(model_lut(name)) is what the layered kernels and twin look up."""
    fgd = model_lut("fgd", resolution=(4, 4, 5, 4), samples=6)
    tir = model_lut("tir", resolution=(4, 4, 3), samples=6)
    for ds, lookup in ((fgd, lut_lookup4), (tir, lut_lookup3)):
        packed = pack_for_device(ds)
        assert packed.dtype == np.float64 and packed[0] == len(ds.axes)
        grids = [g.ravel() for g in np.meshgrid(*[a.values for a in ds.axes], indexing="ij")]
        np.testing.assert_allclose(lookup(packed, *grids), ds.data.ravel(), atol=1e-15)


def test04_only_model_luts(cache):
    with pytest.raises(InputError) as exc:
        model_lut("kulla_conty")
    assert exc.value.parameter == "name"


@pytest.mark.slow
def test05_default_bakes_are_valid_and_cached(runtime, cache, monkeypatch):
    """The default FGD and TIR bakes, as the layered model first needs them: values in
    [0, 1], and a new process (memo cleared) reads them back without baking.  Their bake
    times are reported by `brdfgen bench perf`, not asserted here."""
    for name in ("fgd", "tir"):
        ds = model_lut(name)
        assert np.all((ds.data >= 0.0) & (ds.data <= 1.0))
        model.__dict__["_MEMO"].clear()
        with monkeypatch.context() as mp:
            mp.setattr(model, "bake_spec", lambda *a, **k: pytest.fail("baked again"))
            again = model_lut(name)
        np.testing.assert_array_equal(again.data, ds.data)
