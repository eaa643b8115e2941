"""Streamed baking of dense BRDF tables: OpenCL computes the table chunk by chunk and each
chunk goes straight to its place in the output file, so memory stays bounded by
``chunk_bytes`` whatever the table size (a 90×180×90×180 RGB float32 table is 3.1 GB).

Two layers:

- :func:`check_request` / :func:`check_bake` validate a bake before any work (InputError
  naming the parameter) and size it (:class:`BakePlan`) — the boundary, run once.
- :class:`TableBake` is one table on its way into its file, from checked inputs: it opens
  the output (:mod:`brdfgen.tables.sinks`), cuts the missing cells into chunks, writes
  them, commits (or abandons) the file and fingerprints it.  :meth:`TableBake.compute`
  runs those steps on one device; :func:`bake_table` is check + compute, and the Dask
  back-end (:mod:`brdfgen.scene.distributed`) drives the same steps with chunks computed
  by its workers.

Pipeline of :meth:`TableBake.compute` (double buffered): two slots of device + host
buffers; while the host writes chunk k to the file, the device computes chunk k + 1
(kernels/bake_table.cl: directions from the cell index and per-axis cos/sin tables, then
material_brdf).  Planar formats (merl4d, MERL) take each chunk's channel planes at known
offsets; ``.npy`` interleaves them per chunk; OpenEXR, whose binding writes whole images,
assembles the table in memory and is refused when that would exceed ``memory_limit``.

Crash safety and resume (:mod:`brdfgen.tables.journal`): the output is written to a
temporary file next to the final name, with a journal of the cell ranges written; it is
renamed over the final name only when complete.  Its fingerprint (the data hash and
summary a manifest records, :class:`brdfgen.manifest.FingerprintStream`) is computed
while the chunks are written, in cell order, so it is known before the rename: chunks
written out of order, by another process (:meth:`TableBake.record`) or by an interrupted
bake being resumed are read back from the partial file when their turn comes.  An interrupted bake (exception, Ctrl-C,
SIGKILL) leaves no file under the final name; with ``resume`` (default) the partial file
is kept and the same bake — same material, options, spec, format, precision, device and
code — continues from the ranges already written.

Why one module of ~580 lines: TableBake owns a table file's whole life (open, chunk,
write, fingerprint, commit, abandon, resume); its steps share the file's state, and splitting
them would spread the crash-safety argument over several files.
"""

from __future__ import annotations

import errno
import hashlib
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._version import __version__
from ..cl.runtime import get_runtime, kernels_digest, precision_dtype
from ..errors import BrdfgenError, InputError
from ..estimate import BakeEstimate
from ..io import merl
from ..lut.model import model_luts
from ..material import Material
from ..model import TABLE_LOBE_CACHE_NODES
from ..options import ModelOptions
from .journal import merge_ranges, missing_ranges
from .kernel import TableKernel, row_chunk_cells, table_evaluation
from .progress import Progress, format_count
from .sinks import open_sink
from .spec import TableSpec, table_spec, table_symmetries

__all__ = ["bake_table", "check_bake", "check_request", "TableBake", "BakeResult",
           "BakePlan", "enqueue_chunk", "FORMATS", "DEFAULT_CHUNK_BYTES", "IN_MEMORY_LIMIT",
           "table_file_meta", "estimate_table_bake", "disk_full", "DISK_FULL"]

FORMATS = ("merl", "merl4d", "exr", "npy")
#: Default budget of the chunk buffers (device and host, both slots, scratch).  32 MiB
#: rather than 256: the same wall time on the standard table, about 2 CPU-s less and half
#: the peak RSS (``brdfgen bench bake``, docs/performance.md "Scene bakes") -- chunks whose
#: planes stay in cache between the device's copy and the write, and fewer fresh pages.
DEFAULT_CHUNK_BYTES = 32 << 20
#: Default limit on what a bake may hold in memory at once (OpenEXR's whole table).
IN_MEMORY_LIMIT = 1 << 30
#: Host plane sets of a bake on one device: the chunk being copied from the device, the
#: one being written and the one the fingerprint may still read in place -- lent, not
#: copied (brdfgen.manifest.STREAM_BACKLOG + 1 chunks queued there at most).
HOST_SETS = 3
#: Buffers per cell in flight: 2 device slots and the HOST_SETS host sets.
_BUFFERS_PER_CELL = 2 + HOST_SETS
#: Temporaries per cell of MERL's conversion of one chunk (bytes; brdfgen.tables.sinks).
_MERL_SCRATCH = 64
#: Cells read back at a time to fingerprint ranges that did not pass through write().
READBACK_CELLS = 1 << 20
#: errno values that mean the disk is full: the partial file is removed, not kept.
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)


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


