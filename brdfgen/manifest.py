"""Checksums for CI (DESIGN.md §6): a manifest of every baked output and its comparison.

Per output the manifest records the spec hash (material + spec + options + code version),
a hash of the decoded data in a canonical form — not the file bytes, which differ between
OpenEXR library versions — summary statistics, device and precision.  ``compare_datasets``
produces the readable diff that ``brdfgen verify`` prints.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .io.atomic import atomic_write_bytes

__all__ = ["data_digest", "summary", "compare_datasets", "Diff", "load_manifest",
           "write_manifest", "MANIFEST_VERSION"]

MANIFEST_VERSION = 1


def data_digest(ds) -> str:
    """SHA-256 of the decoded data in canonical form: a JSON preamble (dtype, shape,
    channel names, axes with their sample coordinates as float64 hex) then the array as
    C-contiguous little-endian bytes of its own dtype."""
    data = np.ascontiguousarray(ds.data)
    le = data.astype(data.dtype.newbyteorder("<"), copy=False)
    pre = {"dtype": le.dtype.str, "shape": list(data.shape), "channels": list(ds.channels),
           "axes": [{"name": a.name, "warp": a.warp, "sampling": a.sampling,
                     "values": [float(v).hex() for v in a.values]} for a in ds.axes]}
    h = hashlib.sha256(json.dumps(pre, sort_keys=True).encode())
    h.update(le.tobytes())
    return h.hexdigest()


def summary(ds) -> dict:
    """Per-channel min, max, mean (finite values) and counts of non-finite and negative
    values (negative = MERL's 'no value' marker where a format uses it)."""
    out = {}
    data = np.asarray(ds.data, np.float64)
    for c, name in enumerate(ds.channels):
        x = data[..., c]
        fin = np.isfinite(x)
        xf = x[fin]
        out[name] = {"min": float(xf.min()) if xf.size else None,
                     "max": float(xf.max()) if xf.size else None,
                     "mean": float(xf.mean()) if xf.size else None,
                     "non_finite": int((~fin).sum()), "negative": int((xf < 0).sum())}
    return out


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
    e = np.asarray(expected.data, np.float64)
    a = np.asarray(actual.data, np.float64)
    both_nan = np.isnan(e) & np.isnan(a)
    dev = np.where(both_nan, 0.0, np.abs(a - e))
    dev = np.where(np.isnan(dev), np.inf, dev)
    allowed = atol + rtol * np.abs(np.where(np.isfinite(e), e, 0.0))
    bad = dev > allowed
    if rtol == 0 and atol == 0:
        bad = ~(both_nan | (a == e))
    n_bad = int(bad.sum())
    rel = dev / np.maximum(np.abs(e), 1e-30)
    worst = np.unravel_index(int(np.argmax(np.where(bad, dev, -1.0) if n_bad else dev)), e.shape)
    max_abs, max_rel = float(dev.max(initial=0.0)), float(rel[np.isfinite(rel)].max(initial=0.0))
    if not n_bad:
        return Diff(True, f"identical within tolerance (max |Δ| = {max_abs:.3g})", max_abs, max_rel)
    msg = (f"{n_bad} of {e.size} values differ (tolerance rtol={rtol:g}, atol={atol:g}); "
           f"worst at {_coords(expected, worst)}: expected {e[worst]:.9g}, got {a[worst]:.9g} "
           f"(|Δ| = {dev[worst]:.3g}, rel {rel[worst]:.3g})")
    return Diff(False, msg, max_abs, max_rel)


def load_manifest(path) -> dict:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(str(path), "manifest not found") from None
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"not a JSON manifest: {exc}") from None
    if doc.get("brdfgen_manifest") != MANIFEST_VERSION or not isinstance(doc.get("outputs"), dict):
        raise InputError(str(path), "not a brdfgen manifest (missing brdfgen_manifest/outputs)")
    return doc


def write_manifest(path, doc: dict):
    doc = dict(doc, brdfgen_manifest=MANIFEST_VERSION)
    atomic_write_bytes(path, (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode())
