"""Launch helpers for the entry kernels that map direction pairs to RGB values.

One call reads the caller's (N, 3) arrays where they are: on a CPU device the arrays are
handed to the kernels in place (``CL_MEM_USE_HOST_PTR``: PoCL then reads and writes the
NumPy memory itself, no copies), elsewhere each chunk is copied to the device and back.
Per chunk, ``load_directions`` (kernels/eval_pairs.cl) turns each direction array into
planar ``real`` arrays and flags the rows that are not unit vectors, in the same read;
the pair kernel then writes RGB rows straight into the (N, 3) result.  Memory beyond the
caller's input and the result: the planar scratch of one chunk.
"""

from __future__ import annotations

import numpy as np

from .runtime import get_runtime

__all__ = ["run_pairs_kernel", "CHUNK", "WORK_GROUP"]

#: Direction pairs per chunk: the planar scratch of a chunk (6 reals a pair) stays at a
#: few MiB, and one launch amortises its ~0.1 ms overhead over many pairs.
CHUNK = 1 << 18
#: Global sizes are rounded up to this (the surplus work items repeat the last pair), so
#: the driver can always pick a wide work-group whatever N is.
WORK_GROUP = 256


def _round_up(n: int, m: int) -> int:
    return -(-n // m) * m


def run_pairs_kernel(source: str, kernel_name: str, middle_args, wi, wo, precision: str,
                     device=None, chunk: int = CHUNK, defines: dict | None = None,
                     unit_bounds=None, on_not_unit=None) -> np.ndarray:
    """Run a pair kernel with signature (wi_x, wi_y, wi_z, wo_x, wo_y, wo_z, *middle_args,
    f, n) -- f: n rows of RGB -- over direction arrays, in chunks of at most ``chunk``
    pairs; returns the (N, 3) values in the precision's dtype.

    wi, wo: arrays of shape (N, 3), or (1, 3) to use one direction for every pair; read in
    place when C-contiguous float32 or float64 (else converted to float64 first).  middle_args:
    device buffers / numpy scalars.  defines: extra build defines of ``source``.
    unit_bounds: (lo², hi²) that |w|² must lie in, checked in the same pass that reads the
    arrays; a row outside calls ``on_not_unit(name, index)`` ("wi"/"wo", the first bad
    row) after the chunk, which is expected to raise.  None accepts every row.
    """
    import pyopencl as cl

    rt = get_runtime(device)
    dtype = rt.check_precision(precision)
    kernel = rt.kernel(source, kernel_name, precision, defines)
    q, ctx = rt.queue, rt.context
    mf = cl.mem_flags
    n_total = max(wi.shape[0], wo.shape[0])
    out = np.empty((n_total, 3), dtype)
    if n_total == 0:
        return out
    in_place = bool(rt.device.type & cl.device_type.CPU)
    loaders, lo2, hi2 = {}, {}, {}
    for name, w in (("wi", wi), ("wo", wo)):
        if w.dtype not in (np.float32, np.float64) or not w.flags.c_contiguous:
            w = np.ascontiguousarray(w, dtype=np.float64)
        w = w.reshape(-1, 3)
        if w.dtype == np.float64 and not rt.has_fp64:
            w = w.astype(np.float32)
        loaders[name] = (w, rt.kernel("eval_pairs.cl", "load_directions", precision,
                                      {"BRDFGEN_IN_DOUBLE": int(w.dtype == np.float64)}))
        lo, hi = unit_bounds if unit_bounds is not None else (-np.inf, np.inf)
        lo2[name], hi2[name] = w.dtype.type(lo), w.dtype.type(hi)
    m = min(_round_up(chunk, WORK_GROUP), _round_up(n_total, WORK_GROUP))
    planar = [cl.Buffer(ctx, mf.READ_WRITE, m * dtype.itemsize) for _ in range(6)]
    bad_dev = {k: cl.Buffer(ctx, mf.READ_WRITE, m) for k in loaders}
    bad_host = {k: np.zeros(m, np.uint8) for k in loaders}
    for start in range(0, n_total, m):
        n = min(m, n_total - start)
        g = _round_up(n, WORK_GROUP)
        for j, (name, (w, load)) in enumerate(loaders.items()):
            rows = w if w.shape[0] == 1 else w[start:start + n]
            if in_place:
                src = cl.Buffer(ctx, mf.READ_ONLY | mf.USE_HOST_PTR, hostbuf=rows)
            else:
                src = cl.Buffer(ctx, mf.READ_ONLY, rows.nbytes)
                cl.enqueue_copy(q, src, rows, is_blocking=False)
            load(q, (g,), None, src, np.int32(0 if w.shape[0] == 1 else 3), lo2[name],
                 hi2[name], *planar[3 * j:3 * j + 3], bad_dev[name], np.int32(n))
        rows = out[start:start + n]
        if in_place:
            dst = cl.Buffer(ctx, mf.WRITE_ONLY | mf.USE_HOST_PTR, hostbuf=rows)
        else:
            dst = cl.Buffer(ctx, mf.WRITE_ONLY, rows.nbytes)
        kernel(q, (g,), None, *planar, *middle_args, dst, np.int32(n))
        if in_place:
            # the spec's way to see a USE_HOST_PTR buffer's contents; PoCL maps in place
            mapped, _ = cl.enqueue_map_buffer(q, dst, cl.map_flags.READ, 0, rows.shape,
                                              dtype, is_blocking=False)
        else:
            cl.enqueue_copy(q, rows, dst, is_blocking=False)
        if unit_bounds is not None:
            for name in loaders:
                cl.enqueue_copy(q, bad_host[name], bad_dev[name], is_blocking=False)
        q.finish()
        if in_place:
            mapped.base.release(q)
        if unit_bounds is not None:
            for name in loaders:
                flags = bad_host[name][:n if loaders[name][0].shape[0] > 1 else 1]
                if flags.any():
                    on_not_unit(name, (start if flags.size > 1 else 0)
                                + int(np.flatnonzero(flags)[0]))
    return out
