"""Counter-based RNG of the Monte Carlo reference: NumPy Philox4x32-10 against the
Random123 known answers and, bit for bit, against PyOpenCL's copy on the device."""

import numpy as np
import pyopencl as cl
import pyopencl.array as cla
import pytest

from brdfgen.reference import mc_rng

# Random123 kat_vectors, "philox4x32 10": counter, key, expected output.
KAT = [
    ((0, 0, 0, 0), (0, 0), (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
    ((0xFFFFFFFF,) * 4, (0xFFFFFFFF,) * 2, (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
    ((0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344), (0xA4093822, 0x299F31D0),
     (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1)),
]


@pytest.mark.parametrize("ctr,key,expected", KAT)
def test01_numpy_philox_known_answers(ctr, key, expected):
    got = mc_rng.mc_philox4x32(np.array([ctr], np.uint32), np.array(key, np.uint32))
    assert got.dtype == np.uint32
    assert tuple(int(x) for x in got[0]) == expected


def test02_numpy_philox_matches_device_bit_for_bit(runtime, rng):
    n = 20000
    ctr = rng.integers(0, 1 << 32, size=(n, 4), dtype=np.uint64).astype(np.uint32)
    ctr[:100, 1:] = 0                          # small counters, as the walks use them
    ctr[100:200] = 0xFFFFFFFF
    key = np.array([0x12345678, 0x9ABCDEF0], np.uint32)
    k = runtime.kernel("mc_probe.cl", "mc_philox_words", "float32")
    q = runtime.queue
    ins = [cla.to_device(q, np.ascontiguousarray(ctr[:, j])) for j in range(4)]
    outs = [cla.empty(q, n, np.uint32) for _ in range(4)]
    k(q, (n,), None, *[a.data for a in ins], np.uint32(key[0]), np.uint32(key[1]),
      *[a.data for a in outs], np.uint32(n))
    dev = np.stack([a.get() for a in outs], -1)
    np.testing.assert_array_equal(dev, mc_rng.mc_philox4x32(ctr, key))


def test03_uniforms_identical_on_device_and_twin(runtime, precision, rng):
    """mc_rng_next4 twice: the same 8 numbers in both precisions and in the twin."""
    n = 5000
    stream = rng.integers(0, 1 << 32, n, dtype=np.uint64).astype(np.uint32)
    sample = np.arange(n, dtype=np.uint32)
    key0, key1 = 0xDEADBEEF, 7
    k = runtime.kernel("mc_probe.cl", "mc_probe_rng", precision)
    q = runtime.queue
    out = cla.empty(q, n * 8, np.dtype(precision))
    k(q, (n,), None, cla.to_device(q, stream).data, cla.to_device(q, sample).data,
      np.uint32(mc_rng.MC_TAG_FORWARD), np.uint32(key0), np.uint32(key1), out.data,
      np.uint32(n))
    cl.enqueue_barrier(q)
    dev = out.get().reshape(n, 8).astype(np.float64)
    g = mc_rng.mc_rng_init(stream, sample, mc_rng.MC_TAG_FORWARD, key0, key1)
    lanes = np.arange(n)
    twin = np.concatenate([mc_rng.mc_rng_next4(g, lanes), mc_rng.mc_rng_next4(g, lanes)], -1)
    np.testing.assert_array_equal(dev, twin)          # exact: 24-bit values
    assert np.all(g.event == 2)


def test04_uniform_range_and_resolution():
    x = np.array([0, 0xFF, 0x100, 0xFFFFFFFF], np.uint32)
    u = mc_rng.mc_uniform(x)
    assert u[0] == 0.0 and u[1] == 0.0 and u[2] == 2.0 ** -24
    assert u[3] == 1.0 - 2.0 ** -24 and np.all(u < 1.0)
    assert np.all(u.astype(np.float32).astype(np.float64) == u)   # exact in float32


def test05_lanes_draw_independently():
    """Advancing some lanes never changes another lane's numbers (masking is safe)."""
    g1 = mc_rng.mc_rng_init(np.zeros(4), np.arange(4), 0, 1, 2)
    g2 = mc_rng.mc_rng_init(np.zeros(4), np.arange(4), 0, 1, 2)
    mc_rng.mc_rng_next4(g1, [0, 2])
    a = mc_rng.mc_rng_next4(g1, [1, 3])
    b = mc_rng.mc_rng_next4(g2, [1, 3])
    np.testing.assert_array_equal(a, b)
    assert list(g1.event) == [1, 1, 1, 1]


def test06_streams_and_seeds_are_distinct():
    """Different samples, streams, tags and seeds give unrelated numbers."""
    base = mc_rng.mc_rng_next4(mc_rng.mc_rng_init(np.zeros(4096), np.arange(4096), 0, 0, 0),
                               np.arange(4096))
    for g in (mc_rng.mc_rng_init(np.ones(4096), np.arange(4096), 0, 0, 0),
              mc_rng.mc_rng_init(np.zeros(4096), np.arange(4096), 1, 0, 0),
              mc_rng.mc_rng_init(np.zeros(4096), np.arange(4096), 0, *mc_rng.seed_key(1))):
        other = mc_rng.mc_rng_next4(g, np.arange(4096))
        assert abs(np.corrcoef(base.ravel(), other.ravel())[0, 1]) < 0.03
        assert np.count_nonzero(base == other) < 10
    # uniform enough: each quarter of [0, 1) holds ~1/4 of the numbers
    h = np.histogram(base, bins=4, range=(0, 1))[0] / base.size
    assert np.all(np.abs(h - 0.25) < 0.01)
    assert np.array_equal(mc_rng.seed_key((5 << 32) + 9), np.array([9, 5], np.uint32))
