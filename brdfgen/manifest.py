"""Checksums for CI (docs/design.md §6): a manifest of every baked output and its comparison.

Per output the manifest records the spec hash (material + spec + options + code version),
a hash of the decoded data in a canonical form — not the file bytes, which differ between
OpenEXR library versions — summary statistics, device and precision.  ``compare_datasets``
produces the readable diff that ``brdfgen verify`` prints.

Every function here walks the data in blocks of at most :data:`BLOCK_BYTES` along the
leading axes, so a memory-mapped multi-GB table is hashed, summarised and compared in
bounded memory; the results do not depend on the block size except for the last bits of
the summary means.

Why one module of ~600 lines: hashing, summarising and comparing must walk the data in
the same blocks and canonical form, or a manifest would not compare with the data it
describes; they stay together so that form has one definition.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError, display_path
from .io.atomic import atomic_write_bytes

__all__ = ["data_digest", "summary", "fingerprint", "compare_datasets", "compare_summaries",
           "Diff", "FingerprintStream", "block_spans", "load_manifest", "check_manifest_key",
           "check_manifest_entry", "write_manifest", "default_tolerance", "MANIFEST_VERSION",
           "DEFAULT_TOLERANCE", "BLOCK_BYTES"]

MANIFEST_VERSION = 1
#: Largest manifest :func:`load_manifest` reads (an entry is ~3 KiB: ~20000 outputs).
MAX_MANIFEST_BYTES = 64 << 20
#: Entry fields with the JSON types they must have when present (None is allowed where
#: listed); the rest of an entry is carried along unread.
_ENTRY_TYPES = {"output": (str,), "kind": (str,), "name": (str,), "format": (str,),
                "describe": (str,), "spec_hash": (str,), "spec_parts": (dict,),
                "data_hash": (str, type(None)), "hash_of": (str,),
                "summary": (dict, type(None)), "shape": (list, type(None)),
                "channels": (list, type(None)), "dtype": (str, type(None)),
                "device": (str, type(None)), "device_id": (str, type(None)),
                "precision": (str,), "tolerance": (dict, type(None)), "recipe": (dict,),
                "source": (str,), "brdfgen_version": (str,), "local": (dict,)}
#: Longest manifest key (a path relative to the manifest).
MAX_KEY_CHARS = 4096
#: Largest block (bytes of the array's own dtype) hashed or compared at once.
BLOCK_BYTES = 32 << 20
#: Calls of :meth:`FingerprintStream.add` whose hash and summary may wait in its queue
#: (each holds a copy of its cells: the memory bound).
STREAM_BACKLOG = 1
#: Cells interleaved and hashed at a time (a tile that stays in cache).
HASH_TILE_CELLS = 1 << 15
#: Tolerance (rtol, atol; atol in the data's unit, 1/sr for tables) where bit-identical
#: output is not promised (another device or precision).  float32 kernels on different
#: OpenCL devices differ by a few ulps per operation (FMA contraction, builtin accuracy),
#: which the layered recursion compounds to ~1e-5 relative; 1e-3 leaves margin without
#: hiding a real change.  float64 results agree to ~1e-12.
DEFAULT_TOLERANCE = {"float32": {"rtol": 1e-3, "atol": 1e-6},
                     "float64": {"rtol": 1e-9, "atol": 1e-12}}


def default_tolerance(precision: str) -> dict:
    """{rtol, atol} for a precision name (float32 when unknown)."""
    return dict(DEFAULT_TOLERANCE.get(precision, DEFAULT_TOLERANCE["float32"]))


def _blocks(data: np.ndarray, start: int = 0):
    """(flat element offset, block) pairs covering ``data`` in C order, each block a view of
    whole leading-axis slices holding at most BLOCK_BYTES (recursing into one slice when a
    single slice is larger, but never splitting the last axis, the channels), so
    concatenating the blocks gives the C-order array."""
    if data.ndim == 0:
        yield start, data.reshape(1)
        return
    row = int(np.prod(data.shape[1:], dtype=np.int64))
    row_bytes = max(1, row * data.dtype.itemsize)
    if row_bytes > BLOCK_BYTES and data.ndim > 2:
        for i in range(data.shape[0]):
            yield from _blocks(data[i], start + i * row)
        return
    step = max(1, BLOCK_BYTES // row_bytes)
    for i in range(0, data.shape[0], step):
        yield start + i * row, data[i:i + step]


def _preamble(ds, dtype) -> bytes:
    return _preamble_of(ds.data.shape, ds.channels, ds.axes, dtype)


def _preamble_of(shape, channels, axes, dtype) -> bytes:
    pre = {"dtype": dtype.str, "shape": list(shape), "channels": list(channels),
           "axes": [{"name": a.name, "warp": a.warp, "sampling": a.sampling,
                     "values": [float(v).hex() for v in a.values]} for a in axes]}
    return json.dumps(pre, sort_keys=True).encode()


def block_spans(shape, dtype):
    """(flat element offset, element count) of the blocks :func:`_blocks` walks for an
    array of ``shape`` and ``dtype``, without the array: the boundaries the summary's
    per-block sums follow, which a streamed fingerprint must reproduce."""
    dummy = np.broadcast_to(np.zeros((), dtype), tuple(shape))
    for off, block in _blocks(dummy if dummy.ndim else dummy.reshape(1)):
        yield off, block.size


class _Stats:
    """Per-channel accumulators of :func:`summary`."""

    def __init__(self, channels):
        self.channels = list(channels)
        c = len(self.channels)
        self.lo = [math.inf] * c
        self.hi = [-math.inf] * c
        self.total = [0.0] * c
        self.finite = [0] * c
        self.non_finite = [0] * c
        self.negative = [0] * c

    def add(self, block: np.ndarray) -> None:
        flat = np.asarray(block, np.float64).reshape(-1, block.shape[-1])
        for c in range(flat.shape[1]):
            self.add_channel(c, np.ascontiguousarray(flat[:, c]))

    def add_channel(self, c: int, x: np.ndarray) -> None:
        """Channel ``c`` of one block: its values as a contiguous float64 array.  The
        block's finite values are summed as one contiguous array (numpy's pairwise sum),
        so the total is the same whichever way the values reached here."""
        with np.errstate(invalid="ignore", over="ignore"):     # inf - inf: a probe
            total = x.sum()
        if np.isfinite(total):
            # a finite sum means every value is finite (inf and nan propagate): x is
            # the finite values already, no copy
            xf = x
        else:
            xf = x[np.isfinite(x)]
            total = xf.sum()
        self.non_finite[c] += int(x.size - xf.size)
        if xf.size:
            self.add_finite(c, total, xf.min(), xf.max(), int(np.count_nonzero(xf < 0)),
                            xf.size)

    def add_finite(self, c: int, total, lo, hi, negative: int, n: int) -> None:
        """Channel ``c`` of a block of ``n`` values, all finite: their sum (numpy's
        pairwise sum of the float64 values), min, max and count of negative values."""
        self.lo[c] = min(self.lo[c], float(lo))
        self.hi[c] = max(self.hi[c], float(hi))
        self.total[c] += float(total)
        self.finite[c] += int(n)
        self.negative[c] += int(negative)

    def result(self) -> dict:
        out = {}
        for c, name in enumerate(self.channels):
            n = self.finite[c]
            out[name] = {"min": self.lo[c] if n else None, "max": self.hi[c] if n else None,
                         "mean": self.total[c] / n if n else None,
                         "non_finite": self.non_finite[c], "negative": self.negative[c]}
        return out


def fingerprint(ds) -> tuple[str, dict]:
    """(:func:`data_digest`, :func:`summary`) of a dataset in one pass over its data."""
    data = ds.data
    le = data.dtype.newbyteorder("<")
    h = hashlib.sha256(_preamble(ds, le))
    stats = _Stats(ds.channels)
    for _, block in _blocks(data if data.ndim else data.reshape(1)):
        part = np.ascontiguousarray(block, dtype=le)
        h.update(memoryview(part).cast("B"))
        stats.add(block)
    _hash_fields(h, ds)
    return h.hexdigest(), stats.result()


def _hash_fields(h, ds) -> None:
    """The arrays a dataset holds besides its data (``ds.digest_fields()``, name → array:
    an RGL file's sampling fields, brdfgen.io.rgl), hashed after the data in name order:
    each a JSON preamble (name, dtype, shape), then its C-contiguous little-endian
    bytes.  Datasets without them hash as before."""
    fields = getattr(ds, "digest_fields", None)
    if fields is None:
        return
    for name, arr in sorted(fields().items()):
        a = np.asarray(arr)
        le = a.dtype.newbyteorder("<")
        h.update(json.dumps({"field": name, "dtype": le.str, "shape": list(a.shape)},
                            sort_keys=True).encode())
        h.update(memoryview(np.ascontiguousarray(a, dtype=le).reshape(-1)).cast("B"))


#: Longest run of a block's values converted to float64 at once for its sum (a leaf of
#: numpy's pairwise summation tree; 256 KiB of float64: stays in cache).
SUM_LEAF = 1 << 15


def _pairwise_split(n: int) -> int:
    """Where numpy's pairwise summation splits a run of ``n`` > 128 values (numpy's
    ``pairwise_sum`` in loops_utils.h: half, rounded down to a multiple of 8): the sum of
    a contiguous float64 array is sum(first part) + sum(rest), recursively, so summing
    the parts on their own and adding them in that order gives the same bits
    (tests/test_pipeline.py checks it against ``x.sum()``)."""
    n2 = n // 2
    return n2 - n2 % 8


def _pairwise_leaves(n: int, leaf: int | None = None) -> list:
    """Lengths, in order, of the runs of at most ``leaf`` (default :data:`SUM_LEAF`, at
    least 128) values the pairwise tree of ``n`` values splits into."""
    leaf = SUM_LEAF if leaf is None else leaf
    if n <= leaf:
        return [n]
    n2 = _pairwise_split(n)
    return _pairwise_leaves(n2, leaf) + _pairwise_leaves(n - n2, leaf)


def _pairwise_combine(sums, n: int, leaf: int | None = None) -> float:
    """numpy's pairwise sum of ``n`` values from the sums of its leaves
    (:func:`_pairwise_leaves` with the same ``leaf``, in order; ``sums`` an iterator)."""
    leaf = SUM_LEAF if leaf is None else leaf
    if n <= leaf:
        return next(sums)
    n2 = _pairwise_split(n)
    left = _pairwise_combine(sums, n2, leaf)
    return left + _pairwise_combine(sums, n - n2, leaf)


class _BlockSummary:
    """One summary block of a stream, filled piece by piece in order: per channel the
    running min, max and negative count, the float64 sums of the pairwise tree's leaves
    (:func:`_pairwise_leaves`) and the partly filled leaf; ``keep``: also a copy of the
    block's values in their own dtype (:attr:`kept`)."""

    def __init__(self, start: int, end: int, channels: int, dtype, keep: bool):
        self.start, self.end, self.filled = start, end, 0
        self.leaf_len = SUM_LEAF
        self.leaves = _pairwise_leaves(end - start, self.leaf_len)
        self.leaf = 0                      # the leaf being filled, and how far
        self.leaf_fill = 0
        self.acc = [[math.inf, -math.inf, 0] for _ in range(channels)]
        self.sums: list = [[] for _ in range(channels)]
        self.buf = [np.empty(min(self.leaf_len, end - start), np.float64)
                    for _ in range(channels)]
        self.kept = [np.empty(end - start, dtype) for _ in range(channels)] if keep \
            else None

    def add(self, pieces) -> None:
        """The block's next ``len(pieces[0])`` values of each channel."""
        k = len(pieces[0])
        with np.errstate(invalid="ignore"):
            for c, piece in enumerate(pieces):
                acc = self.acc[c]
                low = piece.min()
                acc[0] = min(acc[0], low)
                acc[1] = max(acc[1], piece.max())
                # no negative value when the min is not below 0 (a NaN min counts)
                if not low >= 0:
                    acc[2] += int(np.count_nonzero(piece < 0))
                if self.kept is not None:
                    self.kept[c][self.filled:self.filled + k] = piece
        leaf, fill, at = self.leaf, self.leaf_fill, 0
        while at < k:
            length = self.leaves[leaf]
            take = min(length - fill, k - at)
            for c, piece in enumerate(pieces):
                self.buf[c][fill:fill + take] = piece[at:at + take]
            fill += take
            at += take
            if fill == length:
                with np.errstate(invalid="ignore", over="ignore"):   # inf - inf: a probe
                    for c in range(len(pieces)):
                        self.sums[c].append(self.buf[c][:length].sum())
                leaf, fill = leaf + 1, 0
        self.leaf, self.leaf_fill = leaf, fill
        self.filled += k

    def channel_result(self, c: int) -> tuple:
        """(float64 sum as numpy sums the block, min, max, negative count) of channel c of
        the complete block."""
        with np.errstate(invalid="ignore", over="ignore"):
            total = _pairwise_combine(iter(self.sums[c]), self.end - self.start,
                                      self.leaf_len)
        mn, mx, neg = self.acc[c]
        return total, mn, mx, neg


