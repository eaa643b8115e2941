"""Float64 replica of the warps a renderer builds from an RGL ``.bsdf`` file.

Mitsuba 3 (``include/mitsuba/core/distr_2d.h``, ``Marginal2D<Float, D, true>``) and
pbrt-v4 (``PiecewiseLinear2D<D>``) turn each 2D table of the file into the *bilinear
interpolant* of its node values (nodes at i/(n − 1) on [0, 1]²; the last axis is x) and,
for the sampling tables, into the exact inverse-CDF transform of that interpolant: the
marginal in y first, then the conditional in x ("continuous" marginal warping).  Extra
parameters (φi, θi and, for the colour data, the wavelength or channel) select slices that
are blended linearly: every table entry a lookup touches is the weighted sum of the
neighbouring slices' entries.

The writer needs the forward map s → u (``sample``) at exact slices, to place the colour
data where the renderer will read it; the reader needs the inverse u → s (``invert``) and
plain lookups (``eval``) with blended slices.  Both follow the renderer's arithmetic step
by step (same clipping, same segment formulas), in float64 on the float32 values stored
in the file.
"""

from __future__ import annotations

import numpy as np

__all__ = ["EPSILON", "theta_to_u", "u_to_theta", "phi_to_u", "u_to_phi", "ParamGrid",
           "Marginal2D", "bilinear"]

#: dr::Epsilon<float>: Mitsuba clips samples to [ε, 1 − ε] before warping.
EPSILON = 2.0 ** -24


# -- the unit-square coordinates of the format (measured.cpp theta2u / phi2u) ----------
def theta_to_u(theta):
    """u = sqrt(2θ/π): the square-root warp that crowds samples near the pole."""
    return np.sqrt(np.maximum(np.asarray(theta, np.float64), 0.0) * (2.0 / np.pi))


def u_to_theta(u):
    return np.square(np.asarray(u, np.float64)) * (np.pi / 2.0)


def phi_to_u(phi):
    """u = (φ + π)/2π: φ ∈ [−π, π] → [0, 1]."""
    return (np.asarray(phi, np.float64) + np.pi) / (2.0 * np.pi)


def u_to_phi(u):
    return (2.0 * np.asarray(u, np.float64) - 1.0) * np.pi


# -- parameter slices ---------------------------------------------------------------------
class ParamGrid:
    """The slice parameters of a conditional table: one 1D array of node values per
    parameter, in the file's order (the last parameter varies fastest between slices)."""

    def __init__(self, values):
        self.values = [np.asarray(v, np.float64).ravel() for v in values]
        sizes = [v.size for v in self.values]
        strides, acc = [0] * len(sizes), 1
        for d in range(len(sizes) - 1, -1, -1):
            strides[d] = acc if sizes[d] > 1 else 0
            acc *= sizes[d]
        self.strides = strides
        self.n_slices = acc

    def weights(self, params):
        """(slice indices (K, N), weights (K, N)) of the 2^D blended slices for each of N
        parameter tuples (a list of D arrays); Distribution2D::interpolate_weights."""
        n = np.broadcast(*[np.asarray(p) for p in params]).size if params else 1
        idx = np.zeros((1, n), np.int64)
        w = np.ones((1, n))
        for d, vals in enumerate(self.values):
            if vals.size == 1:
                continue
            p = np.broadcast_to(np.asarray(params[d], np.float64), (n,))
            # math::find_interval: the interval [v_i, v_i+1] with v_i < p, clamped
            i = np.clip(np.searchsorted(vals, p, side="left") - 1, 0, vals.size - 2)
            p0, p1 = vals[i], vals[i + 1]
            w1 = np.clip((p - p0) / (p1 - p0), 0.0, 1.0)
            step = self.strides[d] * i
            idx = np.concatenate([idx + step, idx + step + self.strides[d]])
            w = np.concatenate([w * (1.0 - w1), w * w1])
        return idx, w


