"""Scene bakes that outgrow one machine: outputs and table chunks over a Dask distributed
cluster (``brdfgen bake SCENE --scheduler ADDRESS``).

Dask (the ``distributed`` package) is imported only here and only when a scheduler is
given, so brdfgen works without it.

How the work is split:

- The coordinator (the process running ``brdfgen bake``) validates and plans the scene,
  checks each table's symmetries on its own device (the spec), computes the model LUTs the
  FGD energy modes need (once), and opens each table's
  :class:`~brdfgen.tables.bake.TableBake` — the one a local bake uses — with its resumable
  temporary file and journal (:mod:`brdfgen.tables.journal`): a bake interrupted here
  resumes locally or on a cluster alike, since the journal key is the same.
- Each table's missing cell ranges become tasks of at most ``chunk_bytes`` worth of
  buffers, and at least :data:`TASKS_PER_WORKER` tasks per worker when the table is large
  enough.  A worker builds its own OpenCL context and kernels (``get_runtime`` in the
  worker process, cached for the tasks that follow), computes the cells and either writes
  them at their offsets of the temporary file — when it sees that file, i.e. the file
  system is shared, as on one machine — or returns the arrays for the coordinator to
  write.  The coordinator journals each range once it is on disk (``TableBake.record`` or
  ``write``) and finishes the file when every range is, so a killed coordinator or worker
  leaves no truncated file.  Chunks finish out of order and some never pass through the
  coordinator's memory: the table's fingerprint still runs in cell order, reading back
  from the partial file what it did not see (:class:`~brdfgen.tables.bake.TableBake`).
  The finished file is published with its manifest entry (``on_done``).
- LUT outputs are baked whole by a worker (each LUT is small) and the Dataset returned;
  the coordinator writes it under a temporary name and publishes it the same way.  An
  RGL output likewise: a worker makes its fields (tens of MB), the coordinator writes
  them.  Copies of identical outputs stay on the coordinator (no kernel work).

Every cell is computed from its index alone, so the data (and the manifest's data hashes)
are those of a local bake on the same kind of device.
"""

from __future__ import annotations

import collections
import os
import threading
import time

import numpy as np

from ..cl.runtime import get_runtime
from ..errors import DeviceError, InputError
from ..tables.bake import enqueue_chunk
from ..tables.kernel import TableKernel
from ..tables.progress import Progress
from .jobs import bake_lut_dataset, device_identity, rgl_fields, stage_dataset, \
    stage_rgl, table_bake
from .outputs import LutOutput, RGLOutput

__all__ = ["connect", "bake_steps", "compute_chunk", "worker_identity", "TASKS_PER_WORKER",
           "MIN_TASK_CELLS"]

#: A table is split into at least this many tasks per worker (load balance), ...
TASKS_PER_WORKER = 4
#: ... but no task is smaller than this many cells (per-task overhead ~ milliseconds).
MIN_TASK_CELLS = 1 << 15
#: Chunk tasks in flight per worker: bounds the coordinator's memory for returned arrays.
WINDOW_PER_WORKER = 2
#: Tables whose kernels and device buffers a worker keeps between tasks.
_WORKER_TABLES_KEPT = 4


def _require():
    try:
        import distributed
    except ImportError:
        raise InputError("--scheduler", "baking on a cluster needs Dask distributed: "
                         "pip install 'distributed>=2025.1'") from None
    return distributed


def connect(address: str, timeout: float = 20.0):
    """A ``distributed.Client`` for the scheduler at ``address`` (e.g. tcp://host:8786);
    InputError naming --scheduler when it cannot be reached or has no workers."""
    distributed = _require()
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError("--scheduler", f"cannot reach a Dask scheduler at {address!r}: "
                         f"{exc}") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        client.close()
        raise InputError("--scheduler", f"the Dask scheduler at {address!r} has no workers "
                         f"({exc})") from None
    return client


# -- worker side ------------------------------------------------------------------------------

_TABLES: collections.OrderedDict = collections.OrderedDict()
_TABLES_LOCK = threading.Lock()
_SEES: dict = {}


def _worker_address() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def worker_identity(device=None) -> dict:
    """{device, device_id, worker} of the calling worker process; building it creates the
    worker's own OpenCL context (brdfgen.cl.get_runtime)."""
    return {**device_identity(device), "worker": _worker_address()}