class FingerprintStream:
    """:func:`fingerprint` of a dataset whose data arrives cell by cell in C order (a
    table being baked, a file read in pieces): ``add(planes)`` takes the next cells, one
    1-D array per channel; :meth:`result` gives (data hash, summary) — the values
    :func:`fingerprint` gives for the whole dataset, bit for bit: the hash runs over the
    same bytes, and the summary's per-block sums over the same blocks
    (:func:`block_spans`), whatever the cuts between ``add`` calls.

    shape: the dataset's data shape (axes sizes, then channels); dtype: its dtype;
    channels, axes: its channel names and axes (what the reader returns: they enter the
    hash's preamble).  raw_hashes: also SHA-256 the data bytes alone that many times
    (:attr:`raw_digests`; the npy sidecar's hash).  threads: hash and summary run on two
    worker threads, so they overlap with the caller's writes (SHA-256 and numpy release
    the GIL); ``add`` returns once its input is copied, and keeps at most
    :data:`STREAM_BACKLOG` calls' work queued (bounded memory).  reread: ``(start, n) ->
    planes``, the cells [start, start + n) already fed, read back (from the file being
    written); the rare block the summary must redo from its float64 values (non-finite
    values, a zero min or max) is read back with it.  Without it the stream keeps a copy
    of the block being summarised in its own dtype.
    """

    def __init__(self, shape, dtype, channels, axes, raw_hashes: int = 0,
                 threads: bool = True, reread=None):
        self.shape = tuple(int(n) for n in shape)
        self.dtype = np.dtype(dtype).newbyteorder("=")
        self.le = self.dtype.newbyteorder("<")
        self.channels = tuple(channels)
        self.cells = math.prod(self.shape[:-1])
        self.fed = 0
        self._hashes = [hashlib.sha256(_preamble_of(self.shape, self.channels, axes,
                                                    self.le))]
        self._hashes += [hashlib.sha256() for _ in range(raw_hashes)]
        self._stats = _Stats(self.channels)
        c = len(self.channels)
        # the summary's blocks as cell ranges (a block never splits a cell)
        self._spans = ((off // c, (off + n) // c) for off, n in block_spans(self.shape,
                                                                           self.dtype))
        self._block = None          # the partial block's _BlockSummary
        self._reread = reread
        self._pool = None
        self._queued: list = []     # per call: its futures; _held: its copies
        self._held: list = []
        self._free: list = []
        if threads:
            from concurrent.futures import ThreadPoolExecutor
            self._pool = (ThreadPoolExecutor(1, "brdfgen-hash"),
                          ThreadPoolExecutor(1, "brdfgen-summary"))

    def _hash(self, planes) -> None:
        """Hash the cells of ``planes`` interleaved (C order: the channels innermost),
        a tile at a time so the interleaved bytes are hashed while in cache."""
        n = len(planes[0])
        tile = np.empty((min(n, HASH_TILE_CELLS), len(planes)), self.le)
        for off in range(0, n, HASH_TILE_CELLS):
            k = min(HASH_TILE_CELLS, n - off)
            for c, p in enumerate(planes):
                tile[:k, c] = p[off:off + k]
            view = memoryview(tile[:k]).cast("B")
            for h in self._hashes:
                h.update(view)

    def _summarise(self, planes, pos: int) -> None:
        """The summary's share of cells [pos, pos + n) (one array per channel), on the
        summary thread in call order.  Min, max and the negative count are taken on the
        pieces in their own dtype (the same values: the conversion to float64 is exact
        and monotonic).  The block's float64 sum is numpy's pairwise sum of the whole
        block, rebuilt from the sums of its leaves (:func:`_pairwise_leaves`), each
        converted into a small float64 buffer that stays in cache -- no float64 copy of
        the block.  A block with a non-finite value, or whose min or max is a zero (whose
        sign a tie could pick either way), is summarised from its float64 values as
        :meth:`_Stats.add` does: read back with ``reread`` where the stream has one, else
        from the copy of the block kept in its own dtype."""
        n = len(planes[0])
        at, end = pos, pos + n
        while at < end:
            if self._block is None:
                self._block = _BlockSummary(*next(self._spans), len(planes), self.dtype,
                                            keep=self._reread is None)
            blk = self._block
            take = min(end, blk.end) - at
            blk.add([p[at - pos:at - pos + take] for p in planes])
            if blk.filled == blk.end - blk.start:
                for c in range(len(planes)):
                    total, mn, mx, neg = blk.channel_result(c)
                    if np.isfinite(total) and mn != 0 and mx != 0:
                        self._stats.add_finite(c, total, mn, mx, neg, blk.filled)
                    else:
                        self._stats.add_channel(c, self._block_values(blk, c))
                self._block = None
            at += take

    def _block_values(self, blk: "_BlockSummary", c: int) -> np.ndarray:
        """Channel ``c`` of a complete block as contiguous float64 (the slow path)."""
        if self._reread is None:
            return blk.kept[c].astype(np.float64)
        return np.ascontiguousarray(self._reread(blk.start, blk.end - blk.start)[c],
                                    np.float64)

    def _copies(self, planes) -> list:
        """Contiguous copies of ``planes`` in the stream's dtype, in buffers reused from
        calls whose work is done (fresh allocations would page-fault every time)."""
        n = len(planes[0])
        fit = [i for i, b in enumerate(self._free) if len(b[0]) >= n]
        bufs = self._free.pop(fit[0]) if fit else [np.empty(n, self.dtype) for _ in planes]
        for b, p in zip(bufs, planes):
            b[:n] = p
        self._held.append(bufs)
        return [b[:n] for b in bufs]

    def _retire(self) -> None:
        """Wait for the oldest queued call and take its buffers back (lent planes go
        back to their owner: nothing to take)."""
        for f in self._queued.pop(0):
            f.result()
        held = self._held.pop(0)
        if held is not None:
            self._free.append(held)

    def add(self, planes, lend: bool = False) -> "Lease":
        """Feed the next ``len(planes[0])`` cells: ``planes[c]`` holds channel c's values
        (any real dtype that converts exactly to the stream's).  The planes are copied
        before this returns, and may be reused at once -- unless ``lend``: then planes
        that are contiguous arrays of the stream's dtype are read in place, and the
        caller must not change them before the returned :class:`Lease` is over
        (``lease.wait()``); that saves a copy of every cell."""
        n = len(planes[0])
        if len(planes) != len(self.channels) or any(len(p) != n for p in planes):
            raise ValueError("one plane of equal length per channel expected")
        if self.fed + n > self.cells:
            raise ValueError(f"{self.fed + n} cells fed to a stream of {self.cells}")
        while len(self._queued) > STREAM_BACKLOG:
            self._retire()
        in_place = lend and all(isinstance(p, np.ndarray) and p.dtype == self.dtype and
                                p.ndim == 1 and p.flags.c_contiguous for p in planes)
        if in_place:
            own = list(planes)
            self._held.append(None)
        else:
            own = self._copies(planes)
        if self._pool is None:
            self._hash(own)
            self._summarise(own, self.fed)
            work = ()
        else:
            work = (self._pool[0].submit(self._hash, own),
                    self._pool[1].submit(self._summarise, own, self.fed))
        self._queued.append(work)
        self.fed += n
        return Lease(work if in_place else ())

    def wait(self) -> None:
        """Block until the work queued so far is done."""
        while self._queued:
            self._retire()

    def result(self) -> tuple[str, dict]:
        """(data hash, summary) once every cell is fed (ValueError before)."""
        self.wait()
        if self.fed != self.cells:
            raise ValueError(f"fingerprint of {self.fed} of {self.cells} cells")
        self.close()
        return self._hashes[0].hexdigest(), self._stats.result()

    @property
    def raw_digests(self) -> list:
        """SHA-256 (hex) of the data bytes alone, one per ``raw_hashes`` (after
        :meth:`result`)."""
        return [h.hexdigest() for h in self._hashes[1:]]

    def close(self) -> None:
        """Stop the worker threads (queued work is finished first)."""
        if self._pool is not None:
            for p in self._pool:
                p.shutdown(wait=True)
            self._pool = None


