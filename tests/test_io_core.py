"""Dataset, axes, sampling and the generic writers (npy, EXR), atomic writes."""

import numpy as np
import pytest

from brdfgen.io import Axis, Dataset, read, write
from brdfgen.io.atomic import TEMP_PREFIX, atomic_path
from brdfgen.errors import InputError


def _ds(dtype=np.float32):
    axes = [Axis.regular("cos_theta", 0.0, 1.0, 16),
            Axis.regular("alpha", 1e-3, 1.0, 9, warp="sqrt", sampling="nodes"),
            Axis.regular("eta", 1.0, 3.0, 4)]
    data = np.random.default_rng(0).random((16, 9, 4, 2)).astype(dtype)
    return Dataset(data, axes, ("scale", "bias"), {"lut": "test", "samples": 64, "x": 0.1})


@pytest.mark.parametrize("ext,pixel", [(".npy", None), (".exr", "float"), (".exr", "half")])
def test01_round_trip(tmp_path, ext, pixel):
    ds = _ds()
    p = tmp_path / f"a{ext}"
    write(p, ds, **({"pixel_type": pixel} if pixel else {}))
    back = read(p)
    want = ds.data.astype(np.float16) if pixel == "half" else ds.data
    assert back.data.dtype == want.dtype and np.array_equal(back.data, want)
    assert back.meta == ds.meta and back.channels == ds.channels
    for a, b in zip(ds.axes, back.axes):
        assert (a.name, a.warp, a.sampling, a.range) == (b.name, b.warp, b.sampling, b.range)
        assert np.array_equal(a.values, b.values)
    assert not list(tmp_path.glob(TEMP_PREFIX + "*"))


def test02_npy_float64_round_trip(tmp_path):
    ds = _ds(np.float64)
    write(tmp_path / "a.npy", ds)
    assert np.array_equal(read(tmp_path / "a.npy").data, ds.data)


def test03_sample_hits_samples_and_is_linear_in_warped_coordinates():
    ds = _ds(np.float64)
    a0, a1, a2 = ds.axes
    got = ds.sample(cos_theta=a0.values[5], alpha=a1.values[3], eta=a2.values[2])
    np.testing.assert_allclose(got, ds.data[5, 3, 2], rtol=1e-12)
    # a function linear in (cos θ, sqrt α, η) is reproduced exactly between samples
    f = lambda c, a, e: 2 * c - 3 * np.sqrt(a) + 0.5 * e  # noqa: E731
    C, A, E = np.meshgrid(a0.values, a1.values, a2.values, indexing="ij")
    lin = Dataset(np.stack([f(C, A, E)] * 2, -1), ds.axes, ds.channels)
    rng = np.random.default_rng(1)
    c = rng.uniform(a0.values[0], a0.values[-1], 500)
    a = rng.uniform(a1.values[0], a1.values[-1], 500)
    e = rng.uniform(a2.values[0], a2.values[-1], 500)
    np.testing.assert_allclose(lin.sample(cos_theta=c, alpha=a, eta=e)[:, 0], f(c, a, e),
                               atol=1e-12)
    near = lin.sample(method="nearest", cos_theta=a0.values[2] + 1e-4, alpha=a1.values[1],
                      eta=a2.values[3])
    np.testing.assert_allclose(near, lin.data[2, 1, 3])
    with pytest.raises(InputError, match="missing"):
        ds.sample(cos_theta=0.5)


def test04_periodic_axis_wraps():
    ax = Axis.regular("phi_d", 0.0, np.pi, 8, periodic=True)
    data = np.arange(8.0)[:, None]
    ds = Dataset(data, [ax], ("R",))
    # between the last and the first sample, half-way: average of 7 and 0
    assert ds.sample(phi_d=np.pi)[0] == pytest.approx(3.5)
    assert ds.sample(phi_d=ax.values[3] + np.pi)[0] == pytest.approx(3.0)


def test05_atomic_write_keeps_old_file_on_failure(tmp_path):
    p = tmp_path / "x.bin"
    p.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            tmp.write_bytes(b"half-writ")
            raise RuntimeError("interrupted")
    assert p.read_bytes() == b"old"
    assert not list(tmp_path.glob(TEMP_PREFIX + "*"))


def test06_npy_sidecar_mismatch_detected(tmp_path):
    ds = _ds()
    write(tmp_path / "a.npy", ds)
    np.save(tmp_path / "a.npy", ds.data * 2)
    with pytest.raises(InputError, match="does not match"):
        read(tmp_path / "a.npy")


def test07_unknown_extension(tmp_path):
    with pytest.raises(InputError, match="cannot tell the format"):
        write(tmp_path / "a.xyz", _ds())


def test08_descending_axis_samples_correctly():
    """Axes may run downward (a LUT in top-down row order): sampling still hits cells."""
    ax = Axis("alpha", np.array([1.0, 0.75, 0.5, 0.25]), "linear", "nodes", (1.0, 0.25))
    ds = Dataset(np.array([[4.0], [3.0], [2.0], [1.0]]), [ax], ("E",))
    assert ds.sample(alpha=0.75)[0] == pytest.approx(3.0)
    assert ds.sample(alpha=0.625)[0] == pytest.approx(2.5)


def test09_sample_skips_cells_without_a_value():
    """skip_negative (the table lookups' mode): a negative cell ("no value") is left out
    and the other corners' weights renormalised; without it the lookup is plain
    multilinear; no valid corner, or a nearest cell without a value, gives 0."""
    ax = Axis("alpha", np.array([0.0, 1.0, 2.0, 3.0]), "linear", "nodes", (0.0, 3.0))
    ds = Dataset(np.array([[2.0], [-1.0], [4.0], [-1.0]]), [ax], ("f",))
    assert ds.sample(alpha=0.25)[0] == pytest.approx(0.75 * 2.0 - 0.25)
    assert ds.sample(alpha=0.25, skip_negative=True)[0] == pytest.approx(2.0)
    assert ds.sample(alpha=1.5, skip_negative=True)[0] == pytest.approx(4.0)
    assert ds.sample(alpha=3.0, skip_negative=True)[0] == 0.0
    assert ds.sample("nearest", alpha=1.1, skip_negative=True)[0] == 0.0
    assert ds.sample("nearest", alpha=1.1)[0] == -1.0