def _table_state(payload: dict):
    """(runtime, table kernel, lock) of a table, built once per worker process and reused
    by its later tasks (the lobes are computed here)."""
    key = payload["key"]
    with _TABLES_LOCK:
        state = _TABLES.get(key)
        if state is not None:
            _TABLES.move_to_end(key)
            return state
        rt = get_runtime(payload["device"])
        tk = TableKernel(rt, payload["material"], payload["spec"], payload["options"],
                         payload["precision"], payload["luts"], payload["lobe_cache_nodes"],
                         calibration=payload["calibration"])
        # one kernel object per table: its arguments are set per launch, so launches of
        # one table from several threads of a worker take turns
        state = (rt, tk, threading.Lock())
        _TABLES[key] = state
        while len(_TABLES) > _WORKER_TABLES_KEPT:
            _TABLES.popitem(last=False)
        return state


def _sees_partial(shared: dict) -> bool:
    """Whether this worker sees the coordinator's temporary file (shared file system):
    it exists and starts with the header the coordinator wrote."""
    tmp = shared["tmp"]
    if tmp not in _SEES:
        header = shared["header"]
        try:
            with open(tmp, "rb") as f:
                _SEES[tmp] = f.read(len(header)) == header
        except OSError:
            _SEES[tmp] = False
    return _SEES[tmp]


def _write_shared(shared: dict, start: int, planes) -> None:
    fd = os.open(shared["tmp"], os.O_RDWR | os.O_NOFOLLOW)   # never through a planted link
    try:
        for offset, arr in shared["segments"](start, planes):
            view = memoryview(np.ascontiguousarray(arr)).cast("B")
            while view.nbytes:
                n = os.pwrite(fd, view, offset)
                view = view[n:]
                offset += n
        # on disk before the coordinator journals the range
        os.fdatasync(fd)
    finally:
        os.close(fd)


def compute_chunk(payload: dict, start: int, n: int):
    """Worker task: cells [start, start + n) of a table.  Returns (start, n, planes or
    None when written to the shared temporary file, worker address)."""
    import pyopencl as cl
    rt, tk, lock = _table_state(payload)
    dtype = np.dtype(payload["precision"])
    channels = len(payload["spec"].channels)
    dev = [cl.Buffer(rt.context, cl.mem_flags.WRITE_ONLY, tk.capacity(n) * dtype.itemsize)
           for _ in range(channels)]
    host = [np.empty(n, dtype) for _ in range(channels)]
    with lock:
        enqueue_chunk(tk, start, n, dev, host, dtype)
        rt.queue.finish()
    shared = payload.get("shared")
    if shared is not None and _sees_partial(shared):
        _write_shared(shared, start, host)
        return start, n, None, _worker_address()
    return start, n, host, _worker_address()


def bake_rgl_task(out, device=None) -> dict:
    """Worker task: the fields of an RGL output's file
    (:func:`brdfgen.scene.jobs.rgl_fields`); the coordinator writes them."""
    return rgl_fields(out, device)


def bake_lut_task(out, device=None):
    """Worker task: the Dataset of a LUT output (:func:`brdfgen.scene.jobs.bake_lut_dataset`);
    the coordinator writes it."""
    return bake_lut_dataset(out, device)


# -- coordinator side -------------------------------------------------------------------------

