"""Streamed baking of dense BRDF tables: OpenCL computes the table chunk by chunk and each
chunk goes straight to its place in the output file, so memory stays bounded by
``chunk_bytes`` whatever the table size (a 90×180×90×180 RGB float32 table is 3.1 GB).

Pipeline (double buffered): two slots of device + host buffers; while the host writes
chunk k to the file, the device computes chunk k + 1 (kernels/bake_table.cl: directions
from the cell index and per-axis cos/sin tables, then material_brdf).  Planar formats
(merl4d, MERL) take each chunk's channel planes at known offsets; ``.npy`` interleaves
them per chunk; OpenEXR, whose binding writes whole images, assembles the table in memory
and is refused when that would exceed ``memory_limit``.

Crash safety and resume (:mod:`brdfgen.tables.journal`): the output is written to a
temporary file next to the final name, with a journal of the cell ranges written; it is
renamed over the final name only when complete.  An interrupted bake (exception, Ctrl-C,
SIGKILL) leaves no file under the final name; with ``resume`` (default) the partial file
is kept and the same bake — same material, options, spec, format, precision, device and
code — continues from the ranges already written.
"""

from __future__ import annotations

import hashlib
import io
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import InputError
from ..io.dataset import Dataset
from ..material import Material
from ..options import ModelOptions
from .journal import PartialFile, missing_ranges
from .kernel import TableKernel, table_evaluation
from .progress import Progress, format_count
from .spec import TableSpec, model_luts, table_spec, table_symmetries

__all__ = ["bake_table", "check_bake", "BakeResult", "BakePlan", "FORMATS",
           "DEFAULT_CHUNK_BYTES", "IN_MEMORY_LIMIT", "table_file_meta"]

FORMATS = ("merl", "merl4d", "exr", "npy")
#: Default budget of the chunk buffers (device and host, both slots, scratch).
DEFAULT_CHUNK_BYTES = 256 << 20
#: Default limit on what a bake may hold in memory at once (OpenEXR's whole table).
IN_MEMORY_LIMIT = 1 << 30
#: Buffers per cell in flight: 2 slots × (device + host copy).
_BUFFERS_PER_CELL = 4
#: Temporaries per cell of the format's conversion of one chunk (bytes; see _FileLayout).
_MERL_SCRATCH = 64


@dataclass
class BakeResult:
    """What a bake did: output path, format, spec, precision, device; cells in the table,
    computed now and taken from a resumed partial file; chunks and cells per chunk;
    wall time in seconds."""

    path: Path
    format: str
    spec: TableSpec
    precision: str
    device: str
    cells: int
    computed_cells: int
    resumed_cells: int
    chunks: int
    cells_per_chunk: int
    seconds: float

    @property
    def cells_per_second(self) -> float:
        return self.computed_cells / self.seconds if self.seconds > 0 else float("inf")


@dataclass
class BakePlan:
    """Sizes fixed before any work: bytes per cell of the chunk buffers, cells per chunk
    and (OpenEXR) the in-memory estimate."""

    cells_per_chunk: int
    bytes_per_cell: int
    in_memory_bytes: int


def _options(options) -> ModelOptions:
    return ModelOptions.coerce(options)


def _gb(n: int) -> str:
    return f"{n / 1e9:.2f} GB" if n >= 1e8 else f"{n / 1e6:.1f} MB"


