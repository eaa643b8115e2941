"""Baking a resolved :class:`~brdfgen.lut.spec.LUTSpec` into a :class:`~brdfgen.io.Dataset`.

All integrals run in OpenCL (``kernels/lut_bake.cl``): one work-item per cell, each summing
its deterministic rule in a fixed order, so the same spec gives the same bits on the same
device and precision, whatever the chunking.  The host only lays out cell coordinates,
builds the rule's nodes (:func:`brdfgen.reference.lut_quadrature.lut_rule`) and assembles
channels (sums of two kernel outputs, and the exactly rounded μ sums of the E_avg LUTs).
"""

from __future__ import annotations

import hashlib
import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import InputError
from ..io.dataset import Axis, Dataset
from .catalog import AVG_MU_NODES, LUTS
from .spec import LUTSpec
from .spread import exit_incident_cosine

__all__ = ["bake_lut", "bake_spec", "evaluate_spec", "resolve", "dataset_axes", "code_digest",
           "KIND_CODES", "exit_incident_cosine"]

#: spec kind -> (kernel LUT_KIND, channel assembly)
KIND_CODES = {"albedo": 0, "dfg": 1, "dfg_multiscatter": 1, "fgd": 2, "dielectric": 3,
              "tir": 4, "albedo_avg": 0, "dielectric_avg": 3, "dielectric_rt": 5}
#: kinds computed on the host (NumPy), not by the LUT kernels
HOST_KINDS = ("transmission_spread",)

_CHUNK = 1 << 16
#: Cells per launch when a progress callback listens: a LUT of one default chunk
#: (kulla_conty_dielectric, 65536 cells, ~10 s) still reports as it goes; the values do not
#: depend on the chunking (tests/test_lut_bake.py)
_PROGRESS_CHUNK = 1 << 13
#: work-group size of every launch (global sizes are padded to it): PoCL compiles a kernel
#: once per work-group size, so a fixed one keeps that to one compile per kernel
LOCAL_SIZE = 32
#: default η of kinds that do not depend on it (never read by their integrands)
_UNUSED_ETA = 1.5

_CODE_FILES = ("lut_bake.cl", "lut_integrands.h", "lut_quadrature.h", "fresnel.h",
               "microfacet_ggx.h", "frame.h", "brdfgen_real.h")


@lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of what determines a LUT's values besides its spec: the kernel sources it
    builds from, this module and the rule builder (part of every cache key)."""
    from ..cl.runtime import kernels_dir
    from ..reference import lut_quadrature
    h = hashlib.sha256()
    for name in _CODE_FILES:
        h.update(name.encode())
        h.update((kernels_dir() / name).read_bytes())
    from . import spread
    for path in (Path(__file__), Path(lut_quadrature.__file__), Path(spread.__file__)):
        h.update(path.read_bytes())
    return h.hexdigest()


def resolve(name: str, resolution=None, samples=None, **switches) -> LUTSpec:
    """The concrete spec of catalogue LUT ``name`` for these choices."""
    if not isinstance(name, str) or name not in LUTS:
        raise InputError("name", f"{name!r} is not a LUT; choose one of {', '.join(LUTS)}")
    return LUTS[name].resolve(resolution, samples, **switches)


def dataset_axes(spec: LUTSpec) -> list:
    """The :class:`~brdfgen.io.Axis` list of a resolved spec, in data order (a descending
    axis, row_order = top_down, runs from its hi to its lo end)."""
    out = []
    for a in spec.axes:
        lo, hi = (a.hi, a.lo) if a.descending else (a.lo, a.hi)
        out.append(Axis.regular(a.name, lo, hi, a.size, a.warp, a.sampling))
    return out


def _runtime(device):
    from ..cl.runtime import get_runtime
    return get_runtime(device)


def _precision(spec: LUTSpec, rt) -> str:
    rt.check_precision(spec.precision)
    return spec.precision


def _to_dev(q, a, dtype, n_pad=None):
    """Device copy of a, padded by repeating its last element to n_pad entries."""
    import pyopencl.array as cla
    a = np.ascontiguousarray(a, dtype)
    if n_pad is not None and n_pad > a.size:
        a = np.concatenate([a, np.repeat(a[-1:], n_pad - a.size)])
    return cla.to_device(q, a)


def padded(n: int) -> int:
    """Global size for n work-items: n rounded up to LOCAL_SIZE."""
    return max(LOCAL_SIZE, -(-n // LOCAL_SIZE) * LOCAL_SIZE)


def run_cells(kind: int, mu, alpha, eta, kappa, samples: int, precision: str = "float64",
              device=None, progress=None):
    """(v0, v1) float64 of ``lut_cell_integral`` for cells given by flat coordinate arrays
    (kernels/lut_integrands.h), launched in chunks."""
    import pyopencl.array as cla
    from ..reference.lut_quadrature import lut_rule
    rt = _runtime(device)
    dtype = rt.check_precision(precision)
    q = rt.queue
    kernel = rt.kernel("lut_bake.cl", "lut_bake_cells", precision)
    gl_x, gl_w = lut_rule(samples)
    dx, dw = _to_dev(q, gl_x, dtype), _to_dev(q, gl_w, dtype)
    shape = np.shape(mu)
    coords = [np.ascontiguousarray(np.broadcast_to(np.asarray(c, np.float64), shape).ravel())
              for c in (mu, alpha, eta, kappa)]
    n_total = coords[0].size
    v0, v1 = np.empty(n_total), np.empty(n_total)
    step = _CHUNK if progress is None else _PROGRESS_CHUNK
    for start in range(0, n_total, step):
        n = min(step, n_total - start)
        g = padded(n)
        bufs = [_to_dev(q, c[start:start + n], dtype) for c in coords]
        o0, o1 = cla.empty(q, n, dtype), cla.empty(q, n, dtype)
        kernel(q, (g,), (LOCAL_SIZE,), np.int32(kind), *[b.data for b in bufs], dx.data,
               dw.data, np.int32(samples), o0.data, o1.data, np.int32(n))
        v0[start:start + n] = o0.get()
        v1[start:start + n] = o1.get()
        if progress is not None:
            progress(start + n, n_total)
    return v0, v1


def run_fgd(mu_values, alpha_values, eta, kappa, pair, samples: int, precision="float64",
            device=None, progress=None):
    """FGD of cells (eta, kappa, pair index into the (mu, alpha) pairs) by the two kernels of
    lut_bake.cl: per pair the weights of the rule in c, then per cell Σ ω_j F(c_j) (or the
    direct integral where the dielectric TIR kink forbids interpolation)."""
    import pyopencl.array as cla
    from ..reference.lut_integrands import LUT_FGD_MOMENTS, lut_fgd_c_rule
    from ..reference.lut_quadrature import lut_rule
    rt = _runtime(device)
    dtype = rt.check_precision(precision)
    q = rt.queue
    k_pairs = rt.kernel("lut_bake.cl", "lut_fgd_pair_weights", precision)
    k_cells = rt.kernel("lut_bake.cl", "lut_fgd_cells", precision)
    gl_x, gl_w = lut_rule(samples)
    c_x, c_w = lut_fgd_c_rule()
    dx, dw, dcx, dcw = (_to_dev(q, a, dtype) for a in (gl_x, gl_w, c_x, c_w))
    mu_values = np.ascontiguousarray(mu_values, np.float64)
    alpha_values = np.ascontiguousarray(alpha_values, np.float64)
    n_pairs = mu_values.size
    omega = cla.empty(q, n_pairs * LUT_FGD_MOMENTS, dtype)
    k_pairs(q, (padded(n_pairs),), (LOCAL_SIZE,), _to_dev(q, mu_values, dtype).data,
            _to_dev(q, alpha_values, dtype).data, dx.data, dw.data, np.int32(samples), dcx.data,
            dcw.data, omega.data, np.int32(n_pairs))
    pair = np.ascontiguousarray(pair, np.int32)
    eta, kappa = (np.ascontiguousarray(a, np.float64) for a in (eta, kappa))
    n_total = pair.size
    out = np.empty(n_total)
    step = _CHUNK if progress is None else _PROGRESS_CHUNK
    for start in range(0, n_total, step):
        n = min(step, n_total - start)
        sl = slice(start, start + n)
        p = pair[sl]
        bufs = [cla.to_device(q, p), _to_dev(q, mu_values[p], dtype),
                _to_dev(q, alpha_values[p], dtype), _to_dev(q, eta[sl], dtype),
                _to_dev(q, kappa[sl], dtype)]
        o = cla.empty(q, n, dtype)
        k_cells(q, (padded(n),), (LOCAL_SIZE,), *[b.data for b in bufs], omega.data, dcx.data, dx.data, dw.data,
                np.int32(samples), o.data, np.int32(n))
        out[sl] = o.get()
        if progress is not None:
            progress(start + n, n_total)
    return out


def _coords(spec: LUTSpec, grids: dict, shape):
    """(μ, α, η, κ) arrays of the given shape from named coordinate grids."""
    def get(name, default):
        v = grids.get(name)
        return np.broadcast_to(np.asarray(default if v is None else v, np.float64), shape)
    return get("cos_theta", 1.0), get("alpha", 0.0), get("eta", _UNUSED_ETA), get("kappa", 0.0)


def _avg_rule():
    """(μ_j, W_j): 2 ∫ E μ dμ = Σ W_j E(μ_j) with Gauss-Legendre in t = sqrt μ."""
    x, w = np.polynomial.legendre.leggauss(AVG_MU_NODES)
    t, w = 0.5 * (x + 1.0), 0.5 * w
    return t * t, 4.0 * t ** 3 * w


def evaluate_spec(spec: LUTSpec, device=None, progress=None, **coords) -> np.ndarray:
    """The LUT's channels evaluated directly (no table) at coordinates given per axis name
    (arrays broadcast together): (..., n_channels) float64.  The bake is this on the grid."""
    names = [a.name for a in spec.axes]
    missing = [n for n in names if n not in coords]
    extra = [n for n in coords if n not in names]
    if missing or extra:
        raise InputError("coords", f"LUT {spec.name!r} needs exactly the axes {names}; "
                         f"missing {missing}, unknown {extra}")
    arrays = np.broadcast_arrays(*[np.asarray(coords[n], np.float64) for n in names])
    shape = arrays[0].shape
    grids = dict(zip(names, (a.ravel() for a in arrays)))
    kind = spec.kind
    n = arrays[0].size
    if kind in HOST_KINDS:
        from .spread import spread_cells
        mu, alpha, eta, _ = _coords(spec, grids, (n,))
        kp, kq = spread_cells(mu, alpha, eta)
        if progress is not None:
            progress(n, n)
        return np.stack([kp, kq], axis=-1).reshape(shape + (2,))
    rt = _runtime(device)
    precision = _precision(spec, rt)
    code = KIND_CODES[kind]
    if kind == "fgd":
        mu, alpha, eta, kappa = _coords(spec, grids, (n,))
        chans = [run_fgd(mu, alpha, eta, kappa, np.arange(n), spec.samples, precision, device,
                         progress)]
    elif kind.endswith("_avg"):
        mu_j, w_j = _avg_rule()
        _, alpha, eta, kappa = _coords(spec, grids, (n,))
        rep = lambda a: np.repeat(a, mu_j.size)                                 # noqa: E731
        v0, v1 = run_cells(code, np.tile(mu_j, n), rep(alpha), rep(eta), rep(kappa),
                           spec.samples, precision, device, progress)
        e = (v0 + v1).reshape(n, mu_j.size)
        chans = [np.array([math.fsum(w_j * row) for row in e])]
    else:
        # dielectric_rt cells take the axis cosine: for η < 1 the kernel turns it into the
        # incident one itself (lut_integrands.h lut_exit_incident_cosine)
        mu, alpha, eta, kappa = _coords(spec, grids, (n,))
        v0, v1 = run_cells(code, mu, alpha, eta, kappa, spec.samples, precision, device,
                           progress)
        chans = {"albedo": lambda: [v0], "dfg": lambda: [v0, v1],
                 "dfg_multiscatter": lambda: [v1, v0 + v1], "dielectric": lambda: [v0 + v1],
                 "dielectric_rt": lambda: [v0, v1], "tir": lambda: [v0]}[kind]()
    return np.stack(chans, axis=-1).reshape(shape + (len(spec.channels),))


def bake_spec(spec: LUTSpec, device=None, progress=None) -> Dataset:
    """Bake a resolved spec on its grid."""
    axes = dataset_axes(spec)
    grids = np.meshgrid(*[a.values for a in axes], indexing="ij")
    coords = {a.name: g for a, g in zip(axes, grids)}
    rt = _runtime(device)
    if spec.kind == "fgd" and [a.name for a in axes] == ["cos_theta", "alpha", "eta", "kappa"]:
        # the (μ, α) pairs are the leading axes: ω once per pair, shared by all (η, κ)
        n_mu, n_alpha, n_eta, n_kappa = (a.values.size for a in axes)
        mu_p, alpha_p = (g.ravel() for g in np.meshgrid(axes[0].values, axes[1].values,
                                                        indexing="ij"))
        pair = np.repeat(np.arange(n_mu * n_alpha), n_eta * n_kappa)
        eta = np.tile(coords["eta"][0, 0].ravel(), n_mu * n_alpha)
        kappa = np.tile(coords["kappa"][0, 0].ravel(), n_mu * n_alpha)
        values = run_fgd(mu_p, alpha_p, eta, kappa, pair, spec.samples,
                         _precision(spec, rt), device, progress)
        data = values.reshape(spec.shape)
    else:
        data = evaluate_spec(spec, device, progress, **coords)
    if not np.all(np.isfinite(data)):
        raise RuntimeError(f"LUT {spec.name}: non-finite values baked (a kernel bug)")
    digest = code_digest()
    meta = {"lut": spec.to_json(), "spec_hash": spec.hash(digest), "code_digest": digest,
            "generator": f"brdfgen {__version__}",
            "device": "NumPy (host)" if spec.kind in HOST_KINDS else rt.name}
    return Dataset(np.ascontiguousarray(data.astype(spec.dtype)), axes, spec.channels, meta)


def bake_lut(name: str, resolution=None, samples=None, device=None, progress=None,
             **switches) -> Dataset:
    """Bake catalogue LUT ``name`` (brdfgen.lut.LUTS) into a Dataset.

    resolution: one size per axis in data order (or one int for all); samples: the
    Gauss–Legendre order of the rule; switches: the LUT's parameterisation choices
    (``LUTS[name].switches``: nov, roughness, sampling, row_order, side, precision, dtype).
    Bad input raises :class:`~brdfgen.errors.InputError` naming the parameter.
    """
    return bake_spec(resolve(name, resolution, samples, **switches), device, progress)
