"""brdfgen.montecarlo: determinism (seed, chunking, work-group size), back-ends, shapes
and input validation."""

import numpy as np
import pytest

import brdfgen
from brdfgen.conventions import spherical_to_direction as sph
from brdfgen.errors import InputError
from brdfgen.montecarlo import RECORD_BLOCK, _eval_blocks, _forward, _stack, mc_albedo, \
    mc_evaluate, mc_lobe

STACK = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.05], "rotation_deg": 20},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0], "sigma_s": 0.5, "g": 0.6},
    {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 45}]}


@pytest.fixture(scope="module")
def material():
    return brdfgen.Material.from_dict(STACK)


def _pairs(n=5):
    rng = np.random.default_rng(3)
    wi = sph(np.radians(rng.uniform(0, 80, n)), rng.uniform(0, 2 * np.pi, n))
    wo = sph(np.radians(rng.uniform(0, 80, n)), rng.uniform(0, 2 * np.pi, n))
    return wi, wo


def test01_same_seed_same_bits(runtime, precision, material):
    wi, wo = _pairs()
    a = mc_evaluate(material, wi, wo, samples=300, seed=42, precision=precision)
    b = mc_evaluate(material, wi, wo, samples=300, seed=42, precision=precision)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = mc_evaluate(material, wi, wo, samples=300, seed=43, precision=precision)
    assert not np.any(c[0] == a[0])
    z = (c[0] - a[0]) / np.hypot(a[1], c[1])
    assert np.max(np.abs(z)) < 5.0
    al = [mc_albedo(material, wi[0], samples=5000, seed=1, precision=precision)
          for _ in range(2)]
    for k in ("total", "total_se", "by_depth", "by_depth_se", "count"):
        np.testing.assert_array_equal(al[0][k], al[1][k])


def test02_chunking_and_work_groups_do_not_change_bits(runtime, material):
    wi, wo = _pairs(3)
    ref = mc_evaluate(material, wi, wo, samples=700, seed=5)
    for chunk in (1, 3, 7, 1000):
        got = mc_evaluate(material, wi, wo, samples=700, seed=5, chunk=chunk)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
    st = _stack(material)
    s0 = _eval_blocks(st, wi, wo, 700, 5, "opencl", "float32", None, 64, None)
    s1 = _eval_blocks(st, wi, wo, 700, 5, "opencl", "float32", None, 64, 5, local_size=4)
    np.testing.assert_array_equal(s0[0], s1[0])
    n = 3 * RECORD_BLOCK + 123
    ref = mc_albedo(material, wi, samples=n, seed=9)
    for chunk in (RECORD_BLOCK, 2 * RECORD_BLOCK + 1, 10 ** 6):
        got = mc_albedo(material, wi, samples=n, seed=9, chunk=chunk)
        for k in ("total", "total_se", "by_depth", "by_depth_se", "count"):
            np.testing.assert_array_equal(got[k], ref[k])
    t0 = _forward(material, wi[:1], n, 9, "opencl", "float32", None, None, 100, bins=(4, 8))
    t1 = _forward(material, wi[:1], n, 9, "opencl", "float32", None, RECORD_BLOCK, 100,
                  bins=(4, 8), local_size=16)
    np.testing.assert_array_equal(t0.hist, t1.hist)
    np.testing.assert_array_equal(t0.moments, t1.moments)


def test03_numpy_backend_draws_the_same_samples(runtime, material):
    """The twin consumes the same random numbers: mc_evaluate and mc_albedo agree with the
    float64 kernel to rounding, not just statistically."""
    wi, wo = _pairs(2)
    a = mc_evaluate(material, wi, wo, samples=200, seed=3, backend="numpy")
    b = mc_evaluate(material, wi, wo, samples=200, seed=3, precision="float64")
    np.testing.assert_allclose(a[0], b[0], rtol=1e-9)
    np.testing.assert_allclose(a[1], b[1], rtol=1e-6)
    for chunk in (1, 2, 5):      # the twin's reduction is chunk-independent too
        e = mc_evaluate(material, wi, wo, samples=200, seed=3, backend="numpy", chunk=chunk)
        np.testing.assert_array_equal(e[0], a[0])
        np.testing.assert_array_equal(e[1], a[1])
    c = mc_albedo(material, wi[0], samples=3000, seed=3, backend="numpy")
    d = mc_albedo(material, wi[0], samples=3000, seed=3, precision="float64")
    np.testing.assert_allclose(c["by_depth"], d["by_depth"], rtol=1e-9)
    np.testing.assert_array_equal(c["count"], d["count"])
    lo = mc_lobe(material, wi[0], 4, 8, samples=3000, seed=3, backend="numpy")
    np.testing.assert_allclose(lo["energy"], c["by_depth"], rtol=1e-12)