def bilinear(v00, v10, v01, v11, x, y):
    """warp::square_to_bilinear_pdf: lerp(lerp(v00, v10, x), lerp(v01, v11, x), y)."""
    return (v00 * (1.0 - x) + v10 * x) * (1.0 - y) + (v01 * (1.0 - x) + v11 * x) * y


def _lerp(a, b, t):
    return a + (b - a) * t


def _sample_segment(sample, inv_width, v0, v1):
    """Position t ∈ [0, 1] in a segment whose linear density runs from v0 to v1 where the
    integral from 0 to t equals ``sample`` (Marginal2D::sample_segment)."""
    non_const = np.abs(v0 - v1) > 1e-4 * (v0 + v1)
    divisor = np.where(non_const, v0 - v1, v0 + v1)
    s = sample * 2.0 * inv_width
    s = np.where(non_const, v0 - np.sqrt(np.maximum(v0 * v0 + s * (v1 - v0), 0.0)), s)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(divisor != 0.0, s / np.where(divisor != 0.0, divisor, 1.0), s)


def _invert_segment(sample, width, v0, v1):
    return sample * _lerp(v0, v1, 0.5 * sample) * width


class Marginal2D:
    """A (conditional) continuous marginal warp over [0, 1]² of node values
    ``data`` (..., H, W) — or just the bilinear interpolant when ``normalize`` and
    ``sampling`` are off, as for the colour, NDF and σ tables."""

    def __init__(self, data, params: ParamGrid | None = None, normalize: bool = True,
                 sampling: bool = True):
        data = np.asarray(data, np.float64)
        h, w = data.shape[-2:]
        if h < 2 or w < 2:
            raise ValueError("Marginal2D needs at least 2 × 2 nodes")
        # without parameters, leading axes are independent slices (for sample())
        self.params = params if params is not None else ParamGrid([])
        n_slices = self.params.n_slices if params is not None else data.size // (h * w)
        data = data.reshape(n_slices, h, w)
        self.h, self.w = h, w
        if sampling:
            scale_x, scale_y = 0.5 / (w - 1), 0.5 / (h - 1)
            cond = np.cumsum(scale_x * (data[:, :, :-1] + data[:, :, 1:]), axis=2)
            row_sum = cond[:, :, -1]
            marg = np.cumsum(scale_y * (row_sum[:, :-1] + row_sum[:, 1:]), axis=1)
            norm = 1.0 / marg[:, -1] if normalize else np.ones(data.shape[0])
            self.cond = cond * norm[:, None, None]
            self.marg = marg * norm[:, None]
            data = data * norm[:, None, None]
        elif normalize:
            total = (data[:, :-1, :-1] + data[:, :-1, 1:] + data[:, 1:, :-1]
                     + data[:, 1:, 1:]).sum(axis=(1, 2))
            data = data / (0.25 / ((w - 1) * (h - 1)) * total)[:, None, None]
        self.data = data
        self.normalized = normalize

    # -- lookups with blended slices ----------------------------------------------------
    def _gather(self, table, sl, wt, flat_idx):
        """Σ_k w_k table[slice_k].flat[idx]: the blended entry (N,) of every query."""
        t = table.reshape(table.shape[0], -1)
        return np.sum(wt * t[sl, flat_idx[None, :]], axis=0)

    def eval(self, pos, params=()):
        """The interpolant at pos (N, 2) ∈ [0, 1]² (x, y) for parameter tuples ``params``."""
        pos = np.clip(np.asarray(pos, np.float64), 0.0, 1.0)
        x, y = pos[:, 0] * (self.w - 1), pos[:, 1] * (self.h - 1)
        ox = np.minimum(x.astype(np.int64), self.w - 2)
        oy = np.minimum(y.astype(np.int64), self.h - 2)
        x, y = x - ox, y - oy
        sl, wt = self.params.weights(list(params))
        i = oy * self.w + ox
        g = lambda k: self._gather(self.data, sl, wt, i + k)   # noqa: E731
        return bilinear(g(0), g(1), g(self.w), g(self.w + 1), x, y)

    def invert(self, u, params=()):
        """(s (N, 2), pdf (N,)): the sample that :meth:`sample` maps to u
        (Marginal2D::invert_continuous), for blended slices."""
        u = np.clip(np.asarray(u, np.float64), 0.0, 1.0)
        w, h = self.w, self.h
        x, y = u[:, 0] * (w - 1), u[:, 1] * (h - 1)
        px = np.minimum(x.astype(np.int64), w - 2)
        py = np.minimum(y.astype(np.int64), h - 2)
        x, y = x - px, y - py
        sl, wt = self.params.weights(list(params))
        d = lambda k: self._gather(self.data, sl, wt, py * w + px + k)   # noqa: E731
        v00, v10, v01, v11 = d(0), d(1), d(w), d(w + 1)
        c0, c1 = _lerp(v00, v01, y), _lerp(v10, v11, y)
        pdf = _lerp(c0, c1, x)
        x = _invert_segment(x, 1.0 / (w - 1), c0, c1)
        wc = w - 1
        cond = lambda r, k: self._gather(self.cond, sl, wt, r * wc + k)   # noqa: E731
        prev = np.maximum(px - 1, 0)
        before = _lerp(cond(py, prev), cond(py + 1, prev), y)
        x = x + np.where(px > 0, before, 0.0)
        r0, r1 = cond(py, wc - 1), cond(py + 1, wc - 1)
        x = x / _lerp(r0, r1, y)
        y = _invert_segment(y, 1.0 / (h - 1), r0, r1)
        marg = lambda k: self._gather(self.marg, sl, wt, k)   # noqa: E731
        y = y + np.where(py > 0, marg(np.maximum(py - 1, 0)), 0.0)
        if not self.normalized:
            y = y / marg(np.full_like(py, h - 2))
        return np.stack([x, y], -1), pdf

    # -- sampling at one slice ----------------------------------------------------------
    def sample(self, s, slice_index: int = 0):
        """(u (N, 2), pdf (N,)): warp uniform samples s (N, 2) through slice
        ``slice_index`` (Marginal2D::sample_continuous at a parameter that hits a slice
        exactly, which is where the writer evaluates)."""
        s = np.clip(np.asarray(s, np.float64), EPSILON, 1.0 - EPSILON)
        data, cond, marg = self.data[slice_index], self.cond[slice_index], \
            self.marg[slice_index]
        w, h = self.w, self.h
        x, y = s[:, 0].copy(), s[:, 1].copy()
        if not self.normalized:
            y = y * marg[-1]
        # dr::binary_search over [0, n_marg − 1]: the first row whose CDF reaches y
        row = np.minimum(np.searchsorted(marg, y, side="left"), h - 2)
        y = y - np.where(row > 0, marg[np.maximum(row - 1, 0)], 0.0)
        r0, r1 = cond[row, w - 2], cond[row + 1, w - 2]
        y = _sample_segment(y, h - 1, r0, r1)
        x = x * _lerp(r0, r1, y)
        # the conditional CDF of the blended row, searched per sample
        rows = _lerp(cond[row], cond[row + 1], y[:, None])            # (N, w − 1)
        col = np.minimum(np.sum(rows < x[:, None], axis=1), w - 2)
        x = x - np.where(col > 0, rows[np.arange(col.size), np.maximum(col - 1, 0)], 0.0)
        c0 = _lerp(data[row, col], data[row + 1, col], y)
        c1 = _lerp(data[row, col + 1], data[row + 1, col + 1], y)
        x = _sample_segment(x, w - 1, c0, c1)
        u = np.stack([(col + x) / (w - 1), (row + y) / (h - 1)], -1)
        return u, _lerp(c0, c1, x)