class Lease:
    """The planes lent to :meth:`FingerprintStream.add`: :meth:`wait` returns once the
    stream no longer reads them (at once for planes that were copied)."""

    def __init__(self, work=()):
        self._work = tuple(work)

    def wait(self) -> None:
        for f in self._work:
            f.result()
        self._work = ()


def data_digest(ds) -> str:
    """SHA-256 of the decoded data in canonical form: a JSON preamble (dtype, shape,
    channel names, axes with their sample coordinates as float64 hex) then the array as
    C-contiguous little-endian bytes of its own dtype, then the dataset's other arrays
    if it has any (an RGL file's sampling fields, :func:`_hash_fields`)."""
    data = ds.data
    le = data.dtype.newbyteorder("<")
    h = hashlib.sha256(_preamble(ds, le))
    for _, block in _blocks(data):
        h.update(memoryview(np.ascontiguousarray(block, dtype=le)).cast("B"))
    _hash_fields(h, ds)
    return h.hexdigest()


def summary(ds) -> dict:
    """Per-channel min, max, mean (finite values) and counts of non-finite and negative
    values (negative = MERL's 'no value' marker where a format uses it)."""
    stats = _Stats(ds.channels)
    for _, block in _blocks(ds.data):
        stats.add(block)
    return stats.result()


