"""``.npy`` files: the array as numpy writes it, plus a JSON sidecar ``<file>.npy.json``
holding axes, channels and metadata, and the SHA-256 of the array bytes (so a sidecar that
does not belong to the data is detected instead of silently trusted)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path, atomic_write_bytes
from .dataset import Axis, Dataset

FORMAT = "npy"
EXTENSIONS = (".npy",)


def sidecar(path) -> Path:
    return Path(str(path) + ".json")


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def write(path, ds: Dataset, **_):
    data = np.ascontiguousarray(ds.data)
    doc = {"brdfgen_format": "npy", "format_version": 1, "layout": ds.layout_json(),
           "meta": ds.meta, "sha256": _digest(data)}
    atomic_write_bytes(sidecar(path), json.dumps(doc, indent=1, sort_keys=True).encode())
    with atomic_path(path, suffix=".npy") as tmp:
        np.save(tmp, data, allow_pickle=False)


def read(path) -> Dataset:
    data = np.load(path, allow_pickle=False)
    sc = sidecar(path)
    if not sc.is_file():
        raise InputError(str(path), f"missing metadata sidecar {sc.name}")
    doc = json.loads(sc.read_text())
    if doc.get("sha256") != _digest(data):
        raise InputError(str(path), f"sidecar {sc.name} does not match the data (interrupted "
                         "write or edited file)")
    lay = doc["layout"]
    return Dataset(data, [Axis.from_json(a) for a in lay["axes"]], lay["channels"], doc["meta"])
