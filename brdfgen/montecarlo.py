"""Monte Carlo ground truth of a material stack (docs/design.md §2; docs/model.md §4).

Three estimators over the position-free random walk of ``kernels/mc_layered.h`` (OpenCL)
or its float64 twin :mod:`brdfgen.reference.mc_layered` (NumPy, for small sample counts):

- :func:`mc_evaluate` -- pointwise f(wi, wo) in 1/sr with its standard error (eye walk
  from wo with next-event estimation toward wi and power-heuristic MIS; the top
  interface's own reflection added analytically);
- :func:`mc_albedo` -- directional albedo ∫ f(wi, wo) cos θo dωo, in total and split by
  the deepest interface a path reached (forward walk from wi, no NEE);
- :func:`mc_lobe` -- the same forward walk binned over (θo, φo), plus the energy, mean and
  2×2 covariance of the exit directions' projected-disc coordinates per depth class.

Random numbers come from Philox4x32-10 with key = ``seed`` and counter = (direction
index, sample index, draw index, estimator), so a result is a pure function of the inputs
and the seed: independent of the chunking, the work-group layout and the device, and the
twin draws the very same numbers.  Reductions run in float64 on the host in a fixed order
(blocks of :data:`BLOCK` samples for mc_evaluate, canonical blocks of
:data:`RECORD_BLOCK` walks for the forward estimators), which keeps the bits identical
whatever ``chunk`` is.  Every estimate comes with a standard error.
"""

from __future__ import annotations

import numpy as np

from .cl.runtime import precision_dtype
from .directions import check_direction_pairs, check_directions
from .errors import InputError
from .material import Material
from .reference import mc_layered as twin
from .reference.lobe_cache import top_interface_brdf
from .reference.mc_rng import MC_TAG_EVAL, MC_TAG_FORWARD, mc_rng_init, seed_key

__all__ = ["mc_evaluate", "mc_albedo", "mc_lobe", "BLOCK", "RECORD_BLOCK", "BATCHES"]

BACKENDS = ("opencl", "numpy")
#: Samples per work item of mc_eval_blocks; fixes mc_evaluate's summation order.
BLOCK = 64
#: Forward walks per canonical reduction block (chunks are rounded up to a multiple).
RECORD_BLOCK = 4096
#: Batches (sample index mod BATCHES) for the batch-means errors of means and covariances.
BATCHES = 32
MAX_SAMPLES = 1 << 31
_DEFAULT_EVAL_CHUNK = 1 << 13     # work items (of BLOCK samples) per launch
_DEFAULT_FORWARD_CHUNK = 1 << 18  # walks per launch
_NUMPY_LANES = 1 << 14            # twin lanes per vectorised batch


# -- input validation -------------------------------------------------------------------
def _check_int(value, name, lo, hi):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(name, f"expected an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise InputError(name, f"{v} is out of range: must be >= {lo} and <= {hi}")
    return v


def _check_common(material, samples, seed, backend, precision, chunk, max_depth,
                  min_samples=2):
    material = Material.coerce(material)
    _check_int(max_depth, "max_depth", 1, 1 << 20)
    samples = _check_int(samples, "samples", min_samples, MAX_SAMPLES)
    seed = _check_int(seed, "seed", 0, (1 << 64) - 1)
    if backend not in BACKENDS:
        raise InputError("backend", f"{backend!r} is not one of {', '.join(BACKENDS)}")
    precision_dtype(precision)
    if chunk is not None:
        chunk = _check_int(chunk, "chunk", 1, 1 << 30)
    return material, samples, seed, chunk


def _stack(material: Material) -> np.ndarray:
    return twin.mc_stack(material.pack())


# -- device launches --------------------------------------------------------------------
def _device_buffers(rt, dtype, arrays):
    import pyopencl as cl
    mf = cl.mem_flags
    return [cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                      hostbuf=np.ascontiguousarray(a, dtype=dtype)) for a in arrays]