@dataclass
class Diff:
    """Result of comparing two datasets.  ok: within tolerance; message: readable diff."""

    ok: bool
    message: str
    max_abs: float = 0.0
    max_rel: float = 0.0


def _coords(ds, index) -> str:
    parts = []
    for a, i in zip(ds.axes, index[:-1]):
        v = a.values[i]
        unit = "°" if a.name.startswith(("theta", "phi")) else ""
        shown = np.degrees(v) if unit else v
        parts.append(f"{a.name}[{i}]={shown:.6g}{unit}")
    parts.append(f"channel {ds.channels[index[-1]]}")
    return ", ".join(parts)


def compare_datasets(expected, actual, rtol: float = 0.0, atol: float = 0.0) -> Diff:
    """Compare data arrays: exact when rtol = atol = 0, else |a − e| ≤ atol + rtol·|e|.
    The message names the worst cell by axis coordinates and the number of cells off."""
    if expected.data.shape != actual.data.shape:
        return Diff(False, f"shape {actual.data.shape} differs from expected "
                    f"{expected.data.shape}")
    if tuple(expected.channels) != tuple(actual.channels):
        return Diff(False, f"channels {actual.channels} differ from {expected.channels}")
    shape = expected.data.shape
    exact = rtol == 0 and atol == 0
    n_bad = 0
    max_abs = max_rel = 0.0
    worst = None                      # (deviation, flat index, e, a, rel) of the worst bad cell
    size = int(np.prod(shape, dtype=np.int64))
    for (off, eb), (_, ab) in zip(_blocks(expected.data), _blocks(actual.data)):
        e = np.asarray(eb, np.float64).ravel()
        a = np.asarray(ab, np.float64).ravel()
        both_nan = np.isnan(e) & np.isnan(a)
        dev = np.where(both_nan, 0.0, np.abs(a - e))
        dev = np.where(np.isnan(dev), np.inf, dev)
        if exact:
            bad = ~(both_nan | (a == e))
        else:
            bad = dev > atol + rtol * np.abs(np.where(np.isfinite(e), e, 0.0))
        rel = dev / np.maximum(np.abs(e), 1e-30)
        max_abs = max(max_abs, float(dev.max(initial=0.0)))
        max_rel = max(max_rel, float(rel[np.isfinite(rel)].max(initial=0.0)))
        k = int(bad.sum())
        if k:
            n_bad += k
            j = int(np.argmax(np.where(bad, dev, -1.0)))
            if worst is None or dev[j] > worst[0]:
                worst = (float(dev[j]), off + j, e[j], a[j], float(rel[j]))
    if not n_bad:
        fields = _compare_fields(expected, actual, rtol, atol)
        if fields is not None:
            return fields
        return Diff(True, f"identical within tolerance (max |Δ| = {max_abs:.3g})", max_abs,
                    max_rel)
    dev, flat, e, a, rel = worst
    index = np.unravel_index(flat, shape)
    msg = (f"{n_bad} of {size} values differ (tolerance rtol={rtol:g}, atol={atol:g}); "
           f"worst at {_coords(expected, index)}: expected {e:.9g}, got {a:.9g} "
           f"(|Δ| = {dev:.3g}, rel {rel:.3g})")
    return Diff(False, msg, max_abs, max_rel)


