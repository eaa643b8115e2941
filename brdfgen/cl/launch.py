"""Launch helpers for the entry kernels that map direction pairs to RGB values.

One call reads the caller's (N, 3) arrays where they are: on a CPU device the arrays are
handed to the kernels in place (``CL_MEM_USE_HOST_PTR``: PoCL then reads and writes the
NumPy memory itself, no copies), elsewhere each chunk is copied to the device and back.
Per chunk, ``load_pairs`` (kernels/eval_pairs.cl) turns both direction arrays into planar
``real`` arrays, forms the pairs' half vectors in the input's precision and flags the rows
that are not unit vectors, in the same read; the pair kernel then writes RGB rows straight
into the (N, 3) result.  A kernel that reads the rows itself (``reads_rows``: the tiled
refracted pair kernels, kernels/eval_brdf.cl, which do load_pairs' work a tile at a time)
runs alone, without the planar arrays' write and re-read.  Memory beyond the caller's
input and the result: the planar scratch of one chunk (none for ``reads_rows``).

"""

from __future__ import annotations

import numpy as np

from .runtime import get_runtime

__all__ = ["run_pairs_kernel", "CHUNK", "WORK_GROUP"]

#: Direction pairs per chunk: the planar scratch of a chunk (9 reals a pair) stays at a
#: few MiB, and one launch amortises its ~0.1 ms overhead over many pairs.
CHUNK = 1 << 18
#: Global sizes are rounded up to this (the surplus work items repeat the last pair), so
#: the driver can always pick a wide work-group whatever N is.
WORK_GROUP = 256
#: Work-group size of the tiled pair kernels (pairs_per_item > 1).
TILED_WORK_GROUP = 8