def _launch_size(n, local_size):
    if local_size is None:
        return (n,), None
    return (-(-n // local_size) * local_size,), (local_size,)


def _eval_blocks(stack, wi, wo, samples, seed, backend, precision, device, block, chunk,
                 local_size=None, max_depth=twin.MC_MAX_DEPTH, progress=None):
    """Per-(pair, block) sums and sums of squares, float64 arrays (n_pairs, n_blocks, 3),
    of the walk's per-sample estimates (the analytic top reflection excluded).
    progress: called with (work items done, work items) after each launch."""
    n_pairs = wi.shape[0]
    n_if = stack.shape[0]
    n_blocks = -(-samples // block)
    sums = np.zeros((n_pairs * n_blocks, 3))
    sq = np.zeros((n_pairs * n_blocks, 3))
    if n_pairs == 0 or n_if < 2 or stack[0, twin.MC_CONDUCTOR] != 0.0:
        return sums.reshape(n_pairs, n_blocks, 3), sq.reshape(n_pairs, n_blocks, 3)
    key = seed_key(seed)
    n_items = n_pairs * n_blocks
    if backend == "numpy":
        # the kernel's items (pair, block), each summed in sample order within one call
        step = chunk or max(1, _NUMPY_LANES // block)
        for i0 in range(0, n_items, step):
            item = np.arange(i0, min(n_items, i0 + step), dtype=np.int64)
            j0 = (item % n_blocks) * block
            size = np.minimum(j0 + block, samples) - j0
            local = np.repeat(np.arange(item.size), size)
            j = np.repeat(j0, size) + (np.arange(local.size) - np.repeat(np.cumsum(size) - size,
                                                                        size))
            pair = item[local] // n_blocks
            g = mc_rng_init(pair, j, MC_TAG_EVAL, *key)
            c = twin.mc_eval_sample(stack, n_if, wi[pair], wo[pair], max_depth, g)
            for ch in range(3):
                sums[item, ch] = np.bincount(local, c[:, ch], minlength=item.size)
                sq[item, ch] = np.bincount(local, c[:, ch] ** 2, minlength=item.size)
            if progress is not None:
                progress(i0 + item.size, n_items)
        return sums.reshape(n_pairs, n_blocks, 3), sq.reshape(n_pairs, n_blocks, 3)

    import pyopencl as cl
    from .cl.runtime import get_runtime
    rt = get_runtime(device)
    dtype = rt.check_precision(precision)
    kernel = rt.kernel("mc_layered.cl", "mc_eval_blocks", precision)
    ins = _device_buffers(rt, dtype, [wi[:, 0], wi[:, 1], wi[:, 2], wo[:, 0], wo[:, 1],
                                      wo[:, 2], stack.ravel()])
    m = min(chunk or _DEFAULT_EVAL_CHUNK, n_items)
    outs = [cl.Buffer(rt.context, cl.mem_flags.WRITE_ONLY, m * dtype.itemsize)
            for _ in range(6)]
    host = [np.empty(m, dtype) for _ in range(6)]
    for start in range(0, n_items, m):
        n = min(m, n_items - start)
        gsize, lsize = _launch_size(n, local_size)
        kernel(rt.queue, gsize, lsize, *ins[:6], ins[6], np.int32(n_if), np.uint32(key[0]),
               np.uint32(key[1]), np.uint32(samples), np.uint32(block), np.uint32(n_blocks),
               np.int32(max_depth), np.uint64(start), np.uint32(n), *outs)
        for buf, h in zip(outs, host):
            cl.enqueue_copy(rt.queue, h[:n], buf, is_blocking=False)
        rt.queue.finish()
        for ch in range(3):
            sums[start:start + n, ch] = host[ch][:n]
            sq[start:start + n, ch] = host[3 + ch][:n]
        if progress is not None:
            progress(start + n, n_items)
    return sums.reshape(n_pairs, n_blocks, 3), sq.reshape(n_pairs, n_blocks, 3)


def _forward_records(stack, wi, samples, seed, backend, precision, device, chunk,
                     local_size=None, max_depth=twin.MC_MAX_DEPTH):
    """Yield (start item, depth, w_exit, weight) of forward walks, item = stream·samples +
    sample, in item order and in pieces of whole RECORD_BLOCKs (the last may be short)."""
    n_streams = wi.shape[0]
    n_if = stack.shape[0]
    n_items = n_streams * samples
    if n_items == 0:
        return
    key = seed_key(seed)
    m = chunk or (_NUMPY_LANES if backend == "numpy" else _DEFAULT_FORWARD_CHUNK)
    m = -(-m // RECORD_BLOCK) * RECORD_BLOCK
    m = min(m, -(-n_items // RECORD_BLOCK) * RECORD_BLOCK)
    if backend == "numpy":
        for start in range(0, n_items, m):
            item = np.arange(start, min(n_items, start + m), dtype=np.int64)
            stream, sample = item // samples, item % samples
            g = mc_rng_init(stream, sample, MC_TAG_FORWARD, *key)
            depth, w, wt = twin.mc_forward_sample(stack, n_if, wi[stream], max_depth, g)
            yield start, depth, w, wt
        return

    import pyopencl as cl
    from .cl.runtime import get_runtime
    rt = get_runtime(device)
    dtype = rt.check_precision(precision)
    kernel = rt.kernel("mc_layered.cl", "mc_forward_records", precision)
    ins = _device_buffers(rt, dtype, [wi[:, 0], wi[:, 1], wi[:, 2], stack.ravel()])
    outs = [cl.Buffer(rt.context, cl.mem_flags.WRITE_ONLY, m * dtype.itemsize)
            for _ in range(6)]
    depth_buf = cl.Buffer(rt.context, cl.mem_flags.WRITE_ONLY, m * 4)
    host = [np.empty(m, dtype) for _ in range(6)]
    host_depth = np.empty(m, np.int32)
    for start in range(0, n_items, m):
        n = min(m, n_items - start)
        gsize, lsize = _launch_size(n, local_size)
        kernel(rt.queue, gsize, lsize, *ins[:3], ins[3], np.int32(n_if), np.uint32(key[0]),
               np.uint32(key[1]), np.uint32(samples), np.int32(max_depth), np.uint64(start),
               np.uint32(n), *outs, depth_buf)
        for buf, h in zip(outs, host):
            cl.enqueue_copy(rt.queue, h[:n], buf, is_blocking=False)
        cl.enqueue_copy(rt.queue, host_depth[:n], depth_buf, is_blocking=False)
        rt.queue.finish()
        w = np.stack([host[0][:n], host[1][:n], host[2][:n]], -1).astype(np.float64)
        wt = np.stack([host[3][:n], host[4][:n], host[5][:n]], -1).astype(np.float64)
        yield start, host_depth[:n].astype(np.int64), w, wt


# -- reductions -------------------------------------------------------------------------
def _mean_se(s, s2, n):
    """Mean and standard error of the mean from Σx, Σx² over n samples (float64)."""
    mean = s / n
    var = np.maximum(s2 / n - mean * mean, 0.0) * (n / (n - 1.0))
    return mean, np.sqrt(var / n)


class _ForwardTally:
    """Float64 sums over exit records, accumulated canonical block by canonical block.

    Per stream: Σw, Σw² in total and per depth class.  With ``bins``: Σw, Σw² per
    (θo, φo) bin and, per (batch, depth class), the channel-mean weight b and Σb (1, x, y,
    x², xy, y²) for the moments of the exit directions' disc coordinates."""

    def __init__(self, n_streams, n_if, samples, bins=None):
        self.n_streams, self.n_if, self.samples = n_streams, n_if, samples
        self.tot = np.zeros((n_streams, 3))
        self.tot2 = np.zeros((n_streams, 3))
        self.dep = np.zeros((n_streams * n_if, 3))
        self.dep2 = np.zeros((n_streams * n_if, 3))
        self.count = np.zeros(n_streams * n_if, np.int64)
        self.bins = bins
        if bins is not None:
            n_theta, n_phi = bins
            self.hist = np.zeros((n_theta * n_phi, 3))
            self.hist2 = np.zeros((n_theta * n_phi, 3))
            self.moments = np.zeros((BATCHES * n_if, 6))

    def add(self, start, depth, w, wt):
        for b0 in range(0, depth.size, RECORD_BLOCK):
            sl = slice(b0, min(depth.size, b0 + RECORD_BLOCK))
            self._add_block(start + b0, depth[sl], w[sl], wt[sl])

    def _add_block(self, start, depth, w, wt):
        item = start + np.arange(depth.size, dtype=np.int64)
        stream = item // self.samples
        ok = depth >= 0
        stream, depth, w, wt, sample = stream[ok], depth[ok], w[ok], wt[ok], \
            (item % self.samples)[ok]
        cls = stream * self.n_if + depth
        for ch in range(3):
            x = wt[:, ch]
            self.tot[:, ch] += np.bincount(stream, x, minlength=self.n_streams)
            self.tot2[:, ch] += np.bincount(stream, x * x, minlength=self.n_streams)
            self.dep[:, ch] += np.bincount(cls, x, minlength=self.dep.shape[0])
            self.dep2[:, ch] += np.bincount(cls, x * x, minlength=self.dep.shape[0])
        self.count += np.bincount(cls, minlength=self.dep.shape[0])
        if self.bins is None:
            return
        n_theta, n_phi = self.bins
        theta = np.arccos(np.clip(w[:, 2], -1.0, 1.0))
        phi = np.mod(np.arctan2(w[:, 1], w[:, 0]), 2.0 * np.pi)
        it = np.minimum((theta / (0.5 * np.pi) * n_theta).astype(np.int64), n_theta - 1)
        ip = np.minimum((phi / (2.0 * np.pi) * n_phi).astype(np.int64), n_phi - 1)
        b = it * n_phi + ip
        for ch in range(3):
            self.hist[:, ch] += np.bincount(b, wt[:, ch], minlength=self.hist.shape[0])
            self.hist2[:, ch] += np.bincount(b, wt[:, ch] ** 2, minlength=self.hist.shape[0])
        bw = np.mean(wt, axis=-1)
        x, y = w[:, 0], w[:, 1]
        grp = (sample % BATCHES) * self.n_if + depth
        for j, q in enumerate((bw, bw * x, bw * y, bw * x * x, bw * x * y, bw * y * y)):
            self.moments[:, j] += np.bincount(grp, q, minlength=self.moments.shape[0])


def _disc_moments(m):
    """Energy-weighted mean (…, 2) and covariance (…, 2, 2) from Σb (1, x, y, x², xy, y²);
    0 where Σb = 0."""
    sb = m[..., 0]
    ok = sb > 0.0
    inv = np.where(ok, 1.0 / np.where(ok, sb, 1.0), 0.0)
    mx, my = m[..., 1] * inv, m[..., 2] * inv
    cxx = m[..., 3] * inv - mx * mx
    cxy = m[..., 4] * inv - mx * my
    cyy = m[..., 5] * inv - my * my
    mean = np.stack([mx, my], -1)
    cov = np.stack([np.stack([cxx, cxy], -1), np.stack([cxy, cyy], -1)], -2)
    return mean, cov


# -- public estimators ------------------------------------------------------------------
def mc_evaluate(material, wi, wo, samples: int = 1024, seed: int = 0, backend: str = "opencl",
                precision: str = "float32", device: str | None = None,
                chunk: int | None = None, max_depth: int = twin.MC_MAX_DEPTH,
                progress=None):
    """Monte Carlo f(wi, wo) of ``material`` and its standard error, each (..., 3) float64
    in 1/sr (RGB, no cosine).

    wi, wo: unit vectors (..., 3) in the surface frame, broadcast together; pairs with either
    direction at or below the horizon give 0.  samples: walks per pair (2 .. 2^31).  seed:
    64-bit key of the counter-based RNG.  backend: "opencl" (``precision`` float32 or
    float64) or "numpy" (the float64 twin; ``precision`` is then ignored).  chunk: work
    items (of BLOCK samples) per launch; it changes memory use and nothing else.
    max_depth: scattering events per walk (light still trapped after that is dropped).
    progress: None, or a callable(done, total) told the work items (BLOCK walks each) done
    after each launch (e.g. a :class:`brdfgen.progress.Progress`).

    The estimate is f_top,R(wi, wo) (exact, float64) plus the mean of the walk samples; the
    standard error is that of the mean over the samples."""
    material, samples, seed, chunk = _check_common(material, samples, seed, backend,
                                                   precision, chunk, max_depth)
    wi, wo, shape = check_direction_pairs(wi, wo)
    if wi.shape[0] >= 1 << 32:
        raise InputError("wi", f"{wi.shape[0]} direction pairs; at most 2^32 - 1")
    stack = _stack(material)
    sums, sq = _eval_blocks(stack, wi, wo, samples, seed, backend, precision, device, BLOCK,
                            chunk, max_depth=max_depth, progress=progress)
    mean, se = _mean_se(sums.sum(axis=1), sq.sum(axis=1), float(samples))
    # the top interface's own reflection, exact (lobe 0 of every stack), is added
    # analytically: the walks estimate only what lies below it
    f = top_interface_brdf(wi, wo, material.pack()) + mean
    return f.reshape(shape + (3,)), se.reshape(shape + (3,))


def _forward(material, wi, samples, seed, backend, precision, device, chunk, max_depth,
             bins=None, local_size=None):
    stack = _stack(material)
    tally = _ForwardTally(wi.shape[0], stack.shape[0], samples, bins)
    for start, depth, w, wt in _forward_records(stack, wi, samples, seed, backend, precision,
                                                device, chunk, local_size, max_depth):
        tally.add(start, depth, w, wt)
    return tally


def mc_albedo(material, wi, samples: int = 65536, seed: int = 0, backend: str = "opencl",
              precision: str = "float32", device: str | None = None,
              chunk: int | None = None, max_depth: int = twin.MC_MAX_DEPTH) -> dict:
    """Directional albedo ∫ f(wi, wo) cos θo dωo of ``material`` by a forward walk from wi.

    wi: a unit vector (3,) or an array (..., 3) (one independent walk set per direction;
    at or below the horizon: 0).  Returns a dict of float64 arrays:
    ``total`` (..., 3) and ``total_se``; ``by_depth`` (..., n_interfaces, 3) and
    ``by_depth_se`` -- the albedo of the paths whose deepest interface is k (lobe k of the
    analytic model: paths that reach interface k but never go deeper; paths turned back by
    a medium count for the interface above it); ``count`` (..., n_interfaces) exiting
    paths per class; ``samples``.  chunk: walks per launch (rounded up to RECORD_BLOCK).
    Other arguments as for :func:`mc_evaluate`."""
    material, samples, seed, chunk = _check_common(material, samples, seed, backend,
                                                   precision, chunk, max_depth)
    wi = check_directions(wi, "wi")
    shape = wi.shape[:-1]
    flat = wi.reshape(-1, 3)
    n_if = len(material.interfaces)
    tally = _forward(material, flat, samples, seed, backend, precision, device, chunk,
                     max_depth)
    total, total_se = _mean_se(tally.tot, tally.tot2, float(samples))
    dep, dep_se = _mean_se(tally.dep, tally.dep2, float(samples))
    return {
        "total": total.reshape(shape + (3,)),
        "total_se": total_se.reshape(shape + (3,)),
        "by_depth": dep.reshape(shape + (n_if, 3)),
        "by_depth_se": dep_se.reshape(shape + (n_if, 3)),
        "count": tally.count.reshape(shape + (n_if,)),
        "samples": samples,
    }


def mc_lobe(material, wi, n_theta: int = 32, n_phi: int = 64, samples: int = 1 << 20,
            seed: int = 0, backend: str = "opencl", precision: str = "float32",
            device: str | None = None, chunk: int | None = None,
            max_depth: int = twin.MC_MAX_DEPTH) -> dict:
    """The reflected lobe of ``material`` lit from wi, binned over (θo, φo), by a forward
    walk without NEE (docs/model.md §4.3).

    wi: one unit vector (3,) above the horizon.  Bins: θo uniform in [0, π/2] (n_theta),
    φo uniform in [0, 2π) (n_phi).  Returns a dict of float64 arrays:

    - ``values`` (n_theta, n_phi, 3): the exit-weight histogram divided by N and by the
      bin's solid angle, i.e. the average of f(wi, wo) cos θo over the bin (1/sr);
      ``stderr`` the same shape; ``theta_edges``, ``phi_edges`` (radians), ``solid_angle``;
    - ``albedo`` (3,), ``albedo_se``: Σ values · solid_angle;
    - per depth class k (the deepest interface reached, as in :func:`mc_albedo`):
      ``energy`` (n_interfaces, 3), ``energy_se``; ``mean`` (n_interfaces, 2) and ``cov``
      (n_interfaces, 2, 2) of the exit directions' disc coordinates (ωx, ωy), weighted by
      the channel-mean exit weight, with ``mean_se``, ``cov_se`` from batch means over
      BATCHES interleaved batches (0 where a class has no paths); ``count``;
    - ``samples``.

    Other arguments as for :func:`mc_albedo`.
    """
    material, samples, seed, chunk = _check_common(material, samples, seed, backend,
                                                   precision, chunk, max_depth,
                                                   min_samples=2 * BATCHES)
    n_theta = _check_int(n_theta, "n_theta", 1, 4096)
    n_phi = _check_int(n_phi, "n_phi", 1, 8192)
    wi = check_directions(wi, "wi")
    if wi.shape != (3,):
        raise InputError("wi", f"mc_lobe takes one direction of shape (3,), got {wi.shape}")
    if not wi[2] > 0.0:
        raise InputError("wi", f"must be above the horizon (wi.z > 0), got wi.z = {wi[2]}")
    n_if = len(material.interfaces)
    tally = _forward(material, wi[None, :], samples, seed, backend, precision, device, chunk,
                     max_depth, bins=(n_theta, n_phi))
    n = float(samples)
    theta_edges = np.linspace(0.0, 0.5 * np.pi, n_theta + 1)
    phi_edges = np.linspace(0.0, 2.0 * np.pi, n_phi + 1)
    solid = (np.cos(theta_edges[:-1]) - np.cos(theta_edges[1:]))[:, None] * \
        np.diff(phi_edges)[None, :]
    hist, hist_se = _mean_se(tally.hist, tally.hist2, n)
    values = hist.reshape(n_theta, n_phi, 3) / solid[..., None]
    stderr = hist_se.reshape(n_theta, n_phi, 3) / solid[..., None]
    energy, energy_se = _mean_se(tally.dep, tally.dep2, n)
    total, total_se = _mean_se(tally.tot, tally.tot2, n)
    mom = tally.moments.reshape(BATCHES, n_if, 6)
    mean, cov = _disc_moments(mom.sum(axis=0))
    bmean, bcov = _disc_moments(mom)
    has = mom[..., 0] > 0.0
    n_b = np.maximum(has.sum(axis=0), 2)
    dm = np.where(has[..., None], bmean - mean[None], 0.0)
    dc = np.where(has[..., None, None], bcov - cov[None], 0.0)
    # batch means: each batch holds 1/BATCHES of the walks, so the spread of the batch
    # estimates over sqrt(BATCHES) is the error of the pooled one (the ratio estimator's
    # bias is O(1/batch size) and negligible for the sample counts this is used with)
    cov_se = np.sqrt((dc ** 2).sum(axis=0) / (n_b * (n_b - 1.0))[:, None, None])
    mean_se = np.sqrt((dm ** 2).sum(axis=0) / (n_b * (n_b - 1.0))[:, None])
    return {
        "values": values, "stderr": stderr, "theta_edges": theta_edges,
        "phi_edges": phi_edges, "solid_angle": solid,
        "albedo": total[0], "albedo_se": total_se[0],
        "energy": energy, "energy_se": energy_se, "mean": mean, "mean_se": mean_se,
        "cov": cov, "cov_se": cov_se, "count": tally.count.copy(), "samples": samples,
    }