def _compare_fields(expected, actual, rtol: float, atol: float) -> Diff | None:
    """The arrays two datasets hold besides their data (``digest_fields()``, an RGL
    file's sampling fields; :func:`_hash_fields`) compared as the data are: a Diff
    naming the first field that is off, or None when they agree (or there are none)."""
    fe, fa = getattr(expected, "digest_fields", None), getattr(actual, "digest_fields", None)
    if fe is None or fa is None:
        return None
    fe, fa = fe(), fa()
    if sorted(fe) != sorted(fa):
        return Diff(False, f"fields {sorted(fa)} differ from {sorted(fe)}")
    for name in sorted(fe):
        e = np.asarray(fe[name], np.float64)
        a = np.asarray(fa[name], np.float64)
        if e.shape != a.shape:
            return Diff(False, f"field {name}: shape {a.shape} differs from {e.shape}")
        dev = np.abs(a - e)
        bad = ~(a == e) if rtol == 0 and atol == 0 else dev > atol + rtol * np.abs(e)
        n = int(np.count_nonzero(bad))
        if n:
            j = np.unravel_index(int(np.argmax(np.where(bad, dev, -1.0))), e.shape)
            return Diff(False, f"field {name}: {n} of {e.size} values differ (tolerance "
                        f"rtol={rtol:g}, atol={atol:g}); worst at index {list(map(int, j))}: "
                        f"expected {e[j]:.9g}, got {a[j]:.9g}", float(dev[j]))
    return None