def test04_shapes_and_horizon(runtime, material):
    wi = sph(np.radians([10.0, 40.0]), 0.0)[:, None, :]       # (2, 1, 3)
    wo = sph(np.radians(np.linspace(0, 80, 4)), np.pi)        # (4, 3)
    f, se = mc_evaluate(material, wi, wo, samples=64)
    assert f.shape == se.shape == (2, 4, 3) and f.dtype == np.float64
    assert np.all(f > 0) and np.all(se > 0)
    below = mc_evaluate(material, [0.0, 0.6, -0.8], [0.0, 0.0, 1.0], samples=16)
    assert below[0].shape == (3,) and np.all(below[0] == 0) and np.all(below[1] == 0)
    a = mc_albedo(material, np.stack([sph(0.3, 0.0), [0.0, 0.6, -0.8]]), samples=1000)
    assert a["total"].shape == (2, 3) and a["by_depth"].shape == (2, 2, 3)
    assert np.all(a["total"][1] == 0) and np.all(a["total"][0] > 0)
    assert mc_albedo(material, sph(0.3, 0.0), samples=100)["total"].shape == (3,)
    lo = mc_lobe(material, sph(0.3, 0.0), 5, 7, samples=1000)
    assert lo["values"].shape == (5, 7, 3) and lo["cov"].shape == (2, 2, 2)
    assert lo["mean"].shape == lo["mean_se"].shape == (2, 2)
    assert len(lo["theta_edges"]) == 6 and len(lo["phi_edges"]) == 8


@pytest.mark.parametrize("call,param", [
    (lambda m: mc_evaluate(m, [0, 0, 1], [0, 0, 1], samples=1), "samples"),
    (lambda m: mc_evaluate(m, [0, 0, 1], [0, 0, 1], samples=2.5), "samples"),
    (lambda m: mc_evaluate(m, [0, 0, 1], [0, 0, 1], seed=-1), "seed"),
    (lambda m: mc_evaluate(m, [0, 0, 1], [0, 0, 1], seed=1 << 64), "seed"),
    (lambda m: mc_evaluate(m, [0, 0, 2], [0, 0, 1]), "wi"),
    (lambda m: mc_evaluate(m, [0, 0, 1], np.zeros((2, 2))), "wo"),
    (lambda m: mc_evaluate(m, [0, 0, 1], [0, 0, 1], backend="cuda"), "backend"),
    (lambda m: mc_evaluate(m, [0, 0, 1], [0, 0, 1], precision="half"), "precision"),
    (lambda m: mc_evaluate(m, [0, 0, 1], [0, 0, 1], max_depth=0), "max_depth"),
    (lambda m: mc_evaluate(m, [0, 0, 1], [0, 0, 1], chunk=0), "chunk"),
    (lambda m: mc_evaluate(42, [0, 0, 1], [0, 0, 1]), "material"),
    (lambda m: mc_albedo(m, [0, 0, 1], samples=True), "samples"),
    (lambda m: mc_lobe(m, [[0, 0, 1], [0, 0, 1]]), "wi"),
    (lambda m: mc_lobe(m, [0, 0, -1]), "wi"),
    (lambda m: mc_lobe(m, [0, 0, 1], n_theta=0), "n_theta"),
    (lambda m: mc_lobe(m, [0, 0, 1], samples=10), "samples"),
])
def test05_bad_input(material, call, param):
    with pytest.raises(InputError) as exc:
        call(material)
    assert exc.value.parameter == param


def test06_accepts_a_dict(runtime):
    f, se = mc_evaluate(STACK, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], samples=32)
    assert f.shape == (3,) and np.all(f > 0)