# -- the boundary: validation and sizes ----------------------------------------------------

def check_request(material: Material, spec: TableSpec, format: str, options: ModelOptions,
                  precision: str, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                  memory_limit: int = IN_MEMORY_LIMIT) -> BakePlan:
    """Validate what a bake is asked for — format, spec and its folds, MERL's layout,
    precision, chunk budget, OpenEXR's in-memory size — before any work (InputError
    naming the parameter) and size it.  The LUTs the options need are not asked for
    (:func:`check_bake` checks them when they are at hand)."""
    if format not in FORMATS:
        raise InputError("format", f"{format!r} is not one of {', '.join(FORMATS)}")
    if not isinstance(spec, TableSpec):
        raise InputError("spec", f"expected a TableSpec (brdfgen.tables.table_spec), got "
                         f"{type(spec).__name__}")
    spec.check_limits()
    have = set(table_symmetries(material, options)) | set(spec.inexact_folds)
    lacking = [f for f in spec.folds if f not in have]
    if lacking:
        raise InputError("spec", f"the spec folds by {', '.join(lacking)}, which "
                         f"{material.name!r} with these options does not have; build the "
                         "spec with table_spec(material, ..., options=options)")
    if format == "merl":
        merl.check_layout(spec.axes, spec.channels)
    dtype = precision_dtype(precision)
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
        # contiguous slices (brdfgen/io/exr.py)
        in_memory = spec.n_cells * c * (dtype.itemsize + 4 + 4)
        if in_memory + chunk_bytes > memory_limit:
            raise InputError("format", f"exr: a {spec.describe()} table needs about "
                             f"{_gb(in_memory)} in memory (the OpenEXR binding writes whole "
                             f"images), over the {_gb(memory_limit)} limit; use format "
                             "'merl4d' (streamed to disk chunk by chunk) or a smaller "
                             "resolution")
    return BakePlan(cells_per_chunk, per_cell, in_memory)


def estimate_table_bake(material: Material, spec: TableSpec, options=None,
                        precision: str = "float32", lobe_cache_nodes: int | None = None
                        ) -> BakeEstimate:
    """:meth:`TableSpec.estimate` (exact cells and bytes, estimated seconds) with the
    evaluation path :func:`bake_table` takes for this material and these options
    (brdfgen.tables.kernel.table_evaluation; the lobe cache of TABLE_LOBE_CACHE_NODES
    unless told, 0 = the exact recursion in every cell)."""
    options = ModelOptions.coerce(options)
    nodes = TABLE_LOBE_CACHE_NODES if lobe_cache_nodes is None else lobe_cache_nodes
    evaluation = table_evaluation(material, spec, options, nodes)
    if options.lobes == "refracted" and options.runs_recursion(material):
        # every cell from the refracted lobes' tables, a row at a time where "rows"
        evaluation = "refracted" if evaluation == "cells" else "refracted_rows"
    elif evaluation == "cells" and not nodes and options.runs_recursion(material):
        evaluation = "recursion"
    return spec.estimate(precision, evaluation, len(material.interfaces))


def check_bake(material: Material, spec: TableSpec, format: str, options: ModelOptions,
               precision: str, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
               memory_limit: int = IN_MEMORY_LIMIT, luts=None) -> BakePlan:
    """Validate a bake before any work (InputError naming the parameter) and size it:
    :func:`check_request`, and every LUT the options need present in ``luts``."""
    plan = check_request(material, spec, format, options, precision, chunk_bytes,
                         memory_limit)
    missing = [n for n in options.luts_for(material) if not (luts and n in luts)]
    if missing:
        raise InputError("options.energy", f"energy = {options.energy!r} needs the "
                         f"{' and '.join(missing)} LUT(s): pass luts={{name: packed array}} "
                         "(brdfgen.lut's device packing)")
    return plan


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
              lobe_cache_nodes, evaluation, calibration=None) -> str:
    """The journal key: everything that determines the bytes of a partial file."""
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