def compare_summaries(expected: dict, actual: dict, rtol: float = 0.0,
                      atol: float = 0.0) -> Diff:
    """Compare two :func:`summary` dicts (per-channel min, max, mean and counts) within
    |a − e| ≤ atol + rtol·|e|: the check left when the expected data itself is not at
    hand.  The message lists every statistic that is off."""
    if set(expected) != set(actual):
        return Diff(False, f"channels {sorted(actual)} differ from {sorted(expected)}")
    off = []
    worst = 0.0
    for ch in expected:
        for key in ("min", "max", "mean", "non_finite", "negative"):
            e, a = expected[ch].get(key), actual[ch].get(key)
            if e is None or a is None:
                if e != a:
                    off.append(f"{ch} {key} {e} -> {a}")
                continue
            d = abs(float(a) - float(e))
            worst = max(worst, d)
            allowed = 0.0 if key in ("non_finite", "negative") else atol + rtol * abs(float(e))
            if d > allowed:
                off.append(f"{ch} {key} {e:.9g} -> {a:.9g}")
    if off:
        return Diff(False, "summary statistics differ: " + "; ".join(off), worst)
    return Diff(True, f"summary statistics agree (max |Δ| = {worst:.3g})", worst)


def load_manifest(path) -> dict:
    """The parsed manifest at ``path``, every entry checked (InputError naming the file
    and the entry when it is missing, not a brdfgen manifest, or malformed).

    A manifest is untrusted input (docs/scenes.md, "Safety guarantees"): each key must be
    a relative path that names a file of its entry's format (:func:`check_manifest_key`),
    so a manifest cannot make ``verify`` or ``bake`` read or hash an arbitrary file such
    as ``../../../../etc/hostname``; each entry must be an object whose known fields have
    their types (:data:`_ENTRY_TYPES`) and whose recipe has a kind."""
    from .io.checks import open_regular, parse_json, read_exact
    where = display_path(path)
    try:
        f, size = open_regular(path, "manifest")
    except InputError as exc:
        msg = str(exc).split(": ", 1)[-1]
        raise InputError(where, "manifest not found" if msg == "file not found" else msg) \
            from None
    with f:
        if size > MAX_MANIFEST_BYTES:
            raise InputError(where, f"is {size} bytes, more than the {MAX_MANIFEST_BYTES} "
                             "a manifest may be")
        raw = read_exact(f, size, path, "manifest", "manifest")
    try:
        doc = parse_json(raw, path, "manifest", "the manifest")
    except InputError as exc:
        raise InputError(where, f"not a JSON manifest: {exc.reason}") from None
    if doc.get("brdfgen_manifest") != MANIFEST_VERSION or \
            not isinstance(doc.get("outputs"), dict):
        raise InputError(where, "not a brdfgen manifest (missing brdfgen_manifest/outputs)")
    for key, entry in doc["outputs"].items():
        check_manifest_entry(key, entry, where)
    return doc


