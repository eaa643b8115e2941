"""Where a table bake's chunks go: one sink per output format (used by
:class:`brdfgen.tables.bake.TableBake`, nothing else).

A file sink streams chunks into a journalled temporary file (:mod:`brdfgen.tables.journal`)
at the offsets of the format's layout — merl4d and MERL planar, ``.npy`` interleaved per
chunk — and renames it into place when every range is written; OpenEXR, whose binding
writes whole images, assembles the table in memory and writes it atomically at the end.
Every sink has ``open(cells) -> done ranges``, ``write(start, planes)``, ``sync()``,
``prepare(raw_digests)`` (everything but the rename: the file complete and synced under
its temporary name, sidecars written), ``publish()`` (the rename), ``commit()`` (both)
and ``abandon(keep)``; file sinks also ``record`` ranges another process wrote into their
``partial`` file and give the ``segments`` of a chunk.

What the manifest records of the file is fingerprinted while it is written
(:class:`brdfgen.manifest.FingerprintStream`): a file sink's ``stream()`` is the
fingerprint of the dataset its reader will return, ``values(planes)`` turns a computed
chunk into that dataset's values and ``read_values(start, n)`` reads cells back from the
partial file (ranges resumed or written by another process).  OpenEXR's ``prepare``
returns the fingerprint of the file it wrote, read back before the rename (the table is
in memory anyway).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
from pathlib import Path

import numpy as np

from ..io import exr, merl, merl4d, npy
from ..io.atomic import atomic_write_bytes, publish, temp_name
from ..io.dataset import Axis, Dataset
from ..manifest import FingerprintStream
from ..manifest import fingerprint as dataset_fingerprint
from .journal import PartialFile

__all__ = ["open_sink", "rename_into_place"]


def rename_into_place(tmp, path) -> None:
    """Rename the finished temporary file ``tmp`` over ``path`` and fsync the folder --
    only a regular file, and checked again after the rename
    (:func:`brdfgen.io.atomic.publish`): the final name never becomes a link."""
    st = os.lstat(tmp)
    publish(tmp, path, (st.st_dev, st.st_ino))


class _FileSink:
    """A streamed file format: header bytes, total size, the (offset, array) segments of
    a chunk, what to do before the rename (sidecars), and what its reader returns: the
    dataset ``layout`` (shape, dtype, channels, axes), ``decode`` (computed planes → the
    dataset's values), ``read`` (cells read back from the partial file → the same)."""

    resumable = True

    def __init__(self, path, key, header, size, segments, before_commit, resume, layout,
                 decode, read, raw_hashes=0):
        self.partial = PartialFile(path, key, header, size, cells=0, resume=resume)
        self.segments = segments
        self.before_commit = before_commit
        self.layout, self.decode, self._read, self.raw_hashes = layout, decode, read, \
            raw_hashes

    @property
    def staged(self) -> Path:
        """The file :meth:`publish` renames over the final name."""
        return self.partial.tmp

    def open(self, cells: int) -> list:
        self.partial.cells = cells
        return self.partial.open().done

    def stream(self) -> FingerprintStream:
        shape, dtype, channels, axes = self.layout
        # the summary's rare slow-path block is read back from the partial file (every
        # cell fed to the stream is written there first: TableBake.write)
        return FingerprintStream(shape, dtype, channels, axes, raw_hashes=self.raw_hashes,
                                 reread=self.read_values)

    def values(self, planes) -> list:
        return self.decode(planes)

    def read_values(self, start: int, n: int) -> list:
        return self._read(self.partial, start, n)

    def write(self, start, planes) -> None:
        for offset, arr in self.segments(start, planes):
            self.partial.pwrite(offset, arr)
        self.record(start, start + len(planes[0]))

    def record(self, start: int, end: int) -> None:
        self.partial.record(start, end)

    def sync(self) -> None:
        self.partial.sync()

    def prepare(self, raw_digests=(), fingerprint: bool = False) -> None:
        """Sidecars (``raw_digests``: the npy data's hash, from the stream), then seal;
        the fingerprint, if any, came from the stream (None here)."""
        self.partial.sync()
        self.before_commit(self.partial, list(raw_digests))
        self.partial.seal()

    def publish(self) -> None:
        self.partial.publish()

    def commit(self) -> None:
        self.prepare()
        self.publish()

    def abandon(self, keep: bool) -> None:
        self.partial.abandon(keep)


class _MemorySink:
    """OpenEXR: the table assembled in memory, then written whole to a temporary file,
    fingerprinted from it and renamed into place."""

    resumable = False
    partial = None

    def __init__(self, path, key, spec, dtype, meta):
        self.path, self.spec, self.dtype, self.meta = Path(path), spec, dtype, meta
        self.staged = temp_name(self.path, f".{key[:16]}.part")
        self.data = None

    def open(self, cells: int) -> list:
        self.data = np.empty((cells, len(self.spec.channels)), self.dtype)
        return []

    def stream(self):
        """None: the fingerprint comes from the written file (:meth:`prepare`)."""
        return None

    def write(self, start, planes) -> None:
        for c, plane in enumerate(planes):
            self.data[start:start + len(plane), c] = plane

    def sync(self) -> None:
        """Nothing is on disk before the commit."""

    def prepare(self, raw_digests=(), fingerprint: bool = True) -> tuple | None:
        """Write the table to the temporary file; returns (data hash, summary, dataset
        shape, channels, dtype) of that file as brdfgen.io reads it (None without
        ``fingerprint``)."""
        ds = Dataset(self.data.reshape(self.spec.shape + (len(self.spec.channels),)),
                     list(self.spec.axes), self.spec.channels, self.meta)
        exr.write(self.staged, ds)
        self.data = ds = None
        if not fingerprint:
            return None
        back = exr.read(self.staged)
        digest, stats = dataset_fingerprint(back)
        return digest, stats, list(back.data.shape), list(back.channels), back.data.dtype.name

    def publish(self) -> None:
        rename_into_place(self.staged, self.path)

    def commit(self) -> None:
        self.prepare()
        self.publish()

    def abandon(self, keep: bool) -> None:
        self.data = None
        with contextlib.suppress(FileNotFoundError):
            self.staged.unlink()


def _planar_reader(channels: int, offset_of, dtype, decode=None):
    """read(partial, start, n): each of the ``channels`` planes' cells [start, start + n)
    read at ``offset_of(channel, start)`` (little-endian ``dtype``), then ``decode``d."""
    le = np.dtype(dtype).newbyteorder("<")

    def read(partial, start, n):
        planes = [np.frombuffer(partial.read_range(offset_of(c, start), n * le.itemsize), le)
                  for c in range(channels)]
        return decode(planes) if decode is not None else planes
    return read


def _merl4d_sink(path, key, spec, dtype, meta, resume):
    header = merl4d.encode_header(spec.axes, spec.channels, dtype, meta)
    n = spec.n_cells
    c = len(spec.channels)
    size = merl4d.file_size(len(header), n, c, dtype)
    # the reader's axes are those the header gives back (its regular samples)
    hdr = merl4d.decode_header(header)
    layout = (tuple(a.values.size for a in hdr["axes"]) + (c,), hdr["dtype"],
              hdr["channels"], hdr["axes"])
    item = np.dtype(dtype).itemsize
    return _FileSink(path, key, header, size,
                     lambda start, planes: merl4d.plane_segments(len(header), n, start,
                                                                 planes, dtype),
                     lambda partial, raw: None, resume, layout, lambda planes: planes,
                     _planar_reader(c, lambda ch, start: len(header) + (ch * n + start) * item,
                                    dtype))


def _merl_sink(path, key, spec, dtype, meta, resume):
    def segments(start, planes):
        for c, plane in enumerate(planes):
            yield merl.plane_offset(c, start), merl.encode_plane(plane, c).astype("<f8")

    def sidecar(partial, raw):
        merl.write_sidecar(path, meta, dtype, partial.sha256())

    def decode(stored):
        # what merl.read returns: stored · scale, then the baked dtype (the sidecar's)
        return [merl.decode_plane(x, c) for c, x in enumerate(stored)]

    layout = (merl.SHAPE + (len(merl.CHANNELS),), np.dtype(dtype), merl.CHANNELS,
              merl.merl_axes())
    return _FileSink(path, key, merl.HEADER, merl.FILE_SIZE, segments, sidecar, resume,
                     layout, lambda planes: decode([merl.encode_plane(p, c)
                                                    for c, p in enumerate(planes)]),
                     _planar_reader(len(merl.CHANNELS), merl.plane_offset, np.float64,
                                    decode))


def _npy_sink(path, key, spec, dtype, meta, resume):
    shape = spec.shape + (len(spec.channels),)
    le = np.dtype(dtype).newbyteorder("<")
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": np.lib.format.dtype_to_descr(le),
                                               "fortran_order": False, "shape": shape})
    header = buf.getvalue()
    c = len(spec.channels)
    size = len(header) + spec.n_cells * c * le.itemsize
    layout_doc = Dataset(np.broadcast_to(np.zeros((), dtype), shape), list(spec.axes),
                         spec.channels, meta).layout_json()
    # the reader's axes come back from the sidecar's JSON
    axes = [Axis.from_json(a) for a in json.loads(json.dumps(layout_doc))["axes"]]

    def segments(start, planes):
        yield len(header) + start * c * le.itemsize, np.stack(planes, -1).astype(le, copy=False)

    def sidecar(partial, raw):
        # the same sidecar npy.write makes: layout, metadata, SHA-256 of the array bytes
        # (hashed while the chunks were written: raw[0]; else read back in small blocks)
        if raw:
            digest = raw[0]
        else:
            h = hashlib.sha256()
            for off in range(len(header), size, 1 << 20):
                h.update(partial.read_range(off, min(1 << 20, size - off)))
            digest = h.hexdigest()
        doc = {"brdfgen_format": "npy", "format_version": 1, "layout": layout_doc,
               "meta": meta, "sha256": digest}
        atomic_write_bytes(npy.sidecar(path), json.dumps(doc, indent=1, sort_keys=True).encode())

    def read(partial, start, n):
        raw = partial.read_range(len(header) + start * c * le.itemsize, n * c * le.itemsize)
        cells = np.frombuffer(raw, le).reshape(n, c)
        return [cells[:, k] for k in range(c)]

    return _FileSink(path, key, header, size, segments, sidecar, resume,
                     (shape, le, tuple(spec.channels), axes), lambda planes: planes, read,
                     raw_hashes=1)


_FILE_SINKS = {"merl4d": _merl4d_sink, "merl": _merl_sink, "npy": _npy_sink}


def open_sink(path, format: str, key: str, spec, dtype, meta: dict, resume: bool):
    """The sink of a ``format`` output at ``path`` (not opened yet): a journalled partial
    file under journal ``key`` (resumed when ``resume``), or OpenEXR's in-memory table."""
    if format == "exr":
        return _MemorySink(path, key, spec, dtype, meta)
    return _FILE_SINKS[format](path, key, spec, dtype, meta, resume)