# -- one table on its way into its file ---------------------------------------------------

class TableBake:
    """One table bake from checked inputs to a committed, fingerprinted file.

    material, spec, format, options, precision: a request :func:`check_request` passed,
    ``plan`` the sizes it returned.  device: the device name recorded in the file and in
    the journal key.  luts: the packed LUTs the kernel gets (part of the journal key;
    None: the layered model's own).  resume: continue a partial file of the same bake.
    lobe_cache_nodes, evaluation: as :func:`bake_table`'s ("auto" resolved here).
    calibration: the brdfgen.calibrated.Calibration of a calibrated table (its residual is
    added to every chunk on the device), None for the analytic model.
    fingerprint: compute :meth:`fingerprint` while writing (what a manifest needs;
    :func:`bake_table` does without).

    The steps, in order: :meth:`open`, :meth:`chunks`, :meth:`write` per chunk (or
    :meth:`record` for a chunk another process wrote into the :meth:`shared` partial
    file), :meth:`finish` (the file complete under its temporary name, its
    :meth:`fingerprint` known), :meth:`publish` (the rename; :meth:`commit` is both);
    :meth:`abandon` after a failure.  :meth:`compute` runs them all on one device.
    """

    def __init__(self, material: Material, spec: TableSpec, path, format: str,
                 options: ModelOptions, precision: str, device: str, plan: BakePlan, *,
                 luts=None, resume: bool = True, lobe_cache_nodes: int = TABLE_LOBE_CACHE_NODES,
                 evaluation: str = "auto", calibration=None, fingerprint: bool = True):
        self.material, self.spec, self.path, self.format = material, spec, Path(path), format
        self.fingerprinted = fingerprint
        self.options, self.precision, self.device, self.plan = options, precision, device, plan
        self.luts, self.resume, self.lobe_cache_nodes = luts, resume, lobe_cache_nodes
        self.calibration = calibration
        self.evaluation = table_evaluation(material, spec, options, lobe_cache_nodes) \
            if evaluation == "auto" else evaluation
        self.dtype = np.dtype(precision)
        self.meta = table_file_meta(material, options, spec, precision, device,
                                    lobe_cache_nodes, self.evaluation, calibration)
        #: the journal key: a partial file resumes only for the same bake
        self.key = _bake_key(material, options, spec, format, precision, device, luts,
                             lobe_cache_nodes, self.evaluation, calibration)
        self.sink = open_sink(self.path, format, self.key, spec, self.dtype, self.meta,
                              resume)
        self.cells = spec.n_cells
        #: cells taken from a resumed partial file, and cells written so far
        self.resumed = self.done = 0
        self.prepared = self.committed = False
        self._missing = [(0, self.cells)]
        self._stream = None
        self._fp = None
        #: cells [0, _fp_at) are fingerprinted; _fp_later: ranges on disk beyond that
        self._fp_at = 0
        self._fp_later: list = []

    @property
    def resumable(self) -> bool:
        """Whether an interrupted bake of this format can be resumed (not OpenEXR's)."""
        return self.sink.resumable

    def open(self) -> list:
        """Create the partial output (or, resuming, reopen it); returns the cell ranges
        already written (their fingerprint is rebuilt by reading them back)."""
        done = self.sink.open(self.cells)
        self.resumed = self.done = sum(e - s for s, e in done)
        self._missing = missing_ranges(done, self.cells)
        self._stream = self.sink.stream() if self.fingerprinted else None
        self._fp_at, self._fp_later = 0, []
        self._on_disk(done)
        return done

    def chunks(self, cells_per_chunk: int | None = None) -> list:
        """(start, n) of the chunks of the cells still missing after :meth:`open`: at most
        ``cells_per_chunk`` (default: the plan's) cells each, whole rows for the row
        evaluation (:func:`brdfgen.tables.kernel.row_chunk_cells`)."""
        n = self.plan.cells_per_chunk if cells_per_chunk is None else cells_per_chunk
        n = row_chunk_cells(n, self.evaluation, self.spec.logical_sizes()[3])
        self.cells_per_chunk = n
        return [(start, min(n, e - start)) for s, e in self._missing
                for start in range(s, e, n)]

    def write(self, start: int, planes, lend: bool = False):
        """Write one computed chunk — the channel planes of cells [start, start + n) —
        at its place in the output and journal it; fingerprint it now when it is the
        next in cell order (else when its turn comes, read back).  lend: the planes may
        be read in place by the fingerprint (no copy); the caller must not change them
        before the returned :class:`brdfgen.manifest.Lease` is over (None: nothing is
        lent)."""
        self.sink.write(start, planes)
        n = len(planes[0])
        self.done += n
        if self._stream is None:
            return None
        lease = None
        if start == self._fp_at:
            lease = self._stream.add(self.sink.values(planes), lend=lend)
            self._fp_at += n
            self._on_disk(())
        else:
            self._on_disk([(start, start + n)])
        return lease

    def _on_disk(self, ranges) -> None:
        """Note ``ranges`` as written to the partial file and fingerprint, read back, the
        ones that now continue the fingerprinted prefix."""
        if self._stream is None:
            return
        self._fp_later = merge_ranges(list(self._fp_later) + list(ranges))
        while self._fp_later and self._fp_later[0][0] <= self._fp_at:
            _, end = self._fp_later.pop(0)
            for at in range(self._fp_at, end, READBACK_CELLS):
                k = min(READBACK_CELLS, end - at)
                self._stream.add(self.sink.read_values(at, k))
            self._fp_at = max(self._fp_at, end)

    def shared(self) -> dict | None:
        """What another process on the same file system needs to write chunks into the
        partial file itself ({tmp, header, segments}); None for OpenEXR (in memory)."""
        part = self.sink.partial
        if part is None:
            return None
        return {"tmp": str(part.tmp), "header": part.header, "segments": self.sink.segments}

    def record(self, start: int, n: int) -> None:
        """Journal cells [start, start + n) that another process wrote (:meth:`shared`)."""
        self.sink.record(start, start + n)
        self.done += n
        self._on_disk([(start, start + n)])

    def sync(self) -> None:
        """Put the chunks written so far and their journal entries on disk now (a killed
        process resumes from here)."""
        self.sink.sync()

    def finish(self) -> dict:
        """Everything but the rename: the file complete, synced and sealed under its
        temporary name (sidecars written: npy's hash comes from the stream), its
        fingerprint known; returns the fingerprint (:meth:`fingerprint`).  A kill from
        here until :meth:`publish` leaves a fully journalled partial file that the same
        bake resumes with no cell to compute."""
        if self._stream is not None:
            digest, stats = self._stream.result()
            self.sink.prepare(self._stream.raw_digests)
            st = self._stream
            shape, channels, dtype = list(st.shape), list(st.channels), st.dtype.name
        else:
            fp = self.sink.prepare(fingerprint=self.fingerprinted)
            self.prepared = True
            if fp is None:                  # not fingerprinted (bake_table)
                return None
            digest, stats, shape, channels, dtype = fp
        self._fp = {"data_hash": digest, "hash_of": "decoded data", "summary": stats,
                    "shape": shape, "channels": channels, "dtype": dtype}
        self.prepared = True
        return self._fp

    def staged_state(self) -> dict:
        """{size, mtime_ns} of the finished file, which :meth:`publish` renames
        unchanged over the final name (what the manifest's skip check records)."""
        st = self.sink.staged.stat()
        return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}

    def publish(self) -> None:
        """Rename the finished file over the final name (after :meth:`finish`)."""
        if not self.prepared:
            raise BrdfgenError(f"{self.path}: publish of a table bake that is not finished")
        self.sink.publish()
        self.committed = True

    def commit(self) -> None:
        """:meth:`finish`, then :meth:`publish`."""
        self.finish()
        self.publish()

    def fingerprint(self) -> dict:
        """The finished output's fingerprint for the manifest — {data_hash, hash_of,
        summary, shape, channels, dtype}, the values
        :func:`brdfgen.tables.fingerprint.fingerprint_file` gives for the file — computed
        while the chunks were written (OpenEXR: read back before the rename)."""
        if not self.prepared:
            raise BrdfgenError(f"{self.path}: fingerprint of a table bake that is not "
                               "finished")
        if self._fp is None:
            raise BrdfgenError(f"{self.path}: a table bake made without fingerprint=True")
        return self._fp

    def abandon(self, keep: bool | None = None, error: BaseException | None = None) -> bool:
        """After a failure: keep the partial file and journal for a resume (default: when
        resuming and the format is resumable, unless ``error`` says the disk is full:
        then the partial file is removed to give its space back) or remove both;
        returns whether kept."""
        if keep is None:
            keep = self.resume and self.resumable and not disk_full(error)
        if self._stream is not None:
            self._stream.close()
        self.sink.abandon(keep)
        return keep

    # -- on one device ----------------------------------------------------------------------
    def compute(self, rt, progress: bool = True, publish: bool = True) -> BakeResult:
        """Open, compute every missing chunk on ``rt``'s device (two slots: chunk k + 1 runs
        while chunk k is written), finish and (``publish``) rename into place; abandon on
        any failure (Ctrl-C included).  Without ``publish`` the caller publishes
        (:meth:`publish`) or abandons."""
        t0 = time.perf_counter()
        table_kernel = TableKernel(rt, self.material, self.spec, self.options, self.precision,
                                   self.luts, self.lobe_cache_nodes, self.evaluation,
                                   calibration=self.calibration)
        self.open()
        chunks = self.chunks()
        bar = Progress(self.cells, f"baking {self.path.name}", enabled=progress)
        bar.update(self.done)
        try:
            self._compute_chunks(rt, table_kernel, chunks, lambda: bar.update(self.done))
            self.finish()
            if publish:
                self.publish()
        except BaseException as exc:
            keep = self.abandon(error=exc)
            bar.close()
            if keep and progress:
                print(f"brdfgen: bake of {self.path.name} interrupted after "
                      f"{format_count(self.done)} of {format_count(self.cells)} cells; the "
                      f"partial file is kept and the same bake resumes it", file=sys.stderr)
            raise
        bar.close()
        return BakeResult(self.path, self.format, self.spec, self.precision, rt.name,
                          self.cells, self.cells - self.resumed, self.resumed, len(chunks),
                          self.cells_per_chunk, time.perf_counter() - t0)

    def _compute_chunks(self, rt, table_kernel, chunks, on_chunk) -> None:
        import pyopencl as cl
        if not chunks:
            return
        q = rt.queue
        m = max(n for _, n in chunks)
        channels = len(self.spec.channels)
        slots = [_Slot(rt.context, m, table_kernel.capacity(m), self.dtype, channels)
                 for _ in range(min(2, len(chunks)))]
        # host planes: chunk k + 1 is copied into one set while chunk k is written from
        # another and the fingerprint may still read chunk k - 1 in place from a third
        # (lent, brdfgen.manifest.Lease: no copy of the cells for the fingerprint); two
        # sets without a fingerprint
        sets = HOST_SETS if self._stream is not None else HOST_SETS - 1
        hosts = [[np.empty(m, self.dtype) for _ in range(channels)]
                 for _ in range(min(sets, len(chunks)))]
        leases = [None] * len(hosts)

        def submit(k):
            start, n = chunks[k]
            h = k % len(hosts)
            if leases[h] is not None:
                leases[h].wait()
                leases[h] = None
            events = enqueue_chunk(table_kernel, start, n, slots[k % len(slots)].dev,
                                   hosts[h], self.dtype)
            q.flush()
            return events

        try:
            pending = submit(0)
            for k in range(len(chunks)):
                following = submit(k + 1) if k + 1 < len(chunks) else None
                cl.wait_for_events(pending)
                start, n = chunks[k]
                h = k % len(hosts)
                leases[h] = self.write(start, [p[:n] for p in hosts[h]], lend=True)
                on_chunk()
                pending = following
        finally:
            q.finish()
            for lease in leases:
                if lease is not None:
                    lease.wait()


