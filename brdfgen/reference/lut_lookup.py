"""Twin of ``kernels/lut_lookup.h``: multilinear lookup into a packed LUT.

The packed array is what :func:`brdfgen.lut.pack_for_device` returns: ``[ndim, then per
axis (n, warp code, sampling code, u_lo, u_hi), then the data in C order]`` (the header
file documents the layout).  Coordinates are physical (μ, α, η, κ), clamped to each axis'
range, warped, interpolated multilinearly in the warped coordinates with the end samples
held beyond the first/last cell centre -- the rule of :meth:`brdfgen.io.Dataset.sample`.
Coordinates broadcast against each other.

Why not scipy.interpolate.RegularGridInterpolator: it interpolates linearly in the
physical coordinates, while these LUTs are linear in the warped ones (√μ, √α, log η),
with clamped ends and descending axes; and as the twin of ``lut_lookup.h`` this function
must do the kernel's arithmetic on the kernel's packed array, term for term.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines

__all__ = ["LUT_HEADER_STRIDE", "LUT_WARP_LINEAR", "LUT_WARP_SQRT", "LUT_WARP_SQUARE",
           "LUT_WARP_LOG", "LUT_SAMPLING_CENTERS", "LUT_SAMPLING_NODES", "WARP_CODES", "SAMPLING_CODES", "lut_data_offset",
           "lut_warp_forward", "lut_axis_weight", "lut_axis_size", "lut_upper", "lut_lookup",
           "lut_lookup3", "lut_lookup4"]

_H = header_defines("lut_lookup.h")
LUT_HEADER_STRIDE = _H["LUT_HEADER_STRIDE"]
LUT_WARP_LINEAR, LUT_WARP_SQRT = _H["LUT_WARP_LINEAR"], _H["LUT_WARP_SQRT"]
LUT_WARP_SQUARE, LUT_WARP_LOG = _H["LUT_WARP_SQUARE"], _H["LUT_WARP_LOG"]
LUT_SAMPLING_CENTERS, LUT_SAMPLING_NODES = _H["LUT_SAMPLING_CENTERS"], _H["LUT_SAMPLING_NODES"]
#: warp name -> code in the packed header (kernels/lut_lookup.h LUT_WARP_*).
WARP_CODES = {"linear": LUT_WARP_LINEAR, "sqrt": LUT_WARP_SQRT, "square": LUT_WARP_SQUARE,
              "log": LUT_WARP_LOG}
#: sampling name -> code (LUT_SAMPLING_*).
SAMPLING_CODES = {"centers": LUT_SAMPLING_CENTERS, "nodes": LUT_SAMPLING_NODES}

_TINY = np.finfo(np.float64).tiny


def lut_data_offset(lut) -> int:
    """Index of the first data value: 1 + 5 ndim."""
    return 1 + LUT_HEADER_STRIDE * int(lut[0])


def lut_warp_forward(warp, x):
    """u = warp(x) after clamping x into the warp's domain (NaN clamps like C's fmax)."""
    x = np.asarray(x, np.float64)
    if warp == LUT_WARP_SQRT:
        return np.sqrt(np.fmax(x, 0.0))
    if warp == LUT_WARP_SQUARE:
        return np.square(np.fmax(x, 0.0))
    if warp == LUT_WARP_LOG:
        return np.log(np.fmax(x, _TINY))
    return x


def lut_axis_weight(lut, axis, x):
    """``(i0, w)``: lower sample index (<= n − 2) and the weight of sample i0 + 1."""
    a = lut[1 + LUT_HEADER_STRIDE * axis: 1 + LUT_HEADER_STRIDE * (axis + 1)]
    n, warp, nodes = int(a[0]), int(a[1]), int(a[2]) == LUT_SAMPLING_NODES
    u_lo, u_hi = float(a[3]), float(a[4])
    x = np.asarray(x, np.float64)
    if n <= 1 or not u_hi != u_lo:
        return np.zeros(x.shape, np.int64), np.zeros(x.shape)
    f = (lut_warp_forward(warp, x) - u_lo) / (u_hi - u_lo)
    f = np.fmin(np.fmax(f, 0.0), 1.0)
    t = f * (n - 1) if nodes else f * n - 0.5
    t = np.fmin(np.fmax(t, 0.0), float(n - 1))
    i = np.minimum(np.floor(t).astype(np.int64), n - 2)
    return i, t - i


def lut_axis_size(lut, axis) -> int:
    return int(lut[1 + LUT_HEADER_STRIDE * axis])


def lut_upper(i, n):
    """Sample index i + 1 clamped to the axis (for n = 1 both corners are sample 0)."""
    return np.minimum(np.asarray(i) + 1, n - 1)


def lut_lookup(lut, *coords):
    """Multilinear lookup of a packed LUT of any dimension (coords in axis order)."""
    lut = np.asarray(lut, np.float64)
    ndim = int(lut[0])
    if len(coords) != ndim:
        raise ValueError(f"the LUT has {ndim} axes, got {len(coords)} coordinates")
    coords = np.broadcast_arrays(*[np.asarray(c, np.float64) for c in coords])
    sizes = [lut_axis_size(lut, d) for d in range(ndim)]
    data = lut[lut_data_offset(lut):].reshape(sizes)
    lower, weight = zip(*[lut_axis_weight(lut, d, coords[d]) for d in range(ndim)])
    out = np.zeros(coords[0].shape)
    for corner in range(1 << ndim):
        w = np.ones(coords[0].shape)
        idx = []
        for d in range(ndim):
            bit = (corner >> (ndim - 1 - d)) & 1
            idx.append(lut_upper(lower[d], sizes[d]) if bit else lower[d])
            w = w * (weight[d] if bit else 1.0 - weight[d])
        out = out + w * data[tuple(idx)]
    return out


def lut_lookup3(lut, x0, x1, x2):
    """Trilinear lookup of a packed 3D LUT."""
    if int(lut[0]) != 3:
        raise ValueError(f"lut_lookup3 needs a 3D LUT, got {int(lut[0])}D")
    return lut_lookup(lut, x0, x1, x2)


def lut_lookup4(lut, x0, x1, x2, x3):
    """Quadrilinear lookup of a packed 4D LUT."""
    if int(lut[0]) != 4:
        raise ValueError(f"lut_lookup4 needs a 4D LUT, got {int(lut[0])}D")
    return lut_lookup(lut, x0, x1, x2, x3)
