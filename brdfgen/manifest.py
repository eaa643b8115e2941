"""Checksums for CI (DESIGN.md §6): a manifest of every baked output and its comparison.

Per output the manifest records the spec hash (material + spec + options + code version),
a hash of the decoded data in a canonical form — not the file bytes, which differ between
OpenEXR library versions — summary statistics, device and precision.  ``compare_datasets``
produces the readable diff that ``brdfgen verify`` prints.

Every function here walks the data in blocks of at most :data:`BLOCK_BYTES` along the
leading axes, so a memory-mapped multi-GB table is hashed, summarised and compared in
bounded memory; the results do not depend on the block size except for the last bits of
the summary means.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError, display_path
from .io.atomic import atomic_write_bytes

__all__ = ["data_digest", "summary", "fingerprint", "compare_datasets", "compare_summaries",
           "Diff", "load_manifest", "check_manifest_key", "check_manifest_entry",
           "write_manifest", "default_tolerance", "MANIFEST_VERSION",
           "DEFAULT_TOLERANCE", "BLOCK_BYTES"]

MANIFEST_VERSION = 1
#: Largest manifest :func:`load_manifest` reads (an entry is ~3 KiB: ~20000 outputs).
MAX_MANIFEST_BYTES = 64 << 20
#: Entry fields with the JSON types they must have when present (None is allowed where
#: listed); the rest of an entry is carried along unread.
_ENTRY_TYPES = {"output": (str,), "kind": (str,), "name": (str,), "format": (str,),
                "describe": (str,), "spec_hash": (str,), "spec_parts": (dict,),
                "data_hash": (str, type(None)), "hash_of": (str,),
                "summary": (dict, type(None)), "shape": (list, type(None)),
                "channels": (list, type(None)), "dtype": (str, type(None)),
                "device": (str, type(None)), "device_id": (str, type(None)),
                "precision": (str,), "tolerance": (dict, type(None)), "recipe": (dict,),
                "source": (str,), "brdfgen_version": (str,), "local": (dict,)}
#: Longest manifest key (a path relative to the manifest).
MAX_KEY_CHARS = 4096
#: Largest block (bytes of the array's own dtype) hashed or compared at once.
BLOCK_BYTES = 32 << 20
#: Tolerance (rtol, atol; atol in the data's unit, 1/sr for tables) where bit-identical
#: output is not promised (another device or precision).  float32 kernels on different
#: OpenCL devices differ by a few ulps per operation (FMA contraction, builtin accuracy),
#: which the layered recursion compounds to ~1e-5 relative; 1e-3 leaves margin without
#: hiding a real change.  float64 results agree to ~1e-12.
DEFAULT_TOLERANCE = {"float32": {"rtol": 1e-3, "atol": 1e-6},
                     "float64": {"rtol": 1e-9, "atol": 1e-12}}


def default_tolerance(precision: str) -> dict:
    """{rtol, atol} for a precision name (float32 when unknown)."""
    return dict(DEFAULT_TOLERANCE.get(precision, DEFAULT_TOLERANCE["float32"]))


def _blocks(data: np.ndarray, start: int = 0):
    """(flat element offset, block) pairs covering ``data`` in C order, each block a view of
    whole leading-axis slices holding at most BLOCK_BYTES (recursing into one slice when a
    single slice is larger, but never splitting the last axis, the channels), so
    concatenating the blocks gives the C-order array."""
    if data.ndim == 0:
        yield start, data.reshape(1)
        return
    row = int(np.prod(data.shape[1:], dtype=np.int64))
    row_bytes = max(1, row * data.dtype.itemsize)
    if row_bytes > BLOCK_BYTES and data.ndim > 2:
        for i in range(data.shape[0]):
            yield from _blocks(data[i], start + i * row)
        return
    step = max(1, BLOCK_BYTES // row_bytes)
    for i in range(0, data.shape[0], step):
        yield start + i * row, data[i:i + step]


def _preamble(ds, dtype) -> bytes:
    pre = {"dtype": dtype.str, "shape": list(ds.data.shape), "channels": list(ds.channels),
           "axes": [{"name": a.name, "warp": a.warp, "sampling": a.sampling,
                     "values": [float(v).hex() for v in a.values]} for a in ds.axes]}
    return json.dumps(pre, sort_keys=True).encode()


class _Stats:
    """Per-channel accumulators of :func:`summary`."""

    def __init__(self, channels):
        self.channels = list(channels)
        c = len(self.channels)
        self.lo = [math.inf] * c
        self.hi = [-math.inf] * c
        self.total = [0.0] * c
        self.finite = [0] * c
        self.non_finite = [0] * c
        self.negative = [0] * c

    def add(self, block: np.ndarray) -> None:
        flat = np.asarray(block, np.float64).reshape(-1, block.shape[-1])
        for c in range(flat.shape[1]):
            x = flat[:, c]
            fin = np.isfinite(x)
            xf = x[fin]
            self.non_finite[c] += int(x.size - xf.size)
            if xf.size:
                self.lo[c] = min(self.lo[c], float(xf.min()))
                self.hi[c] = max(self.hi[c], float(xf.max()))
                self.total[c] += float(xf.sum())
                self.finite[c] += int(xf.size)
                self.negative[c] += int((xf < 0).sum())

    def result(self) -> dict:
        out = {}
        for c, name in enumerate(self.channels):
            n = self.finite[c]
            out[name] = {"min": self.lo[c] if n else None, "max": self.hi[c] if n else None,
                         "mean": self.total[c] / n if n else None,
                         "non_finite": self.non_finite[c], "negative": self.negative[c]}
        return out


def fingerprint(ds) -> tuple[str, dict]:
    """(:func:`data_digest`, :func:`summary`) of a dataset in one pass over its data."""
    data = ds.data
    le = data.dtype.newbyteorder("<")
    h = hashlib.sha256(_preamble(ds, le))
    stats = _Stats(ds.channels)
    for _, block in _blocks(data if data.ndim else data.reshape(1)):
        part = np.ascontiguousarray(block, dtype=le)
        h.update(memoryview(part).cast("B"))
        stats.add(block)
    return h.hexdigest(), stats.result()


def data_digest(ds) -> str:
    """SHA-256 of the decoded data in canonical form: a JSON preamble (dtype, shape,
    channel names, axes with their sample coordinates as float64 hex) then the array as
    C-contiguous little-endian bytes of its own dtype."""
    data = ds.data
    le = data.dtype.newbyteorder("<")
    h = hashlib.sha256(_preamble(ds, le))
    for _, block in _blocks(data):
        h.update(memoryview(np.ascontiguousarray(block, dtype=le)).cast("B"))
    return h.hexdigest()


def summary(ds) -> dict:
    """Per-channel min, max, mean (finite values) and counts of non-finite and negative
    values (negative = MERL's 'no value' marker where a format uses it)."""
    stats = _Stats(ds.channels)
    for _, block in _blocks(ds.data):
        stats.add(block)
    return stats.result()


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
    shape = expected.data.shape
    exact = rtol == 0 and atol == 0
    n_bad = 0
    max_abs = max_rel = 0.0
    worst = None                      # (deviation, flat index, e, a, rel) of the worst bad cell
    size = int(np.prod(shape, dtype=np.int64))
    for (off, eb), (_, ab) in zip(_blocks(expected.data), _blocks(actual.data)):
        e = np.asarray(eb, np.float64).ravel()
        a = np.asarray(ab, np.float64).ravel()
        both_nan = np.isnan(e) & np.isnan(a)
        dev = np.where(both_nan, 0.0, np.abs(a - e))
        dev = np.where(np.isnan(dev), np.inf, dev)
        if exact:
            bad = ~(both_nan | (a == e))
        else:
            bad = dev > atol + rtol * np.abs(np.where(np.isfinite(e), e, 0.0))
        rel = dev / np.maximum(np.abs(e), 1e-30)
        max_abs = max(max_abs, float(dev.max(initial=0.0)))
        max_rel = max(max_rel, float(rel[np.isfinite(rel)].max(initial=0.0)))
        k = int(bad.sum())
        if k:
            n_bad += k
            j = int(np.argmax(np.where(bad, dev, -1.0)))
            if worst is None or dev[j] > worst[0]:
                worst = (float(dev[j]), off + j, e[j], a[j], float(rel[j]))
    if not n_bad:
        return Diff(True, f"identical within tolerance (max |Δ| = {max_abs:.3g})", max_abs,
                    max_rel)
    dev, flat, e, a, rel = worst
    index = np.unravel_index(flat, shape)
    msg = (f"{n_bad} of {size} values differ (tolerance rtol={rtol:g}, atol={atol:g}); "
           f"worst at {_coords(expected, index)}: expected {e:.9g}, got {a:.9g} "
           f"(|Δ| = {dev:.3g}, rel {rel:.3g})")
    return Diff(False, msg, max_abs, max_rel)


def compare_summaries(expected: dict, actual: dict, rtol: float = 0.0,
                      atol: float = 0.0) -> Diff:
    """Compare two :func:`summary` dicts (per-channel min, max, mean and counts) within
    |a − e| ≤ atol + rtol·|e|: the check left when the expected data itself is not at
    hand.  The message lists every statistic that is off."""
    if set(expected) != set(actual):
        return Diff(False, f"channels {sorted(actual)} differ from {sorted(expected)}")
    off = []
    worst = 0.0
    for ch in expected:
        for key in ("min", "max", "mean", "non_finite", "negative"):
            e, a = expected[ch].get(key), actual[ch].get(key)
            if e is None or a is None:
                if e != a:
                    off.append(f"{ch} {key} {e} -> {a}")
                continue
            d = abs(float(a) - float(e))
            worst = max(worst, d)
            allowed = 0.0 if key in ("non_finite", "negative") else atol + rtol * abs(float(e))
            if d > allowed:
                off.append(f"{ch} {key} {e:.9g} -> {a:.9g}")
    if off:
        return Diff(False, "summary statistics differ: " + "; ".join(off), worst)
    return Diff(True, f"summary statistics agree (max |Δ| = {worst:.3g})", worst)


def load_manifest(path) -> dict:
    """The parsed manifest at ``path``, every entry checked (InputError naming the file
    and the entry when it is missing, not a brdfgen manifest, or malformed).

    A manifest is untrusted input (docs/scenes.md, "Safety guarantees"): each key must be
    a relative path that names a file of its entry's format (:func:`check_manifest_key`),
    so a manifest cannot make ``verify`` or ``bake`` read or hash an arbitrary file such
    as ``../../../../etc/hostname``; each entry must be an object whose known fields have
    their types (:data:`_ENTRY_TYPES`) and whose recipe has a kind."""
    from .io.checks import open_regular, parse_json, read_exact
    where = display_path(path)
    try:
        f, size = open_regular(path, "manifest")
    except InputError as exc:
        msg = str(exc).split(": ", 1)[-1]
        raise InputError(where, "manifest not found" if msg == "file not found" else msg) \
            from None
    with f:
        if size > MAX_MANIFEST_BYTES:
            raise InputError(where, f"is {size} bytes, more than the {MAX_MANIFEST_BYTES} "
                             "a manifest may be")
        raw = read_exact(f, size, path, "manifest", "manifest")
    try:
        doc = parse_json(raw, path, "manifest", "the manifest")
    except InputError as exc:
        raise InputError(where, f"not a JSON manifest: {exc.reason}") from None
    if doc.get("brdfgen_manifest") != MANIFEST_VERSION or \
            not isinstance(doc.get("outputs"), dict):
        raise InputError(where, "not a brdfgen manifest (missing brdfgen_manifest/outputs)")
    for key, entry in doc["outputs"].items():
        check_manifest_entry(key, entry, where)
    return doc


def check_manifest_key(key, fmt) -> str | None:
    """What is wrong with ``key`` as the manifest key of an output of format ``fmt``
    (None when nothing is): it must be a relative POSIX path without NUL, control
    characters, backslashes, empty or ``.`` components, with ``..`` only leading (as
    os.path.relpath writes it), whose file name ends in an extension of ``fmt``."""
    from .io import formats
    if not isinstance(key, str) or not 1 <= len(key) <= MAX_KEY_CHARS:
        return f"a key must be a path of 1 to {MAX_KEY_CHARS} characters"
    if not key.isprintable() or "\\" in key:
        return "holds a control character, NUL or backslash"
    if key.startswith("/"):
        return "is an absolute path; keys are relative to the manifest"
    parts = key.split("/")
    lead = 0
    while lead < len(parts) and parts[lead] == "..":
        lead += 1
    rest = parts[lead:]
    if not rest or any(p in ("", ".", "..") for p in rest):
        return "is not a normalised relative path to a file"
    module = formats().get(fmt) if isinstance(fmt, str) else None
    if module is None:
        return f"its format {fmt!r} is not one of {', '.join(formats())}"
    if not rest[-1].lower().endswith(tuple(module.EXTENSIONS)):
        return f"does not end in a {fmt} extension ({', '.join(module.EXTENSIONS)})"
    return None


def check_manifest_entry(key, entry, where: str = "manifest") -> None:
    """InputError naming the manifest ``where`` and the entry unless ``entry`` is a
    well-formed manifest entry for ``key``."""
    shown = display_path(key)[:200] if isinstance(key, str) else repr(key)
    if not isinstance(entry, dict):
        raise InputError(where, f"outputs[{shown!r}]: an entry must be a JSON object, got "
                         f"{type(entry).__name__}")
    for field_name, types in _ENTRY_TYPES.items():
        if field_name in entry and not isinstance(entry[field_name], types):
            want = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise InputError(where, f"outputs[{shown!r}].{field_name}: expected {want}, got "
                             f"{type(entry[field_name]).__name__}")
    if "output" not in entry or "format" not in entry:
        raise InputError(where, f"outputs[{shown!r}]: an entry needs 'output' and 'format'")
    problem = check_manifest_key(key, entry["format"])
    if problem is not None:
        raise InputError(where, f"outputs[{shown!r}]: the key {problem}; it is not read")
    recipe = entry.get("recipe")
    lut_name = recipe.get("lut") if recipe is not None else None
    if recipe is not None and (recipe.get("kind") not in ("table", "lut") or
                               (recipe["kind"] == "lut" and not isinstance(lut_name, str))):
        raise InputError(where, f"outputs[{shown!r}].recipe: not a table or LUT recipe")
    tol = entry.get("tolerance") or {}
    for name in ("rtol", "atol"):
        v = tol.get(name, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not \
                math.isfinite(v) or v < 0:
            raise InputError(where, f"outputs[{shown!r}].tolerance.{name}: expected a "
                             f"finite number >= 0, got {v!r}")


def manifest_bytes(doc: dict) -> bytes:
    """The exact bytes :func:`write_manifest` writes for ``doc`` (stable key order)."""
    doc = dict(doc, brdfgen_manifest=MANIFEST_VERSION)
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode()


def write_manifest(path, doc: dict):
    """Write ``doc`` as the manifest at ``path``, atomically."""
    atomic_write_bytes(path, manifest_bytes(doc))
