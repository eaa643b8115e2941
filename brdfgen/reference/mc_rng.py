"""Twin of ``kernels/mc_rng.h``: Random123 Philox4x32-10 and the uniforms drawn from it.

Philox4x32-10 (Salmon et al. 2011, "Parallel random numbers: as easy as 1, 2, 3") written
with NumPy uint64 products, vectorised over any number of counters, bit-identical to the
copy PyOpenCL ships (tests/test_mc_rng.py checks it against the device and the
Random123 known-answer vectors).  Counter = (stream, sample, event, tag), key = the
64-bit seed split into two words; see the header for why.

Why our own twin and not numpy.random.Philox: numpy's bit generator is Philox4x64-10, not
the 4x32-10 variant the kernel (and PyOpenCL's copy) uses, and it draws a stream from one
counter at a time.  The twin must give, vectorised over millions of counters at once, the
very words and uniforms the OpenCL kernel draws for each (stream, sample, event, tag) --
the house rule that every kernel function has a float64 NumPy twin of the same name.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines

__all__ = ["MC_TAG_EVAL", "MC_TAG_FORWARD", "PHILOX_M4x32", "PHILOX_W32", "mc_philox4x32",
           "mc_uniform", "seed_key", "McRng", "mc_rng_init", "mc_rng_next4"]

#: counter tags of the estimators (read from kernels/mc_rng.h)
MC_TAG_EVAL = header_defines("mc_rng.h")["MC_TAG_EVAL"]
MC_TAG_FORWARD = header_defines("mc_rng.h")["MC_TAG_FORWARD"]

#: Philox4x32 round multipliers and Weyl key increments (Random123 philox.h).
PHILOX_M4x32 = (0xD2511F53, 0xCD9E8D57)
PHILOX_W32 = (0x9E3779B9, 0xBB67AE85)
_MASK32 = np.uint64(0xFFFFFFFF)


def _mulhilo32(a: int, b: np.ndarray):
    """(lo, hi) 32-bit halves of the 64-bit product a·b."""
    p = np.uint64(a) * b.astype(np.uint64)
    return (p & _MASK32).astype(np.uint32), (p >> np.uint64(32)).astype(np.uint32)


def mc_philox4x32(ctr, key, rounds: int = 10) -> np.ndarray:
    """Philox4x32-R of counters ``ctr`` (..., 4) uint32 under key (2,) or (..., 2) uint32.

    Returns (..., 4) uint32.  One round: (lo0, hi0) = M0·c0, (lo1, hi1) = M1·c2,
    c ← (hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0); the key is bumped by the Weyl constants
    between rounds (Salmon et al. 2011 §3.3)."""
    ctr = np.asarray(ctr, dtype=np.uint32)
    key = np.asarray(key, dtype=np.uint32)
    c0, c1, c2, c3 = (ctr[..., i] for i in range(4))
    k0 = np.broadcast_to(key[..., 0], c0.shape).astype(np.uint32)
    k1 = np.broadcast_to(key[..., 1], c0.shape).astype(np.uint32)
    w0, w1 = np.uint32(PHILOX_W32[0]), np.uint32(PHILOX_W32[1])
    with np.errstate(over="ignore"):
        for r in range(rounds):
            if r > 0:
                k0 = k0 + w0
                k1 = k1 + w1
            lo0, hi0 = _mulhilo32(PHILOX_M4x32[0], c0)
            lo1, hi1 = _mulhilo32(PHILOX_M4x32[1], c2)
            c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
    return np.stack([c0, c1, c2, c3], axis=-1)


def mc_uniform(x) -> np.ndarray:
    """Uniform in [0, 1) from the top 24 bits of uint32 words: (x >> 8) · 2^-24."""
    return (np.asarray(x, dtype=np.uint32) >> np.uint32(8)).astype(np.float64) * 2.0 ** -24


def seed_key(seed: int) -> np.ndarray:
    """The Philox key (low word, high word) of a 64-bit seed."""
    seed = int(seed)
    return np.array([seed & 0xFFFFFFFF, (seed >> 32) & 0xFFFFFFFF], dtype=np.uint32)


class McRng:
    """Per-lane state of :func:`mc_rng_init`: arrays stream, sample, event (uint32) and the
    scalar tag and key.  Lanes draw independently: :func:`mc_rng_next4` advances only the
    lanes it is asked for, exactly as each work item of the kernel advances its own."""

    def __init__(self, stream, sample, tag, key):
        self.stream = np.asarray(stream, dtype=np.uint32).copy()
        self.sample = np.asarray(sample, dtype=np.uint32).copy()
        self.event = np.zeros(self.stream.shape, dtype=np.uint32)
        self.tag = np.uint32(tag)
        self.key = np.asarray(key, dtype=np.uint32)


def mc_rng_init(stream, sample, tag, key0, key1) -> McRng:
    """Lane states for (stream, sample) arrays, event counters at 0."""
    stream, sample = np.broadcast_arrays(np.asarray(stream, np.uint32),
                                         np.asarray(sample, np.uint32))
    return McRng(stream, sample, tag, np.array([key0, key1], dtype=np.uint32))


def mc_rng_next4(g: McRng, lanes) -> np.ndarray:
    """Four uniforms (len(lanes), 4) for the given lane indices; advances their events."""
    lanes = np.asarray(lanes, dtype=np.intp)
    ctr = np.stack([g.stream[lanes], g.sample[lanes], g.event[lanes],
                    np.full(lanes.shape, g.tag, np.uint32)], axis=-1)
    g.event[lanes] += np.uint32(1)
    return mc_uniform(mc_philox4x32(ctr, g.key))