def check_manifest_key(key, fmt) -> str | None:
    """What is wrong with ``key`` as the manifest key of an output of format ``fmt``
    (None when nothing is): it must be a relative POSIX path without NUL, control
    characters, backslashes, empty or ``.`` components, with ``..`` only leading (as
    os.path.relpath writes it), whose file name ends in an extension of ``fmt``."""
    from .io import formats
    if not isinstance(key, str) or not 1 <= len(key) <= MAX_KEY_CHARS:
        return f"a key must be a path of 1 to {MAX_KEY_CHARS} characters"
    if not key.isprintable() or "\\" in key:
        return "holds a control character, NUL or backslash"
    if key.startswith("/"):
        return "is an absolute path; keys are relative to the manifest"
    parts = key.split("/")
    lead = 0
    while lead < len(parts) and parts[lead] == "..":
        lead += 1
    rest = parts[lead:]
    if not rest or any(p in ("", ".", "..") for p in rest):
        return "is not a normalised relative path to a file"
    module = formats().get(fmt) if isinstance(fmt, str) else None
    if module is None:
        return f"its format {fmt!r} is not one of {', '.join(formats())}"
    if not rest[-1].lower().endswith(tuple(module.EXTENSIONS)):
        return f"does not end in a {fmt} extension ({', '.join(module.EXTENSIONS)})"
    return None


