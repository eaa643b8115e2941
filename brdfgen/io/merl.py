"""MERL ``.binary`` isotropic BRDF files (Matusik et al. 2003), exactly the published
layout (docs/formats.md, MERL, docs/design.md §4):

- 3 little-endian int32: 90, 90, 180 (θh, θd, φd counts);
- 3 planes of 1,458,000 little-endian float64, R then G then B; in a plane the index is
  ``φd + 180·θd + 180·90·θh`` (φd fastest);
- stored value × (1/1500, 1.15/1500, 1.66/1500) is the BRDF in 1/sr, so the writer divides
  by those factors; negative = no value (we write −1 there, as Nielsen et al.'s reader
  normalises it); 12 + 34,992,000 = 34,992,012 bytes.

Bins: θh bin j covers [(j/90)², ((j+1)/90)²]·π/2 (MERL's sqrt warp), θd and φd 1° bins,
φd ∈ [0, π) (readers fold φd < 0 by +π: reciprocity).  The file cannot say where in a bin
its value was taken; brdfgen evaluates at bin centres — θh = ((j+0.5)/90)²·π/2,
θd = (k+0.5)·π/180, φd = (i+0.5)·π/180 — and records that, the material, options and
package version in a JSON sidecar ``<file>.binary.json`` that also holds the SHA-256 of the
file (a sidecar that does not match is ignored with a warning: MERL files come from
elsewhere too, and a sidecar that does not belong must not be trusted).

Round trip: float32 tables read back identical (the sidecar records the dtype).  The
format stores value / scale in float64, and x → x·scale does not reach every float64:
the writer picks, of the float64 values next to value / scale, one whose product gives
the value back exactly, and where none does (rare), read-back differs by one ulp.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError, external_stacklevel
from .atomic import atomic_path, atomic_write_bytes
from .checks import damaged, open_regular, read_into, read_json_file
from .dataset import Axis, Dataset

FORMAT = "merl"
EXTENSIONS = (".binary",)

SHAPE = (90, 90, 180)
N_BINS = SHAPE[0] * SHAPE[1] * SHAPE[2]          # 1,458,000
HEADER = struct.pack("<3i", *SHAPE)
HEADER_BYTES = len(HEADER)                       # 12
FILE_SIZE = HEADER_BYTES + 3 * N_BINS * 8        # 34,992,012
#: MERL's RED_SCALE, GREEN_SCALE, BLUE_SCALE (BRDFRead.cpp), as the C code computes them.
SCALE = (1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0)
CHANNELS = ("R", "G", "B")
INVALID = -1.0
SAMPLING = ("bin centres: theta_h = ((j + 0.5)/90)^2 * pi/2, theta_d = (k + 0.5) * pi/180, "
            "phi_d = (i + 0.5) * pi/180 (j, k, i = theta_h, theta_d, phi_d bin indices)")
#: Folds every MERL reader applies (isotropy drops φh; φd < 0 is folded by +π).
MERL_FOLDS = ("isotropy", "reciprocity")
#: The dtypes a sidecar may say the values were baked in.
DTYPES = ("float32", "float64")


def merl_axes() -> list:
    """The three axes of a MERL table: θh (sqrt warp), θd, φd (periodic over [0, π)),
    each sampled at its bin centres."""
    return [Axis.regular("theta_h", 0.0, 0.5 * math.pi, SHAPE[0], warp="sqrt"),
            Axis.regular("theta_d", 0.0, 0.5 * math.pi, SHAPE[1]),
            Axis.regular("phi_d", 0.0, math.pi, SHAPE[2], periodic=True)]


def check_layout(axes, channels) -> None:
    """Raise InputError unless (axes, channels) are MERL's: names, sizes, ranges, warps,
    sampling and bin-centre values of :func:`merl_axes`, channels R, G, B."""
    if tuple(channels) != CHANNELS:
        raise InputError("channels", f"MERL stores R, G, B; got {list(channels)}")
    want = merl_axes()
    if len(axes) != 3:
        raise InputError("axes", f"MERL tables have 3 axes (theta_h, theta_d, phi_d); got "
                         f"{[a.name for a in axes]}")
    for a, w in zip(axes, want):
        same = (a.name == w.name and a.values.size == w.values.size and a.warp == w.warp
                and a.sampling == w.sampling and a.periodic == w.periodic
                and np.allclose(a.range, w.range, rtol=0, atol=1e-12)
                and np.allclose(a.values, w.values, rtol=0, atol=1e-12))
        if not same:
            raise InputError("axes", f"axis {a.name!r} is not MERL's {w.name} "
                             f"({w.values.size} {w.warp} bins over [{w.range[0]:g}, "
                             f"{w.range[1]:.6g}], bin centres); use merl4d for other layouts")


def encode_plane(values, channel: int) -> np.ndarray:
    """Stored float64 values of one channel's BRDF values (1/sr): value / scale, chosen
    among the neighbouring float64 so that stored · scale == value where possible;
    negative (no value) -> −1."""
    f = np.asarray(values, np.float64)
    s = SCALE[channel]
    with np.errstate(over="ignore"):
        x = f / s
        best = x.copy()
        miss = (x * s) != f
        for direction in (np.inf, -np.inf):
            if not miss.any():
                break
            cand = np.nextafter(x, direction)
            hit = miss & ((cand * s) == f)
            best[hit] = cand[hit]
            miss &= ~hit
    best[f < 0.0] = INVALID
    return best


def decode_plane(stored, channel: int) -> np.ndarray:
    """BRDF values (1/sr) of one stored channel plane: stored · scale; negative -> −1.
    Non-finite stored values stay non-finite, without a floating-point warning (a file's
    bytes may hold any pattern, signalling NaNs included)."""
    x = np.asarray(stored, np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        return np.where(x < 0.0, INVALID, x * SCALE[channel])


def plane_offset(channel: int, start: int) -> int:
    """Byte offset of bin ``start`` (flat index) of a channel's plane."""
    return HEADER_BYTES + (channel * N_BINS + start) * 8


