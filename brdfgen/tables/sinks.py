"""Where a table bake's chunks go: one sink per output format (used by
:class:`brdfgen.tables.bake.TableBake`, nothing else).

A file sink streams chunks into a journalled temporary file (:mod:`brdfgen.tables.journal`)
at the offsets of the format's layout — merl4d and MERL planar, ``.npy`` interleaved per
chunk — and renames it into place when every range is written; OpenEXR, whose binding
writes whole images, assembles the table in memory and writes it atomically at the end.
Every sink has ``open(cells) -> done ranges``, ``write(start, planes)``, ``sync()``,
``commit()`` and ``abandon(keep)``; file sinks also ``record`` ranges another process
wrote into their ``partial`` file and give the ``segments`` of a chunk.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np

from ..io import exr, merl, merl4d, npy
from ..io.atomic import atomic_write_bytes
from ..io.dataset import Dataset
from .journal import PartialFile

__all__ = ["open_sink"]


class _FileSink:
    """A streamed file format: header bytes, total size, the (offset, array) segments of
    a chunk, and what to do before the rename (sidecars)."""

    resumable = True

    def __init__(self, path, key, header, size, segments, before_commit, resume):
        self.partial = PartialFile(path, key, header, size, cells=0, resume=resume)
        self.segments = segments
        self.before_commit = before_commit

    def open(self, cells: int) -> list:
        self.partial.cells = cells
        return self.partial.open().done

    def write(self, start, planes) -> None:
        for offset, arr in self.segments(start, planes):
            self.partial.pwrite(offset, arr)
        self.record(start, start + len(planes[0]))

    def record(self, start: int, end: int) -> None:
        self.partial.record(start, end)

    def sync(self) -> None:
        self.partial.sync()

    def commit(self) -> None:
        self.partial.sync()
        self.before_commit(self.partial)
        self.partial.commit()

    def abandon(self, keep: bool) -> None:
        self.partial.abandon(keep)


class _MemorySink:
    """OpenEXR: the table assembled in memory, then written whole (atomically)."""

    resumable = False
    partial = None

    def __init__(self, path, spec, dtype, meta):
        self.path, self.spec, self.dtype, self.meta = Path(path), spec, dtype, meta
        self.data = None

    def open(self, cells: int) -> list:
        self.data = np.empty((cells, len(self.spec.channels)), self.dtype)
        return []

    def write(self, start, planes) -> None:
        for c, plane in enumerate(planes):
            self.data[start:start + len(plane), c] = plane

    def sync(self) -> None:
        """Nothing is on disk before the commit."""

    def commit(self) -> None:
        ds = Dataset(self.data.reshape(self.spec.shape + (len(self.spec.channels),)),
                     list(self.spec.axes), self.spec.channels, self.meta)
        exr.write(self.path, ds)
        self.data = None

    def abandon(self, keep: bool) -> None:
        self.data = None


def _merl4d_sink(path, key, spec, dtype, meta, resume):
    header = merl4d.encode_header(spec.axes, spec.channels, dtype, meta)
    n = spec.n_cells
    size = merl4d.file_size(len(header), n, len(spec.channels), dtype)
    return _FileSink(path, key, header, size,
                     lambda start, planes: merl4d.plane_segments(len(header), n, start,
                                                                 planes, dtype),
                     lambda partial: None, resume)


def _merl_sink(path, key, spec, dtype, meta, resume):
    def segments(start, planes):
        for c, plane in enumerate(planes):
            yield merl.plane_offset(c, start), merl.encode_plane(plane, c).astype("<f8")

    def sidecar(partial):
        merl.write_sidecar(path, meta, dtype, merl.file_digest(partial.tmp))
    return _FileSink(path, key, merl.HEADER, merl.FILE_SIZE, segments, sidecar, resume)


def _npy_sink(path, key, spec, dtype, meta, resume):
    shape = spec.shape + (len(spec.channels),)
    le = np.dtype(dtype).newbyteorder("<")
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": np.lib.format.dtype_to_descr(le),
                                               "fortran_order": False, "shape": shape})
    header = buf.getvalue()
    c = len(spec.channels)
    size = len(header) + spec.n_cells * c * le.itemsize

    def segments(start, planes):
        yield len(header) + start * c * le.itemsize, np.stack(planes, -1).astype(le, copy=False)

    def sidecar(partial):
        # the same sidecar npy.write makes: layout, metadata, SHA-256 of the array bytes
        h = hashlib.sha256()
        for off in range(len(header), size, 1 << 20):   # small blocks: bounded memory
            h.update(partial.read_range(off, min(1 << 20, size - off)))
        layout = Dataset(np.broadcast_to(np.zeros((), dtype), shape), list(spec.axes),
                         spec.channels, meta).layout_json()
        doc = {"brdfgen_format": "npy", "format_version": 1, "layout": layout, "meta": meta,
               "sha256": h.hexdigest()}
        atomic_write_bytes(npy.sidecar(path), json.dumps(doc, indent=1, sort_keys=True).encode())
    return _FileSink(path, key, header, size, segments, sidecar, resume)


_FILE_SINKS = {"merl4d": _merl4d_sink, "merl": _merl_sink, "npy": _npy_sink}


def open_sink(path, format: str, key: str, spec, dtype, meta: dict, resume: bool):
    """The sink of a ``format`` output at ``path`` (not opened yet): a journalled partial
    file under journal ``key`` (resumed when ``resume``), or OpenEXR's in-memory table."""
    if format == "exr":
        return _MemorySink(path, spec, dtype, meta)
    return _FILE_SINKS[format](path, key, spec, dtype, meta, resume)