def check_manifest_entry(key, entry, where: str = "manifest") -> None:
    """InputError naming the manifest ``where`` and the entry unless ``entry`` is a
    well-formed manifest entry for ``key``."""
    shown = display_path(key)[:200] if isinstance(key, str) else repr(key)
    if not isinstance(entry, dict):
        raise InputError(where, f"outputs[{shown!r}]: an entry must be a JSON object, got "
                         f"{type(entry).__name__}")
    for field_name, types in _ENTRY_TYPES.items():
        if field_name in entry and not isinstance(entry[field_name], types):
            want = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise InputError(where, f"outputs[{shown!r}].{field_name}: expected {want}, got "
                             f"{type(entry[field_name]).__name__}")
    if "output" not in entry or "format" not in entry:
        raise InputError(where, f"outputs[{shown!r}]: an entry needs 'output' and 'format'")
    problem = check_manifest_key(key, entry["format"])
    if problem is not None:
        raise InputError(where, f"outputs[{shown!r}]: the key {problem}; it is not read")
    recipe = entry.get("recipe")
    lut_name = recipe.get("lut") if recipe is not None else None
    if recipe is not None and (recipe.get("kind") not in ("table", "lut") or
                               (recipe["kind"] == "lut" and not isinstance(lut_name, str))):
        raise InputError(where, f"outputs[{shown!r}].recipe: not a table or LUT recipe")
    tol = entry.get("tolerance") or {}
    for name in ("rtol", "atol"):
        v = tol.get(name, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not \
                math.isfinite(v) or v < 0:
            raise InputError(where, f"outputs[{shown!r}].tolerance.{name}: expected a "
                             f"finite number >= 0, got {v!r}")


def manifest_bytes(doc: dict) -> bytes:
    """The exact bytes :func:`write_manifest` writes for ``doc`` (stable key order)."""
    doc = dict(doc, brdfgen_manifest=MANIFEST_VERSION)
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode()


def write_manifest(path, doc: dict):
    """Write ``doc`` as the manifest at ``path``, atomically."""
    atomic_write_bytes(path, manifest_bytes(doc))