def check_bake(material: Material, spec: TableSpec, format: str, options: ModelOptions,
               precision: str, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
               memory_limit: int = IN_MEMORY_LIMIT, luts=None) -> BakePlan:
    """Validate a bake before any work (InputError naming the parameter) and size it."""
    from ..cl.runtime import precision_dtype
    if format not in FORMATS:
        raise InputError("format", f"{format!r} is not one of {', '.join(FORMATS)}")
    if not isinstance(spec, TableSpec):
        raise InputError("spec", f"expected a TableSpec (brdfgen.tables.table_spec), got "
                         f"{type(spec).__name__}")
    have = set(table_symmetries(material, options)) | set(spec.inexact_folds)
    lacking = [f for f in spec.folds if f not in have]
    if lacking:
        raise InputError("spec", f"the spec folds by {', '.join(lacking)}, which "
                         f"{material.name!r} with these options does not have; build the "
                         "spec with table_spec(material, ..., options=options)")
    if format == "merl":
        from ..io import merl
        merl.check_layout(spec.axes, spec.channels)
    dtype = precision_dtype(precision)
    missing = [n for n in options.luts_for(material) if not (luts and n in luts)]
    if missing:
        raise InputError("options.energy", f"energy = {options.energy!r} needs the "
                         f"{' and '.join(missing)} LUT(s): pass luts={{name: packed array}} "
                         "(brdfgen.lut's device packing)")
    if isinstance(chunk_bytes, bool) or not isinstance(chunk_bytes, (int, np.integer)):
        raise InputError("chunk_bytes", f"expected an integer number of bytes, got "
                         f"{chunk_bytes!r}")
    c = len(spec.channels)
    scratch = {"merl": _MERL_SCRATCH, "npy": c * dtype.itemsize}.get(format, 0)
    per_cell = _BUFFERS_PER_CELL * c * dtype.itemsize + scratch
    if chunk_bytes < per_cell:
        raise InputError("chunk_bytes", f"{chunk_bytes} is below one cell's buffers "
                         f"({per_cell} bytes)")
    cells_per_chunk = int(min(chunk_bytes // per_cell, spec.n_cells, 1 << 30))
    in_memory = 0
    if format == "exr":
        # the table itself, the float32 copy the EXR writer makes and its per-channel
        # contiguous slices (brdfgen/io/exr.py; formats-and-luts.md §3.1 pitfall 1)
        in_memory = spec.n_cells * c * (dtype.itemsize + 4 + 4)
        if in_memory + chunk_bytes > memory_limit:
            raise InputError("format", f"exr: a {spec.describe()} table needs about "
                             f"{_gb(in_memory)} in memory (the OpenEXR binding writes whole "
                             f"images), over the {_gb(memory_limit)} limit; use format "
                             "'merl4d' (streamed to disk chunk by chunk) or a smaller "
                             "resolution")
    return BakePlan(cells_per_chunk, per_cell, in_memory)


def table_file_meta(material: Material, options: ModelOptions, spec: TableSpec,
                    precision: str, device: str, lobe_cache_nodes: int = 0,
                    evaluation: str = "auto", calibration=None) -> dict:
    """The metadata every baked table file carries.  evaluation: "rows" (exact lobes at
    the table's θd samples) or "cells" (the lobe cache of lobe_cache_nodes nodes, 0 = the
    exact recursion per cell), brdfgen.tables.kernel.  calibration: the
    brdfgen.calibrated.Calibration of a calibrated table (model "calibrated", its settings
    and content key recorded), None for the analytic model."""
    if evaluation == "auto":
        evaluation = table_evaluation(material, spec, options, lobe_cache_nodes)
    meta = {"material": {"name": material.name, **material.to_dict()},
            "options": options.to_dict(), "brdfgen_version": __version__,
            "precision": precision, "device": device, "table": spec.table_meta(),
            "evaluation": evaluation,
            "lobe_cache_nodes": int(lobe_cache_nodes) if evaluation == "cells" else 0,
            "model": "analytic" if calibration is None else "calibrated"}
    if calibration is not None:
        meta["calibration"] = {**calibration.settings.to_dict(), "key": calibration.key}
    return meta


def _bake_key(material, options, spec, format, precision, device, luts,
              lobe_cache_nodes=0, evaluation="auto", calibration=None) -> str:
    from ..cl.runtime import kernels_digest
    if evaluation == "auto":
        evaluation = table_evaluation(material, spec, options, lobe_cache_nodes)
    h = hashlib.sha256()
    h.update(json.dumps({"material": material.canonical_json(), "options": options.to_dict(),
                         "spec": spec.to_json(), "format": format, "precision": precision,
                         "device": device, "version": __version__,
                         "lobe_cache_nodes": int(lobe_cache_nodes),
                         "evaluation": evaluation,
                         "calibration": None if calibration is None else calibration.key,
                         "kernels": kernels_digest()}, sort_keys=True).encode())
    for name in sorted(luts or {}):
        h.update(name.encode())
        h.update(np.ascontiguousarray(luts[name], np.float64).tobytes())
    return h.hexdigest()


# -- sinks: where chunks go ---------------------------------------------------------------

class _FileSink:
    """A streamed file format: header bytes, total size, the (offset, array) segments of
    a chunk, and what to do before the rename (sidecars)."""

    def __init__(self, path, key, header, size, segments, before_commit, resume):
        self.partial = PartialFile(path, key, header, size, cells=0, resume=resume)
        self.segments = segments
        self.before_commit = before_commit
        self.resumable = True

    def open(self, cells: int) -> list:
        self.partial.cells = cells
        return self.partial.open().done

    def write(self, start, planes) -> None:
        for offset, arr in self.segments(start, planes):
            self.partial.pwrite(offset, arr)
        self.partial.record(start, start + len(planes[0]))

    def commit(self) -> None:
        self.partial.sync()
        self.before_commit(self.partial)
        self.partial.commit()

    def abandon(self, keep: bool) -> None:
        self.partial.abandon(keep)


class _MemorySink:
    """OpenEXR: the table assembled in memory, then written whole (atomically)."""

    resumable = False

    def __init__(self, path, spec, dtype, meta):
        self.path, self.spec, self.dtype, self.meta = Path(path), spec, dtype, meta
        self.data = None

    def open(self, cells: int) -> list:
        self.data = np.empty((cells, len(self.spec.channels)), self.dtype)
        return []

    def write(self, start, planes) -> None:
        for c, plane in enumerate(planes):
            self.data[start:start + len(plane), c] = plane

    def commit(self) -> None:
        from ..io import exr
        ds = Dataset(self.data.reshape(self.spec.shape + (len(self.spec.channels),)),
                     list(self.spec.axes), self.spec.channels, self.meta)
        exr.write(self.path, ds)
        self.data = None

    def abandon(self, keep: bool) -> None:
        self.data = None


def _merl4d_sink(path, key, spec, dtype, meta, resume):
    from ..io import merl4d
    header = merl4d.encode_header(spec.axes, spec.channels, dtype, meta)
    n = spec.n_cells
    size = merl4d.file_size(len(header), n, len(spec.channels), dtype)
    return _FileSink(path, key, header, size,
                     lambda start, planes: merl4d.plane_segments(len(header), n, start,
                                                                 planes, dtype),
                     lambda partial: None, resume)


def _merl_sink(path, key, spec, dtype, meta, resume):
    from ..io import merl

    def segments(start, planes):
        for c, plane in enumerate(planes):
            yield merl.plane_offset(c, start), merl.encode_plane(plane, c).astype("<f8")

    def sidecar(partial):
        merl.write_sidecar(path, meta, dtype, merl.file_digest(partial.tmp))
    return _FileSink(path, key, merl.HEADER, merl.FILE_SIZE, segments, sidecar, resume)


def _npy_sink(path, key, spec, dtype, meta, resume):
    from ..io import npy
    from ..io.atomic import atomic_write_bytes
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


_SINKS = {"merl4d": _merl4d_sink, "merl": _merl_sink, "npy": _npy_sink}


def _write_chunk(sink, start: int, planes) -> None:
    """Hand one computed chunk (channel planes of cells [start, start + n)) to the sink."""
    sink.write(start, planes)


# -- the device loop ----------------------------------------------------------------------

class _Slot:
    """Device output buffers and host arrays of one in-flight chunk."""

    def __init__(self, context, n: int, capacity: int, dtype, channels: int):
        import pyopencl as cl
        self.dev = [cl.Buffer(context, cl.mem_flags.WRITE_ONLY, capacity * dtype.itemsize)
                    for _ in range(channels)]
        self.host = [np.empty(n, dtype) for _ in range(channels)]


def _chunks(pending_ranges, cells_per_chunk: int) -> list:
    out = []
    for s, e in pending_ranges:
        for start in range(s, e, cells_per_chunk):
            out.append((start, min(cells_per_chunk, e - start)))
    return out


def enqueue_chunk(table_kernel, start: int, n: int, dev, host, dtype) -> list:
    """Launch cells [start, start + n) of a table into the device buffers ``dev`` and
    queue their copies into ``host`` (arrays of at least n); returns the copy events."""
    import pyopencl as cl
    at = table_kernel.enqueue(start, n, dev)
    return [cl.enqueue_copy(table_kernel.queue, h[:n], d, src_offset=at * dtype.itemsize,
                            is_blocking=False) for h, d in zip(host, dev)]


def _run(rt, table_kernel, chunks, sink, dtype, channels, on_chunk) -> None:
    """Compute and write ``chunks`` with two slots: chunk k + 1 runs on the device while
    chunk k is written."""
    import pyopencl as cl
    if not chunks:
        return
    q = rt.queue
    m = max(n for _, n in chunks)
    slots = [_Slot(rt.context, m, table_kernel.capacity(m), dtype, channels)
             for _ in range(min(2, len(chunks)))]

    def submit(k):
        start, n = chunks[k]
        s = slots[k % len(slots)]
        events = enqueue_chunk(table_kernel, start, n, s.dev, s.host, dtype)
        q.flush()
        return events

    try:
        pending = submit(0)
        for k in range(len(chunks)):
            following = submit(k + 1) if k + 1 < len(chunks) else None
            cl.wait_for_events(pending)
            start, n = chunks[k]
            s = slots[k % len(slots)]
            _write_chunk(sink, start, [h[:n] for h in s.host])
            on_chunk(n)
            pending = following
    finally:
        q.finish()


def bake_table(material, spec, path, format, options=None, precision: str = "float32",
               device=None, chunk_bytes: int = DEFAULT_CHUNK_BYTES, progress: bool = True,
               *, resume: bool = True, luts=None, memory_limit: int = IN_MEMORY_LIMIT,
               allow_inexact_fold: bool = False,
               lobe_cache_nodes: int | None = None, evaluation: str = "auto",
               model: str = "analytic", calibration=None) -> BakeResult:
    """Bake ``material``'s dense table into ``path``.

    spec: a :class:`TableSpec` (:func:`brdfgen.tables.table_spec`; None: the default spec
    for the format).  format: "merl4d", "merl" (isotropic, MERL's fixed layout), "exr" or
    "npy".  options: :class:`~brdfgen.options.ModelOptions` or a dict.  precision:
    "float32" | "float64", the kernel's and the file's (MERL always stores float64).
    chunk_bytes: budget for the chunk buffers (device + host, both slots); peak memory is
    about this plus the process's fixed footprint (OpenEXR: plus the whole table).
    progress: progress bar with ETA on stderr once a bake runs longer than 2 s.
    resume: keep an interrupted bake's partial file and continue it next time.
    luts: packed LUTs the options need (brdfgen.model.material_kernel_args); default: the
    layered model's own (brdfgen.layered.model_luts).
    lobe_cache_nodes: lobes tabulated on this many μ0 nodes and interpolated (layered.h
    "Lobe cache"; default brdfgen.model.TABLE_LOBE_CACHE_NODES; 0 = the exact recursion per
    cell); recorded in the file's metadata.
    evaluation: "auto" (brdfgen.tables.kernel.table_evaluation), or "rows" / "cells" to
    force one (benchmarks); recorded in the file's metadata.
    model: "analytic" or "calibrated" (docs/calibrated.md: the analytic table plus the
    calibration's residual, added on the device chunk by chunk); calibration: for the
    calibrated model, a brdfgen.calibrated.Calibration or its settings (computed or read
    from the cache first, with its own progress bar).
    Values are f in 1/sr without the cosine; cells with a direction at or below the
    horizon hold −1 (no value).
    """
    from ..cl.runtime import get_runtime
    from ..model import TABLE_LOBE_CACHE_NODES

    if lobe_cache_nodes is None:
        lobe_cache_nodes = TABLE_LOBE_CACHE_NODES

    t0 = time.perf_counter()
    material = Material.coerce(material)
    options = _options(options)
    if format not in FORMATS:
        raise InputError("format", f"{format!r} is not one of {', '.join(FORMATS)}")
    luts = model_luts(options, luts, material)
    from ..calibrated import check_model
    check_model(model)
    cal = None
    if model == "calibrated":
        from ..calibrated import resolve_calibration
        cal = resolve_calibration(material, calibration, options, device, progress)
    elif calibration is not None:
        raise InputError("calibration", "only the calibrated model takes a calibration "
                         "(model='calibrated')")
    if spec is None:
        spec = table_spec(material, options=options, format=format, device=device,
                          luts=luts, allow_inexact_fold=allow_inexact_fold, calibration=cal)
    path = Path(path)
    plan = check_bake(material, spec, format, options, precision, chunk_bytes, memory_limit,
                      luts)
    rt = get_runtime(device)
    dtype = rt.check_precision(precision)
    table_kernel = TableKernel(rt, material, spec, options, precision, luts, lobe_cache_nodes,
                               evaluation, calibration=cal)
    evaluation = table_kernel.evaluation
    meta = table_file_meta(material, options, spec, precision, rt.name, lobe_cache_nodes,
                           evaluation, cal)
    if format == "exr":
        sink = _MemorySink(path, spec, dtype, meta)
    else:
        key = _bake_key(material, options, spec, format, precision, rt.name, luts,
                        lobe_cache_nodes, evaluation, cal)
        sink = _SINKS[format](path, key, spec, dtype, meta, resume)

    n_cells = spec.n_cells
    done_ranges = sink.open(n_cells)
    resumed = sum(e - s for s, e in done_ranges)
    per_chunk = table_kernel.chunk_cells(plan.cells_per_chunk)
    chunks = _chunks(missing_ranges(done_ranges, n_cells), per_chunk)
    bar = Progress(n_cells, f"baking {path.name}", enabled=progress)
    state = {"done": resumed}
    bar.update(resumed)

    def on_chunk(n):
        state["done"] += n
        bar.update(state["done"])

    try:
        _run(rt, table_kernel, chunks, sink, dtype, len(spec.channels), on_chunk)
        sink.commit()
    except BaseException:
        keep = resume and sink.resumable
        sink.abandon(keep)
        bar.close()
        if keep and progress:
            print(f"brdfgen: bake of {path.name} interrupted after "
                  f"{format_count(state['done'])} of {format_count(n_cells)} cells; the "
                  f"partial file is kept and the same bake resumes it", file=sys.stderr)
        raise
    bar.close()
    return BakeResult(path, format, spec, precision, rt.name, n_cells, n_cells - resumed,
                      resumed, len(chunks), per_chunk, time.perf_counter() - t0)
