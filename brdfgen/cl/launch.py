"""Launch helpers for the entry kernels that map direction pairs to RGB values."""

from __future__ import annotations

import numpy as np

from .runtime import get_runtime

__all__ = ["run_pairs_kernel"]


def run_pairs_kernel(source: str, kernel_name: str, middle_args, wi, wo, precision: str,
                     device=None, chunk: int = 1 << 21) -> np.ndarray:
    """Run a kernel with signature (wi_x, wi_y, wi_z, wo_x, wo_y, wo_z, *middle_args,
    f_r, f_g, f_b, n) over (N, 3) direction arrays, in chunks of at most ``chunk`` pairs.

    middle_args: device buffers / numpy scalars (e.g. brdfgen.model.MaterialArgs.kernel_args()).
    Returns (N, 3) values in the precision's dtype.
    """
    import pyopencl as cl

    rt = get_runtime(device)
    dtype = rt.check_precision(precision)
    kernel = rt.kernel(source, kernel_name, precision)
    q, ctx = rt.queue, rt.context
    mf = cl.mem_flags
    n_total = wi.shape[0]
    out = np.empty((n_total, 3), dtype)
    m = min(chunk, max(n_total, 1))
    in_bufs = [cl.Buffer(ctx, mf.READ_ONLY, m * dtype.itemsize) for _ in range(6)]
    out_bufs = [cl.Buffer(ctx, mf.WRITE_ONLY, m * dtype.itemsize) for _ in range(3)]
    host_out = [np.empty(m, dtype) for _ in range(3)]
    for start in range(0, n_total, m):
        n = min(m, n_total - start)
        cols = [wi[start:start + n, j] for j in range(3)] + [wo[start:start + n, j]
                                                             for j in range(3)]
        for buf, col in zip(in_bufs, cols):
            cl.enqueue_copy(q, buf, np.ascontiguousarray(col, dtype=dtype), is_blocking=False)
        kernel(q, (n,), None, *in_bufs, *middle_args, *out_bufs, np.int32(n))
        for buf, host in zip(out_bufs, host_out):
            cl.enqueue_copy(q, host[:n], buf, is_blocking=False)
        q.finish()
        for j in range(3):
            out[start:start + n, j] = host_out[j][:n]
    return out
