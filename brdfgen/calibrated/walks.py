"""The calibration's Monte Carlo walks: forward walks of the reference (docs/montecarlo.md)
from every incident node, tallied into half-vector bins (kernels/calibrated.cl
``calibration_walks``).

Reduction order is fixed, as in :mod:`brdfgen.montecarlo`: canonical blocks of
RECORD_BLOCK walks (a node's samples are a whole number of blocks, so a block belongs to
one node), each block's bins summed in walk order by ``np.bincount``, blocks added in
order in float64.  The bits are therefore the same whatever the chunking.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..montecarlo import RECORD_BLOCK
from ..reference import mc_layered as twin
from ..reference.mc_rng import seed_key

__all__ = ["NodeTally", "tally_nodes", "DEFAULT_CHUNK"]

#: Walks per kernel launch (a multiple of RECORD_BLOCK); memory only.
DEFAULT_CHUNK = 1 << 18


@dataclass
class NodeTally:
    """Sums over the walks of each node (stream), in float64: ``flux`` (n, bins, 3) Σ of
    exit weights per half-vector bin (the paths of depth class ≥ min_depth), ``flux2`` their
    squares; ``depth`` (n, n_interfaces, 3) Σ weight per depth class (all classes) and
    ``depth2``; ``samples`` per node."""

    flux: np.ndarray
    flux2: np.ndarray
    depth: np.ndarray
    depth2: np.ndarray
    samples: int

    def flux_mean(self):
        """(mean, standard error) of ∫_bin f cos θo dωo per node and bin."""
        return _mean_se(self.flux, self.flux2, self.samples)

    def depth_mean(self):
        """(mean, standard error) of each depth class's albedo per node."""
        return _mean_se(self.depth, self.depth2, self.samples)


def _mean_se(s, s2, n):
    mean = s / n
    var = np.maximum(s2 / n - mean * mean, 0.0) * (n / (n - 1.0))
    return mean, np.sqrt(var / n)


def _block_sums(key, weights, n_blocks, n_keys):
    """Per-block sums (n_blocks, n_keys, 3) and sums of squares of the RGB weights, each
    block summed in walk order; entries with key < 0 are skipped."""
    ok = key >= 0
    k = key[ok]
    w = weights[ok]
    size = n_blocks * n_keys
    s = np.stack([np.bincount(k, w[:, c], minlength=size) for c in range(3)], -1)
    q = np.stack([np.bincount(k, w[:, c] * w[:, c], minlength=size) for c in range(3)], -1)
    return s.reshape(n_blocks, n_keys, 3), q.reshape(n_blocks, n_keys, 3)


def tally_nodes(material, dirs, samples: int, seed: int, bins, relative: int,
                min_depth: int, device=None, chunk: int | None = None,
                max_depth: int = twin.MC_MAX_DEPTH, on_walks=None) -> NodeTally:
    """Walk ``samples`` forward paths (float32 kernel) from each direction of ``dirs``
    (n, 3) and tally their exits: bins = (θh bins, φh bins) of calibration_bin in azimuth
    mode ``relative`` (kernels/calibration.h CALIB_AZ_*); paths whose deepest interface is below ``min_depth`` are left out
    of the bins (1: the top interface's own reflection, which the calibration takes from
    the exact microfacet BRDF instead).  on_walks(n): progress callback after each launch.
    """
    import pyopencl as cl
    from ..cl.runtime import get_runtime

    dirs = np.ascontiguousarray(dirs, np.float64)
    n_streams = dirs.shape[0]
    stack = twin.mc_stack(material.pack())
    n_if = stack.shape[0]
    n_bins = int(bins[0]) * int(bins[1])
    flux = np.zeros((n_streams, n_bins, 3))
    flux2 = np.zeros_like(flux)
    depth = np.zeros((n_streams, n_if, 3))
    depth2 = np.zeros_like(depth)
    if samples % RECORD_BLOCK:
        raise ValueError("samples must be a multiple of RECORD_BLOCK")
    rt = get_runtime(device)
    precision = "float32"
    dtype = rt.check_precision(precision)
    kernel = rt.kernel("calibrated.cl", "calibration_walks", precision)
    mf = cl.mem_flags
    ins = [cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                     hostbuf=np.ascontiguousarray(a, dtype)) for a in
           (dirs[:, 0], dirs[:, 1], dirs[:, 2], stack.ravel())]
    n_items = n_streams * samples
    m = chunk or DEFAULT_CHUNK
    m = min(-(-m // RECORD_BLOCK) * RECORD_BLOCK, n_items)
    ibufs = [cl.Buffer(rt.context, mf.WRITE_ONLY, m * 4) for _ in range(2)]
    wbufs = [cl.Buffer(rt.context, mf.WRITE_ONLY, m * dtype.itemsize) for _ in range(3)]
    h_int = [np.empty(m, np.int32) for _ in range(2)]
    h_w = [np.empty(m, dtype) for _ in range(3)]
    key = seed_key(seed)
    for start in range(0, n_items, m):
        n = min(m, n_items - start)
        kernel(rt.queue, (n,), None, *ins, np.int32(n_if), np.uint32(key[0]),
               np.uint32(key[1]), np.uint32(samples), np.int32(max_depth), np.uint64(start),
               np.uint32(n), np.int32(bins[0]), np.int32(bins[1]), np.int32(int(relative)),
               np.int32(min_depth), *ibufs, *wbufs)
        for buf, h in zip(ibufs + wbufs, h_int + h_w):
            cl.enqueue_copy(rt.queue, h[:n], buf, is_blocking=False)
        rt.queue.finish()
        _reduce(start, n, samples, h_int[0][:n], h_int[1][:n],
                np.stack([h[:n] for h in h_w], -1).astype(np.float64), n_bins, n_if,
                flux, flux2, depth, depth2)
        if on_walks is not None:
            on_walks(n)
    return NodeTally(flux, flux2, depth, depth2, samples)


def _reduce(start, n, samples, bin_, depth_class, w, n_bins, n_if, flux, flux2, depth,
            depth2):
    """Add the walks [start, start + n) (whole RECORD_BLOCKs) to the node sums."""
    n_blocks = -(-n // RECORD_BLOCK)
    block = np.arange(n, dtype=np.int64) // RECORD_BLOCK
    b = bin_.astype(np.int64)
    fs, fq = _block_sums(np.where(b >= 0, block * n_bins + b, -1), w, n_blocks, n_bins)
    d = depth_class.astype(np.int64)
    ds, dq = _block_sums(np.where(d >= 0, block * n_if + d, -1), w, n_blocks, n_if)
    for k in range(n_blocks):
        s = (start + k * RECORD_BLOCK) // samples
        flux[s] += fs[k]
        flux2[s] += fq[k]
        depth[s] += ds[k]
        depth2[s] += dq[k]