def sidecar(path) -> Path:
    return Path(str(path) + ".json")


def file_digest(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def sidecar_doc(meta: dict, dtype, digest: str) -> dict:
    """The sidecar JSON: sampling convention, the dtype the values were baked in (the
    reader returns it), the dataset's metadata and the file's SHA-256."""
    return {"brdfgen_format": "merl", "format_version": 1, "sampling": SAMPLING,
            "scale": list(SCALE), "invalid": "negative = no value (written as -1)",
            "dtype": np.dtype(dtype).name, "meta": meta, "sha256": digest}


def write_sidecar(path, meta: dict, dtype, digest: str) -> None:
    atomic_write_bytes(sidecar(path), json.dumps(sidecar_doc(meta, dtype, digest), indent=1,
                                                 sort_keys=True).encode())


def write(path, ds: Dataset, **_):
    """Write a MERL-layout dataset (:func:`merl_axes`, channels R, G, B) as ``.binary``
    plus its sidecar."""
    check_layout(ds.axes, ds.channels)
    if ds.data.dtype not in (np.float32, np.float64):
        raise InputError("dtype", f"MERL tables hold float32 or float64 values, got "
                         f"{ds.data.dtype}")
    with atomic_path(path, suffix=".binary") as tmp:
        with open(tmp, "wb") as f:
            f.write(HEADER)
            for c in range(3):
                f.write(encode_plane(ds.data[..., c].reshape(-1), c).astype("<f8").tobytes())
        write_sidecar(path, ds.meta, ds.data.dtype, file_digest(tmp))


def _read_sidecar(path):
    """The sidecar document when it belongs to ``path`` (its SHA-256 matches), else None
    with a warning; a sidecar that belongs but is damaged raises DamagedFileError."""
    sc = sidecar(path)
    if not sc.is_file():
        return None
    try:
        doc = read_json_file(sc, FORMAT, f"sidecar {sc.name}", owner=path)
    except InputError:
        # MERL files come from elsewhere too: an unreadable sidecar may not be ours
        warnings.warn(f"{sc.name}: unreadable sidecar ignored", stacklevel=external_stacklevel())
        return None
    if doc.get("sha256") != file_digest(path):
        warnings.warn(f"{sc.name} does not match {Path(path).name} (edited or replaced "
                      "file); its metadata is ignored", stacklevel=external_stacklevel())
        return None
    if doc.get("dtype", "float64") not in DTYPES:
        raise damaged(path, FORMAT, f"sidecar {sc.name}: dtype {doc.get('dtype')!r} is not "
                      f"one of {', '.join(DTYPES)}")
    if not isinstance(doc.get("meta", {}), dict):
        raise damaged(path, FORMAT, f"sidecar {sc.name}: 'meta' is not an object")
    return doc


def foreign_meta() -> dict:
    """Metadata of a MERL file without a (matching) brdfgen sidecar."""
    return {"table": {"parameterization": "rusinkiewicz", "folds": list(MERL_FOLDS),
                      "invalid_value": INVALID, "units": "1/sr", "cosine_weighted": False,
                      "values_at": "unknown (no brdfgen sidecar)"},
            "source": "MERL .binary without a brdfgen sidecar"}


def read(path) -> Dataset:
    """Read a MERL ``.binary`` (and its sidecar, when one belongs to it).  A file that is
    not MERL's exact layout raises :class:`~brdfgen.errors.DamagedFileError`."""
    path = Path(path)
    f, size = open_regular(path, FORMAT)
    with f:
        head = f.read(HEADER_BYTES)
        if head != HEADER:
            dims = struct.unpack("<3i", head) if len(head) == HEADER_BYTES else head
            raise damaged(path, FORMAT, f"header {dims}, expected {SHAPE}")
        if size != FILE_SIZE:
            raise damaged(path, FORMAT, f"MERL files are {FILE_SIZE} bytes, this one is "
                          f"{size} (truncated or not MERL)")
        doc = _read_sidecar(path)
        dtype = np.dtype(doc.get("dtype", "float64")) if doc is not None else np.dtype(np.float64)
        data = np.empty((N_BINS, 3), dtype)
        for c in range(3):
            read_into(f, data[:, c], "<f8", path, FORMAT,
                      lambda block, _start, c=c: decode_plane(block, c))
    meta = doc.get("meta", {}) if doc is not None else foreign_meta()
    return Dataset(data.reshape(SHAPE + (3,)), merl_axes(), CHANNELS, meta)


def sniff(head: bytes) -> bool:
    return head[:HEADER_BYTES] == HEADER