def disk_full(error: BaseException | None) -> bool:
    """Whether ``error`` (or what it was raised from) is a full disk or quota."""
    while error is not None:
        if isinstance(error, OSError) and error.errno in DISK_FULL:
            return True
        error = error.__cause__ or error.__context__
    return False


class _Slot:
    """Device output buffers of one in-flight chunk."""

    def __init__(self, context, n: int, capacity: int, dtype, channels: int):
        import pyopencl as cl
        self.dev = [cl.Buffer(context, cl.mem_flags.WRITE_ONLY, capacity * dtype.itemsize)
                    for _ in range(channels)]


def enqueue_chunk(table_kernel, start: int, n: int, dev, host, dtype) -> list:
    """Launch cells [start, start + n) of a table into the device buffers ``dev`` and
    queue their copies into ``host`` (arrays of at least n); returns the copy events."""
    import pyopencl as cl
    at = table_kernel.enqueue(start, n, dev)
    return [cl.enqueue_copy(table_kernel.queue, h[:n], d, src_offset=at * dtype.itemsize,
                            is_blocking=False) for h, d in zip(host, dev)]


def bake_table(material, spec, path, format, options=None, precision: str = "float32",
               device=None, chunk_bytes: int = DEFAULT_CHUNK_BYTES, progress: bool = True,
               *, resume: bool = True, luts=None, memory_limit: int = IN_MEMORY_LIMIT,
               allow_inexact_fold: bool = False,
               lobe_cache_nodes: int | None = None, evaluation: str = "auto",
               model: str = "analytic", calibration=None) -> BakeResult:
    """Bake ``material``'s dense table into ``path``.

    spec: a :class:`TableSpec` (:func:`brdfgen.tables.table_spec`; None: the default spec
    for the format).  format: "merl4d", "merl" (isotropic, MERL's fixed layout), "exr" or
    "npy".  options: :class:`~brdfgen.options.ModelOptions` or a dict (None: the model's
    defaults, brdfgen.calibrated.base_options).  precision:
    "float32" | "float64", the kernel's and the file's (MERL always stores float64).
    chunk_bytes: budget for the chunk buffers (device + host, both slots); peak memory is
    about this plus the process's fixed footprint (OpenEXR: plus the whole table).
    Besides, the fingerprint holds one summary block of float64 values (at most
    2 × brdfgen.manifest.BLOCK_BYTES, whatever the table size).
    progress: progress bar with ETA on stderr once a bake runs longer than 2 s.
    resume: keep an interrupted bake's partial file and continue it next time.
    luts: packed LUTs the options need (brdfgen.model.material_args); default: the
    layered model's own (brdfgen.lut.model_luts).
    lobe_cache_nodes: lobes tabulated on this many μ0 nodes and interpolated (layered.h
    "Lobe cache"; default brdfgen.model.TABLE_LOBE_CACHE_NODES; 0 = the exact recursion per
    cell); recorded in the file's metadata.
    evaluation: "auto" (brdfgen.tables.kernel.table_evaluation), or "rows" / "cells" to
    force one (benchmarks); recorded in the file's metadata.
    model: "analytic" or "calibrated" (docs/calibrated.md: the analytic table plus the
    calibration's residual, added on the device chunk by chunk); calibration: for the
    calibrated model, a brdfgen.calibrated.Calibration or its settings (computed, or read
    from the cache, first, with its own progress bar).
    Values are f in 1/sr without the cosine; cells with a direction at or below the
    horizon hold −1 (no value).
    """
    t0 = time.perf_counter()
    if lobe_cache_nodes is None:
        lobe_cache_nodes = TABLE_LOBE_CACHE_NODES
    material = Material.coerce(material)
    from ..calibrated import base_options, check_model
    # None: the model's own defaults (the calibrated model corrects its base options)
    options = base_options(options, check_model(model))
    if format not in FORMATS:
        raise InputError("format", f"{format!r} is not one of {', '.join(FORMATS)}")
    luts = model_luts(options, material) if luts is None else luts
    from ..calibrated import resolve_model
    cal = resolve_model(material, options, model, calibration, device, progress)
    if spec is None:
        spec = table_spec(material, options=options, format=format, device=device,
                          luts=luts, allow_inexact_fold=allow_inexact_fold, calibration=cal)
    plan = check_bake(material, spec, format, options, precision, chunk_bytes, memory_limit,
                      luts)
    rt = get_runtime(device)
    bake = TableBake(material, spec, path, format, options, precision, rt.name, plan,
                     luts=luts, resume=resume, lobe_cache_nodes=lobe_cache_nodes,
                     evaluation=evaluation, calibration=cal, fingerprint=False)
    result = bake.compute(rt, progress)
    result.seconds = time.perf_counter() - t0      # the whole call, the spec's check included
    return result