def _round_up(n: int, m: int) -> int:
    return -(-n // m) * m


def run_pairs_kernel(source: str, kernel_name: str, middle_args, wi, wo, precision: str,
                     device=None, chunk: int = CHUNK, defines: dict | None = None,
                     unit_bounds=None, on_not_unit=None,
                     pairs_per_item: int = 1, reads_rows: bool = False) -> np.ndarray:
    """Run a pair kernel with signature (wi_x, wi_y, wi_z, wo_x, wo_y, wo_z, h_x, h_y, h_z,
    *middle_args, f, n) -- planar directions and their half vector as load_pairs
    (kernels/eval_pairs.cl) writes them, f: n rows of RGB -- over direction arrays, in
    chunks of at most ``chunk`` pairs; returns the (N, 3) values in the precision's dtype.

    wi, wo: arrays of shape (N, 3), or (1, 3) to use one direction for every pair; read in
    place when C-contiguous float32 or float64 (else converted to float64 first).
    middle_args: device buffers / numpy scalars.  defines: extra build defines of ``source``.
    unit_bounds: (lo², hi²) that |w|² must lie in, checked in the same pass that reads the
    arrays; a row outside calls ``on_not_unit(name, index)`` ("wi"/"wo", the first bad
    row) after the chunk, which is expected to raise.  None accepts every row.
    pairs_per_item: pairs each work item of the kernel evaluates (a tiled kernel takes
    pairs [g·k, (g + 1)·k) ∩ [0, n)).
    reads_rows: the kernel reads the rows itself: its signature is (wi, stride_i, wo,
    stride_o, lo², hi², bad, *middle_args, f, n) -- load_pairs' inputs and flags, f as
    above -- and its name is ``kernel_name`` + "_f32" or "_f64" after the rows' dtype
    (kernels/eval_brdf.cl eval_refracted_pairs_tiled_f32/_f64); no load_pairs runs.
    """
    import pyopencl as cl

    rt = get_runtime(device)
    dtype = rt.check_precision(precision)
    q, ctx = rt.queue, rt.context
    mf = cl.mem_flags
    rows_in = []
    for w in (wi, wo):
        if w.dtype not in (np.float32, np.float64) or not w.flags.c_contiguous:
            w = np.ascontiguousarray(w, dtype=np.float64)
        rows_in.append(w.reshape(-1, 3))
    wi, wo = rows_in
    if wi.dtype != wo.dtype or (wi.dtype == np.float64 and not rt.has_fp64):
        # one loader reads both arrays: in the wider type the device has
        common = np.float64 if rt.has_fp64 else np.float32
        wi, wo = wi.astype(common, copy=False), wo.astype(common, copy=False)
    n_total = max(wi.shape[0], wo.shape[0])
    out = np.empty((n_total, 3), dtype)
    if n_total == 0:
        return out
    in_place = bool(rt.device.type & cl.device_type.CPU)
    rows_type = "f64" if wi.dtype == np.float64 else "f32"
    if reads_rows:
        kernel = rt.kernel(source, f"{kernel_name}_{rows_type}", precision, defines)
    else:
        kernel = rt.kernel(source, kernel_name, precision, defines)
        load = rt.kernel("eval_pairs.cl", f"load_pairs_{rows_type}", precision)
    lo, hi = unit_bounds if unit_bounds is not None else (-np.inf, np.inf)
    wide = np.float64 if wi.dtype == np.float64 or dtype == np.float64 else np.float32
    lo, hi = wide(lo), wide(hi)
    m = min(_round_up(chunk, WORK_GROUP), _round_up(n_total, WORK_GROUP))
    # a tiled kernel's items flag their whole (padded) tiles: the global size's pairs
    bad_dev = cl.Buffer(ctx, mf.READ_WRITE,
                        _round_up(m, max(WORK_GROUP, pairs_per_item * TILED_WORK_GROUP)))
    bad_host = np.zeros(m, np.uint8)
    planar = [] if reads_rows else \
        [cl.Buffer(ctx, mf.READ_WRITE, m * dtype.itemsize) for _ in range(9)]

    def source_buffer(w, start, n):
        rows = w if w.shape[0] == 1 else w[start:start + n]
        if in_place:
            return cl.Buffer(ctx, mf.READ_ONLY | mf.USE_HOST_PTR, hostbuf=rows)
        buf = cl.Buffer(ctx, mf.READ_ONLY, rows.nbytes)
        cl.enqueue_copy(q, buf, rows, is_blocking=False)
        return buf

    for start in range(0, n_total, m):
        n = min(m, n_total - start)
        g = _round_up(n, WORK_GROUP)
        rows_args = (source_buffer(wi, start, n), np.int32(3 * (wi.shape[0] > 1)),
                     source_buffer(wo, start, n), np.int32(3 * (wo.shape[0] > 1)), lo, hi)
        if reads_rows:
            pair_args = (*rows_args, bad_dev)
        else:
            load(q, (g,), None, *rows_args, *planar, bad_dev, np.int32(n))
            pair_args = planar
        rows = out[start:start + n]
        if in_place:
            dst = cl.Buffer(ctx, mf.WRITE_ONLY | mf.USE_HOST_PTR, hostbuf=rows)
        else:
            dst = cl.Buffer(ctx, mf.WRITE_ONLY, rows.nbytes)
        if pairs_per_item == 1:
            kernel(q, (g,), None, *pair_args, *middle_args, dst, np.int32(n))
        else:
            # a tiled kernel holds a tile of private arrays per work item: small work
            # groups, or PoCL's choice (thousands of items) overflows the threads' stacks
            items = _round_up(-(-n // pairs_per_item), TILED_WORK_GROUP)
            kernel(q, (items,), (TILED_WORK_GROUP,), *pair_args, *middle_args, dst,
                   np.int32(n))
        if in_place:
            # the spec's way to see a USE_HOST_PTR buffer's contents; PoCL maps in place
            mapped, _ = cl.enqueue_map_buffer(q, dst, cl.map_flags.READ, 0, rows.shape,
                                              dtype, is_blocking=False)
        else:
            cl.enqueue_copy(q, rows, dst, is_blocking=False)
        if unit_bounds is not None:
            cl.enqueue_copy(q, bad_host, bad_dev, is_blocking=False)
        q.finish()
        if in_place:
            mapped.base.release(q)
        if unit_bounds is not None and bad_host[:n].any():
            first = int(np.flatnonzero(bad_host[:n])[0])
            for bit, name, w in ((1, "wi", wi), (2, "wo", wo)):
                if bad_host[first] & bit:
                    on_not_unit(name, 0 if w.shape[0] == 1 else start + first)
    return out
