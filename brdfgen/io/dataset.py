"""The in-memory form of every LUT and table brdfgen writes or reads (docs/design.md §4).

A :class:`Dataset` is ``data`` shaped (n_axis0, …, n_axisK, n_channels), its :class:`Axis`
list in data order, channel names and a JSON-able ``meta`` dict.  Each axis records the
physical coordinate of every sample (``values``), the warp under which samples are evenly
spaced, the sampling (cell ``centers`` or ``nodes``) and its ``range``.
:meth:`Dataset.sample` interpolates multilinearly in the warped coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["Axis", "Dataset", "WARPS", "warp_forward", "warp_inverse", "axis_values",
           "layout_from_json", "check_name", "MAX_NAME_CHARS"]

#: Axis names fixed by docs/design.md §4.
AXIS_NAMES = ("cos_theta", "alpha", "eta", "kappa", "theta_h", "phi_h", "theta_d", "phi_d",
              "theta_i", "phi_i", "theta_o", "phi_o")

#: warp name -> (forward x -> u, inverse u -> x); samples are evenly spaced in u.
WARPS = {
    "linear": (lambda x: x, lambda u: u),
    # MERL's θh and perceptual roughness: u = sqrt(x) (x ≥ 0)
    "sqrt": (lambda x: np.sqrt(np.maximum(x, 0.0)), lambda u: np.square(u)),
    "square": (lambda x: np.square(x), lambda u: np.sqrt(np.maximum(u, 0.0))),
    "log": (lambda x: np.log(x), lambda u: np.exp(u)),
}
SAMPLINGS = ("centers", "nodes")
#: Longest axis or channel name (merl4d's fixed records hold 16 and 8 bytes).
MAX_NAME_CHARS = 256


def check_name(name, what: str) -> str:
    """``name`` when it is a usable axis or channel name: a non-empty printable string of
    at most :data:`MAX_NAME_CHARS` characters (no control characters, no lone surrogates
    from bytes that are not UTF-8), else InputError naming ``what``."""
    if not isinstance(name, str) or not 1 <= len(name) <= MAX_NAME_CHARS or \
            not name.isprintable():
        shown = name if not isinstance(name, str) else name[:40]
        raise InputError(what, f"{shown!r} is not a name: a non-empty printable string of at "
                         f"most {MAX_NAME_CHARS} characters")
    return name


def _domain_ok(warp: str, values: np.ndarray) -> bool:
    """Whether ``values`` lie where ``warp`` is defined (sqrt: x >= 0, log: x > 0)."""
    if warp == "sqrt":
        return bool(np.all(values >= 0.0))
    if warp == "log":
        return bool(np.all(values > 0.0))
    return True


def warp_forward(warp: str, x):
    return WARPS[warp][0](np.asarray(x, np.float64))


def warp_inverse(warp: str, u):
    return WARPS[warp][1](np.asarray(u, np.float64))


def axis_values(lo: float, hi: float, n: int, warp: str = "linear",
                sampling: str = "centers") -> np.ndarray:
    """Physical coordinates of n samples over [lo, hi], evenly spaced in the warped
    coordinate: cell centres ((i + ½)/n) or nodes (i/(n − 1), both ends included)."""
    if warp not in WARPS:
        raise InputError("warp", f"{warp!r} is not one of {', '.join(WARPS)}")
    if sampling not in SAMPLINGS:
        raise InputError("sampling", f"{sampling!r} is not one of {', '.join(SAMPLINGS)}")
    ulo, uhi = warp_forward(warp, lo), warp_forward(warp, hi)
    if sampling == "centers":
        t = (np.arange(n) + 0.5) / n
    else:
        t = np.arange(n) / (n - 1) if n > 1 else np.zeros(1)
    return warp_inverse(warp, ulo + (uhi - ulo) * t)


@dataclass
class Axis:
    """One axis of a dataset.  ``values`` in the axis's physical unit (radians for angles,
    α for roughness even when warped perceptually)."""

    name: str
    values: np.ndarray
    warp: str = "linear"
    sampling: str = "centers"
    range: tuple[float, float] | None = None
    periodic: bool = False

    def __post_init__(self):
        check_name(self.name, "axes.name")
        self.values = np.asarray(self.values, np.float64)
        if self.values.ndim != 1 or self.values.size < 1:
            raise InputError("axes", f"axis {self.name!r}: values must be a 1-D list of at "
                             f"least one sample, got shape {self.values.shape}")
        if self.range is None:
            self.range = (float(self.values[0]), float(self.values[-1]))
        self.range = (float(self.range[0]), float(self.range[1]))

    @classmethod
    def regular(cls, name, lo, hi, n, warp="linear", sampling="centers", periodic=False):
        return cls(name, axis_values(lo, hi, n, warp, sampling), warp, sampling, (lo, hi),
                   periodic)

    def to_json(self) -> dict:
        return {"name": self.name, "size": int(self.values.size), "warp": self.warp,
                "sampling": self.sampling, "range": list(self.range),
                "periodic": self.periodic, "values": [float(v) for v in self.values]}

    @classmethod
    def from_json(cls, d) -> "Axis":
        """The axis of a :meth:`to_json` document, every field checked (InputError naming
        what is wrong: a file's layout is untrusted input)."""
        if not isinstance(d, dict):
            raise InputError("axes", f"an axis must be a JSON object, got {type(d).__name__}")
        name = check_name(d.get("name"), "axes.name")
        where = f"axis {name!r}"
        values = d.get("values")
        if not isinstance(values, list) or not values:
            raise InputError("axes", f"{where}: 'values' must be a non-empty list")
        if not all(_finite_number(v) for v in values):
            raise InputError("axes", f"{where}: 'values' must all be finite numbers")
        if "size" in d and (not _integer(d["size"]) or d["size"] != len(values)):
            raise InputError("axes", f"{where}: 'size' {d['size']!r} is not the number of "
                             f"values ({len(values)})")
        warp, sampling = d.get("warp"), d.get("sampling")
        if warp not in WARPS or sampling not in SAMPLINGS:
            raise InputError("axes", f"{where}: warp {warp!r} / sampling {sampling!r} is not "
                             f"one of {', '.join(WARPS)} / {', '.join(SAMPLINGS)}")
        rng = d.get("range")
        if not isinstance(rng, list) or len(rng) != 2 or not all(map(_finite_number, rng)):
            raise InputError("axes", f"{where}: 'range' must be two finite numbers")
        periodic = d.get("periodic", False)
        if not isinstance(periodic, bool):
            raise InputError("axes", f"{where}: 'periodic' must be true or false")
        vals = np.asarray(values, np.float64)
        step = np.diff(vals)
        if vals.size > 1 and not (np.all(step > 0) or np.all(step < 0)):
            raise InputError("axes", f"{where}: values are not strictly monotonic")
        if not _domain_ok(warp, vals) or not _domain_ok(warp, np.asarray(rng, np.float64)):
            raise InputError("axes", f"{where}: values or range outside the domain of the "
                             f"{warp} warp")
        if periodic and rng[0] == rng[1]:
            raise InputError("axes", f"{where}: a periodic axis needs a range of non-zero "
                             "length")
        return cls(name, vals, warp, sampling, (float(rng[0]), float(rng[1])), periodic)

    def continuous_index(self, x) -> np.ndarray:
        """Fractional sample index of coordinates x (clamped to the end samples, wrapped
        on periodic axes)."""
        u = warp_forward(self.warp, x)
        uv = warp_forward(self.warp, self.values)
        n = uv.size
        if n == 1:
            return np.zeros_like(u)
        if self.periodic:
            ulo, uhi = warp_forward(self.warp, self.range[0]), warp_forward(self.warp, self.range[1])
            period = uhi - ulo
            step = period / n
            return np.mod((u - uv[0]) / step, n)
        idx = np.arange(n, dtype=np.float64)
        if uv[0] > uv[-1]:   # descending axis (e.g. a LUT in top-down row order)
            return np.interp(u, uv[::-1], idx[::-1])
        return np.interp(u, uv, idx)


@dataclass
class Dataset:
    """data (n0, …, nK, C), axes in data order, channel names, metadata."""

    data: np.ndarray
    axes: list
    channels: tuple
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.channels = tuple(self.channels)
        shape = tuple(a.values.size for a in self.axes) + (len(self.channels),)
        if self.data.shape != shape:
            raise ValueError(f"data shape {self.data.shape} does not match axes and channels "
                             f"{shape}")

    def axis(self, name: str) -> Axis:
        for a in self.axes:
            if a.name == name:
                return a
        raise KeyError(name)

    def layout_json(self) -> dict:
        return {"axes": [a.to_json() for a in self.axes], "channels": list(self.channels),
                "dtype": str(self.data.dtype), "shape": list(self.data.shape)}

    def sample(self, method: str = "linear", *, skip_negative: bool = False,
               **coords) -> np.ndarray:
        """Interpolate at coordinates given per axis name (arrays broadcast together);
        returns (..., n_channels).  method: "linear" (multilinear in the warped
        coordinates) or "nearest".  skip_negative: cells whose first channel is negative
        (a table's "no value", MERL's convention) are left out -- of a linear lookup with
        the other corners' weights renormalised, so a lookup near the horizon is not
        dragged toward −1; a lookup with no valid corner, or a nearest cell without a
        value, gives 0."""
        names = [a.name for a in self.axes]
        missing = [n for n in names if n not in coords]
        extra = [n for n in coords if n not in names]
        if missing or extra:
            raise InputError("coords", f"need exactly the axes {names}; missing {missing}, "
                             f"unknown {extra}")
        if method not in ("linear", "nearest"):
            raise InputError("method", f"{method!r} is not one of linear, nearest")
        xs = np.broadcast_arrays(*[np.asarray(coords[n], np.float64) for n in names])
        shape = xs[0].shape
        idx = [a.continuous_index(x.ravel()) for a, x in zip(self.axes, xs)]
        data = self.data
        if method == "nearest":
            ii = []
            for a, t in zip(self.axes, idx):
                n = a.values.size
                k = np.rint(t).astype(np.int64)
                ii.append(np.mod(k, n) if a.periodic else np.clip(k, 0, n - 1))
            v = np.asarray(data[tuple(ii)], np.float64)
            if skip_negative:
                v = np.where(v[:, :1] >= 0.0, v, 0.0)
            return v.reshape(shape + (data.shape[-1],))
        lo, frac = [], []
        for t in idx:
            f = np.floor(t)
            lo.append(f.astype(np.int64))
            frac.append(t - f)
        m = len(idx[0])
        out = np.zeros((m, data.shape[-1]), np.float64)
        wsum = np.zeros(m)
        for corner in range(1 << len(self.axes)):
            w = np.ones(m)
            sel = []
            for d, a in enumerate(self.axes):
                n = a.values.size
                bit = (corner >> d) & 1
                k = lo[d] + bit
                k = np.mod(k, n) if a.periodic else np.clip(k, 0, n - 1)
                w = w * (frac[d] if bit else 1.0 - frac[d])
                sel.append(k)
            v = np.asarray(data[tuple(sel)], np.float64)
            if skip_negative:
                w = np.where(v[:, 0] >= 0.0, w, 0.0)
                wsum += w
            out += w[:, None] * v
        if skip_negative:
            ok = wsum > 0.0
            out[ok] /= wsum[ok, None]
            out[~ok] = 0.0
        return out.reshape(shape + (data.shape[-1],))


def _integer(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _finite_number(x) -> bool:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


def layout_from_json(lay, max_axes: int = 16) -> tuple:
    """``(axes, channels, shape)`` of a file's layout document (:meth:`Dataset.layout_json`:
    axes, channels, shape), every field checked against the others; InputError naming
    what is wrong.  ``shape`` is the data shape, axes' sizes then the channel count."""
    if not isinstance(lay, dict):
        raise InputError("layout", f"must be a JSON object, got {type(lay).__name__}")
    axes_doc, channels, shape = lay.get("axes"), lay.get("channels"), lay.get("shape")
    if not isinstance(axes_doc, list) or not 1 <= len(axes_doc) <= max_axes:
        raise InputError("layout.axes", f"must be a list of 1 to {max_axes} axes")
    axes = [Axis.from_json(a) for a in axes_doc]
    if not isinstance(channels, list) or not channels:
        raise InputError("layout.channels", "must be a non-empty list of names")
    channels = tuple(check_name(c, "layout.channels") for c in channels)
    if len(set(channels)) != len(channels):
        raise InputError("layout.channels", f"{list(channels)} repeats a name")
    want = [a.values.size for a in axes] + [len(channels)]
    if not isinstance(shape, list) or not all(_integer(n) for n in shape) or shape != want:
        raise InputError("layout.shape", f"{shape!r} does not match the axes' sizes and the "
                         f"channel count {want}")
    return axes, channels, tuple(want)


def finite_float(x) -> float:
    v = float(x)
    return v if math.isfinite(v) else float("nan")
