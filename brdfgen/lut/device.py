"""Packing a single-channel LUT for the device lookups of ``kernels/lut_lookup.h``."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..io.dataset import Dataset, axis_values, warp_forward
from ..reference.lut_lookup import LUT_HEADER_STRIDE, SAMPLING_CODES, WARP_CODES

__all__ = ["pack_for_device", "packed_header_size"]


def packed_header_size(ndim: int) -> int:
    """Number of header reals before the data: 1 + 5 ndim."""
    return 1 + LUT_HEADER_STRIDE * ndim


def pack_for_device(ds: Dataset, channel: str | None = None) -> np.ndarray:
    """Flat float64 array: ``[ndim, (n, warp code, sampling code, u_lo, u_hi) per axis,
    data of one channel in C order]`` (layout documented in kernels/lut_lookup.h; warp
    codes linear 0, sqrt 1, square 2, log 3; sampling centres 0, nodes 1; u = warp(x) of the
    axis range ends, so a descending axis has u_hi < u_lo).

    channel: which channel to pack; may be omitted for single-channel LUTs (fgd, tir).
    Axes must be regular (``Axis.regular``: what every brdfgen LUT and file has), because
    the device recomputes sample positions from the header instead of searching values.
    """
    if not isinstance(ds, Dataset):
        raise InputError("ds", f"expected a brdfgen.io.Dataset, got {type(ds).__name__}")
    if channel is None:
        if len(ds.channels) != 1:
            raise InputError("channel", f"the dataset has channels {list(ds.channels)}; "
                             "name the one to pack")
        c = 0
    else:
        if channel not in ds.channels:
            raise InputError("channel", f"{channel!r} is not one of {list(ds.channels)}")
        c = ds.channels.index(channel)
    header = [float(len(ds.axes))]
    for a in ds.axes:
        if a.warp not in WARP_CODES or a.sampling not in SAMPLING_CODES or a.periodic:
            raise InputError(f"axes.{a.name}", f"warp {a.warp!r} / sampling {a.sampling!r} "
                             f"{'(periodic) ' if a.periodic else ''}cannot be looked up on "
                             "the device")
        lo, hi = a.range
        n = a.values.size
        expected = axis_values(lo, hi, n, a.warp, a.sampling)
        if not np.allclose(expected, a.values, rtol=1e-9, atol=1e-12):
            raise InputError(f"axes.{a.name}", "values are not the regular grid of its range, "
                             "warp and sampling")
        header += [float(n), float(WARP_CODES[a.warp]), float(SAMPLING_CODES[a.sampling]),
                   float(warp_forward(a.warp, lo)), float(warp_forward(a.warp, hi))]
    data = np.ascontiguousarray(ds.data[..., c], np.float64).ravel()
    return np.concatenate([np.asarray(header, np.float64), data])