class _TableJob:
    """One table being baked on the cluster: its :class:`~brdfgen.tables.bake.TableBake`
    (opened on the coordinator) and the chunk tasks left."""

    def __init__(self, client, step, bake, device, n_workers):
        self.step = step
        self.bake = bake
        self.t0 = time.perf_counter()
        bake.open()
        per_task = min(bake.plan.cells_per_chunk,
                       max(MIN_TASK_CELLS, -(-bake.cells // (TASKS_PER_WORKER * n_workers))))
        self.chunks = bake.chunks(per_task)
        out = step.output
        payload = {"key": bake.key, "material": out.material, "options": out.options,
                   "spec": bake.spec, "precision": out.precision, "device": device,
                   "luts": bake.luts, "lobe_cache_nodes": bake.lobe_cache_nodes,
                   "shared": bake.shared(),
                   # a calibration is computed on the coordinator (table_bake) and shipped:
                   # the workers only add its residual
                   "calibration": bake.calibration}
        self.payload = client.scatter([payload], hash=False)[0]
        self.finished = False

    def put(self, start: int, n: int, planes) -> None:
        if planes is None:
            self.bake.record(start, n)
        else:
            self.bake.write(start, planes)

    def finish(self) -> dict:
        """Finish the file under its temporary name; returns its fingerprint (the caller
        publishes it with its manifest entry)."""
        fp = self.bake.finish()
        self.finished = True
        return fp


def bake_steps(client, steps, luts, *, device=None, budget: tuple | None = None,
               progress: bool = True, resume: bool = True, on_done) -> dict:
    """Bake ``steps`` (the "bake" steps of a :class:`brdfgen.scene.Plan`) on the cluster
    of ``client``; ``luts`` is the plan's shared model-LUT node
    (:class:`brdfgen.scene.jobs.ModelLuts`); budget: (chunk_bytes, memory_limit), None:
    the outputs' own (:func:`brdfgen.scene.jobs.table_bake`); ``on_done(step, seconds,
    device, fingerprint, staged, extra, detail)`` is called as each output is finished
    under its temporary name (``staged``: its TableBake or Staged file), to journal it in
    the manifest and publish it.
    Returns {"tasks": {worker address: chunk tasks run}, "shared_writes": chunks the
    workers wrote straight into the shared temporary files}."""
    distributed = _require()
    idents = client.run(worker_identity, device)
    if not idents:
        raise DeviceError("the Dask cluster has no workers")
    names = sorted({v["device"] for v in idents.values()})
    ids = sorted({v["device_id"] for v in idents.values()})
    dev = {"device": names[0] if len(names) == 1 else "mixed: " + "; ".join(names),
           "device_id": ids[0] if len(ids) == 1 else "mixed: " + "; ".join(ids)}
    n_workers = len(idents)
    counts: collections.Counter = collections.Counter()
    shared = 0
    tables, owner = [], {}
    ac = distributed.as_completed(loop=client.loop)
    try:
        for s in steps:
            out = s.output
            if isinstance(out, (LutOutput, RGLOutput)):
                # a whole-output task: the worker returns the dataset or the fields
                task = bake_rgl_task if isinstance(out, RGLOutput) else bake_lut_task
                f = client.submit(task, out, device, pure=False)
                owner[f] = ("lut", s, time.perf_counter())
                ac.add(f)
                continue
            bake = table_bake(out, device, luts, dev["device"], resume=resume, budget=budget,
                              progress=progress)
            tables.append(_TableJob(client, s, bake, device, n_workers))
        queue = collections.deque((job, start, n) for job in tables for start, n in job.chunks)
        bar = Progress(sum(job.bake.cells - job.bake.done for job in tables),
                       f"baking {len(tables)} table(s) on {n_workers} worker(s)",
                       enabled=progress)
        state = {"cells": 0, "in_flight": 0}
        window = WINDOW_PER_WORKER * n_workers

        def finish(job):
            fp = job.finish()
            resumed = job.bake.resumed
            detail = f", {job.bake.cells} cells on the cluster" + (
                f", resumed {resumed}" if resumed else "")
            on_done(job.step, time.perf_counter() - job.t0, dev, fp, job.bake,
                    {"resumed_cells": resumed}, detail)

        def refill():
            while queue and state["in_flight"] < window:
                job, start, n = queue.popleft()
                f = client.submit(compute_chunk, job.payload, start, n, pure=False)
                owner[f] = ("chunk", job, None)
                state["in_flight"] += 1
                ac.add(f)

        for job in tables:
            if not job.chunks:          # everything was in the journal already
                finish(job)
        refill()
        for f in ac:
            kind, what, t0 = owner.pop(f)
            res = f.result()
            f.release()
            if kind == "lut":
                staged = stage_rgl(what.output.path, res) \
                    if isinstance(what.output, RGLOutput) else \
                    stage_dataset(what.output.path, res, what.output.format)
                try:
                    on_done(what, time.perf_counter() - t0, dev, staged.fingerprint(), staged)
                except BaseException:
                    staged.abandon()
                    raise
                continue
            state["in_flight"] -= 1
            start, n, planes, worker = res
            what.put(start, n, planes)
            counts[worker] += 1
            shared += planes is None
            state["cells"] += n
            bar.update(state["cells"])
            if what.bake.done == what.bake.cells:
                finish(what)
            refill()
        bar.close()
    except BaseException as exc:
        for f in list(owner):
            f.cancel()
        for job in tables:
            if not job.bake.committed:
                job.bake.abandon(error=exc)
        raise
    return {"tasks": dict(counts), "shared_writes": shared}
