"""Stage 3 of a scene bake: run a :class:`~brdfgen.scene.plan.Plan` (:func:`bake_scene`).

Outputs to bake go through their job (:mod:`brdfgen.scene.jobs`): a table through its
:class:`~brdfgen.tables.bake.TableBake` — here, or over a Dask cluster
(:mod:`brdfgen.scene.distributed`) — whose journal lets an interrupted bake resume from
its completed chunks; a LUT through ``brdfgen.lut.bake_lut``; an RGL ``.bsdf`` through
``brdfgen.io.rgl.material_fields``.  Outputs with the content of
another are copied from it without kernel work (:func:`copy_output`).

Every output is finished under a temporary name with its fingerprint known, and its
manifest entry is journalled before the rename (:mod:`brdfgen.scene.record`: O(1) per
output, and a kill at any moment leaves a manifest that describes the files on disk); the
manifest itself is written once, at the end.  A bake that completes removes this scene's
orphaned temporary files (:func:`remove_orphans`).  One bake of a scene at a time: the
scene lock (:func:`scene_lock`, the ``filelock`` package).  A full disk or an unwritable
folder stops the bake with one message (:class:`~brdfgen.scene.errors.WriteError`): the
outputs completed so far are in the manifest, the others keep their old version.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..cl.runtime import get_runtime, kernels_digest
from ..errors import BrdfgenError, InputError
from ..io import exr, merl, merl4d, npy, rgl
from ..io.atomic import TEMP_PREFIX, atomic_path, atomic_write_bytes, stands_for
from ..manifest import MANIFEST_VERSION, default_tolerance, manifest_bytes
from ..material import Material
from ..tables.bake import disk_full
from ..tables.fingerprint import read_quietly
from .errors import SceneError, WriteError
from .jobs import ModelLuts, Staged, bake_lut_dataset, check_precisions, rgl_fields, \
    runtime_identity, stage_dataset, stage_rgl, staged_name, table_bake
from .load import Scene, lock_path
from .outputs import PRECISIONS, RGLOutput, TableOutput
from .plan import Plan, Step
from .record import ManifestLog, compact, same_file

__all__ = ["bake_scene", "BakeReport", "copy_output", "stage_copy", "scene_lock",
           "remove_orphans", "orphans"]


# -- copies --------------------------------------------------------------------------------

def _copy_bytes(src: Path, dst: Path, offset: int = 0, head: bytes = b"") -> None:
    """Atomically write ``head`` + the bytes of ``src`` from ``offset`` to ``dst``."""
    with atomic_path(dst, suffix=dst.suffix) as tmp:
        with open(src, "rb") as fi, open(tmp, "wb") as fo:
            fo.write(head)
            fi.seek(offset)
            shutil.copyfileobj(fi, fo, 16 << 20)


def stage_copy(src: Path, dst: Path, fmt: str | None, material: Material | None) -> Staged:
    """:func:`copy_output` under a temporary name beside ``dst`` (:class:`Staged`: its
    ``publish`` renames it into place)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    staged = Staged(staged_name(dst), dst)
    try:
        _copy_into(src, staged.tmp, fmt, material)
    except BaseException:
        staged.abandon()
        raise
    return staged


def copy_output(src: Path, dst: Path, fmt: str | None, material: Material | None) -> None:
    """Produce ``dst`` from an output with the same content, atomically, without kernel
    work.  For a table the copy's metadata names its own ``material`` (name and
    description), so the two files differ only there: merl4d gets a new header before
    the same data bytes, npy and MERL the same data file with their own sidecar, OpenEXR
    is rewritten from the decoded table, an RGL .bsdf gets its own description and
    metadata fields (brdfgen.io.rgl.relabel).  Other files are copied with their
    sidecar."""
    stage_copy(src, dst, fmt, material).publish()


def _copy_into(src: Path, dst: Path, fmt: str | None, material: Material | None) -> None:
    if material is None:
        side = Path(str(src) + ".json")
        if side.is_file():
            atomic_write_bytes(Path(str(dst) + ".json"), side.read_bytes())
        _copy_bytes(src, dst)
        return
    new_material = {"name": material.name, **material.to_dict()}
    if fmt == "merl4d":
        with open(src, "rb") as f:
            first = f.read(merl4d.FIXED.size)
            h = merl4d.header_length(first)
            hdr = merl4d.decode_header(first + f.read(h - merl4d.FIXED.size))
        meta = dict(hdr["meta"], material=new_material)
        head = merl4d.encode_header(hdr["axes"], hdr["channels"], hdr["dtype"], meta)
        _copy_bytes(src, dst, offset=h, head=head)
    elif fmt in ("npy", "merl"):
        sidecar = npy.sidecar if fmt == "npy" else merl.sidecar
        doc = json.loads(sidecar(src).read_text())
        doc["meta"] = dict(doc.get("meta", {}), material=new_material)
        _copy_bytes(src, dst)
        atomic_write_bytes(sidecar(dst), json.dumps(doc, indent=1, sort_keys=True).encode())
    elif fmt == "rgl":
        rgl.relabel(src, dst, material)
    elif fmt == "exr":
        ds = read_quietly(src)
        ds.meta = dict(ds.meta, material=new_material)
        precision = ds.meta.get("precision", ds.data.dtype.name)
        if precision in PRECISIONS:
            ds.data = ds.data.astype(precision, copy=False)
        exr.write(dst, ds)
    else:
        raise InputError("format", f"cannot copy format {fmt!r}")


# -- the manifest --------------------------------------------------------------------------

class _ManifestWriter:
    """The manifest being updated: entries of this scene's outputs only (others are
    dropped).  A completed output is journalled (:class:`~brdfgen.scene.record.ManifestLog`)
    as it is published; the manifest is written once, by :meth:`finish`, when its content
    changed.  A journal a killed bake left (which the plan applied) is compacted first."""

    def __init__(self, plan: Plan):
        scene = plan.scene
        self.path = scene.manifest_path
        keys = {scene.manifest_key(o.path) for o in scene.outputs}
        old = plan.manifest.get("outputs", {})
        self.doc = {"brdfgen_manifest": MANIFEST_VERSION,
                    "scene": Path(os.path.relpath(scene.path, self.path.parent)).as_posix(),
                    "brdfgen_version": __version__, "kernels_digest": kernels_digest(),
                    "outputs": {k: v for k, v in old.items() if k in keys}}
        self.dropped = sorted(set(old) - keys)
        self._written = None
        if self.path.is_file():
            with contextlib.suppress(OSError):
                self._written = self.path.read_bytes()
        if plan.journal:
            # the journal of a killed bake: its entries are in plan.manifest; make them
            # the manifest before this bake's journal starts from it
            compact(self.path, dict(plan.manifest))
            self._written = self.path.read_bytes()
        self.log = ManifestLog(self.path, self._written)
        self._pending = None

    def publish(self, key: str, entry: dict, staged) -> None:
        """Journal ``entry``, rename ``staged`` into place (record.py's commit order)."""
        self._pending = (key, entry)
        self.log.publish(key, entry, staged)
        self.doc["outputs"][key] = entry
        self._pending = None

    def refresh(self, key: str, local: dict) -> None:
        if key in self.doc["outputs"]:
            self.doc["outputs"][key] = dict(self.doc["outputs"][key], local=local)

    def relabel(self, key: str, label: str) -> None:
        """A skipped output's entry names its current place in the scene ("outputs[i]"):
        outputs inserted or removed before it move it (verify reports by the label)."""
        entry = self.doc["outputs"].get(key)
        if isinstance(entry, dict) and entry.get("output") != label:
            self.doc["outputs"][key] = dict(entry, output=label)

    def finish(self) -> None:
        """Write the manifest if its content changed, then remove the journal.  After a
        failure inside :meth:`publish` the output it was publishing is entered when its
        file did reach its final name (the journal's rule, record.py)."""
        if self._pending is not None:
            key, entry = self._pending
            if same_file(self.path.parent / key, entry.get("local") or {}):
                self.doc["outputs"][key] = entry
            self._pending = None
        data = manifest_bytes(self.doc)
        if data != self._written:
            atomic_write_bytes(self.path, data)
            self._written = data
        self.log.close(remove=True)


def _entry(step: Step, fp: dict, device: dict, source: str, seconds: float, local: dict,
           extra: dict | None = None) -> dict:
    """The manifest entry of a completed output: what it is, how to bake it again, its
    content hash and parts, its fingerprint ``fp``, where it came from; ``local``: the
    {size, mtime_ns} the file has under its final name (the skip check's)."""
    out = step.output
    tol = out.tolerance or default_tolerance(out.precision)
    return {"output": out.label, "kind": out.kind, "name": out.name, "format": out.format,
            "describe": out.describe(), "recipe": out.recipe(), "spec_hash": step.hash,
            "spec_parts": step.parts, **fp, "device": device.get("device"),
            "device_id": device.get("device_id"), "precision": out.precision,
            "tolerance": tol, "source": source, "brdfgen_version": __version__,
            "local": {**local, "seconds": round(seconds, 3), **(extra or {})}}


# -- the bake ------------------------------------------------------------------------------

@dataclass
class BakeReport:
    """What :func:`bake_scene` did: labels baked, copied and skipped; wall seconds; the
    cluster's work split when one was used ({"tasks": {worker: chunk tasks},
    "shared_writes": chunks written by the workers themselves})."""

    baked: list = field(default_factory=list)
    copied: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    seconds: float = 0.0
    workers: dict = field(default_factory=dict)
    dropped: list = field(default_factory=list)


def bake_scene(plan: Plan, *, device=None, chunk_bytes: int | None = None,
               memory_limit: int | None = None, progress: bool = True, resume: bool = True,
               client=None, report=print) -> BakeReport:
    """Run a plan (module docstring).

    device: OpenCL device spec (:func:`brdfgen.cl.runtime.get_runtime`).  chunk_bytes,
    memory_limit: default to the scene's.  progress: progress bars on stderr.  resume:
    continue interrupted table bakes from their journal.  client: a
    ``distributed.Client`` to bake on (:mod:`brdfgen.scene.distributed`), else this
    process.  report: called with one line per output as it completes.
    Raises :class:`~brdfgen.scene.errors.WriteError` when the disk is full or a folder
    cannot be written.
    """
    scene = plan.scene
    with scene_lock(scene):
        try:
            return _bake_scene(plan, device, chunk_bytes, memory_limit, progress, resume,
                               client, report)
        except OSError as exc:
            if exc.errno not in _WRITE_ERRNOS:
                raise
            raise WriteError(exc, disk_full(exc)) from None


#: errno values of a write the file system refuses: full disk or quota, read-only file
#: system, permission denied.
_WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM)


@contextlib.contextmanager
def scene_lock(scene: Scene):
    """Hold the scene's lock (the ``filelock`` package on
    :func:`~brdfgen.scene.load.lock_path`) while baking it: a second ``brdfgen bake`` of
    the same scene would race for the manifest, so it is refused at once (SceneError).
    The lock file stays beside the scene (waiters must share its inode); it holds
    nothing."""
    from filelock import FileLock, Timeout
    lock = FileLock(lock_path(scene.path), timeout=0)
    try:
        lock.acquire()
    except Timeout:
        raise SceneError(scene.file, None, "another brdfgen bake of this scene is running "
                         f"(it holds the lock {lock_path(scene.path).name})") from None
    try:
        yield
    finally:
        lock.release()


def _bake_scene(plan, device, chunk_bytes, memory_limit, progress, resume, client, report):
    t0 = time.perf_counter()
    scene = plan.scene
    budget = (scene.chunk_bytes if chunk_bytes is None else chunk_bytes,
              scene.memory_limit if memory_limit is None else memory_limit)
    writer = _ManifestWriter(plan)
    result = BakeReport(dropped=writer.dropped)
    for s in plan.steps:
        if s.action == "skip":
            result.skipped.append(s.output.label)
            if s.refresh:
                writer.refresh(scene.manifest_key(s.output.path), s.refresh)
            writer.relabel(scene.manifest_key(s.output.path), s.output.label)
            report(f"{s.output.label}: {scene.show(s.output.path)} skipped, {s.reason}")
    bakes = [s for s in plan.steps if s.action == "bake"]
    copies = [s for s in plan.steps if s.action == "copy"]
    rt = ident = None
    if bakes:
        rt = get_runtime(device)
        ident = runtime_identity(rt)
        # a device without fp64 is refused before any work
        check_precisions(rt, [s.output for s in bakes], scene.file)
    luts = ModelLuts()

    def done(step: Step, seconds: float, dev: dict, fp: dict, staged, extra: dict | None = None,
             detail: str = "") -> None:
        # the entry is journalled, then the file renamed into place (record.py)
        writer.publish(scene.manifest_key(step.output.path),
                       _entry(step, fp, dev, "baked", seconds, staged.staged_state(), extra),
                       staged)
        result.baked.append(step.output.label)
        report(f"{step.output.label}: {step.output.title} -> {scene.show(step.output.path)} "
               f"baked ({step.output.describe()}{detail}, {seconds:.1f} s); {step.reason}")

    try:
        if bakes and client is not None:
            from . import distributed        # Dask only when a cluster is used
            result.workers = distributed.bake_steps(client, bakes, luts, device=device,
                                                    budget=budget, progress=progress,
                                                    resume=resume, on_done=done)
        else:
            for s in bakes:
                _bake_step(s, device, luts, rt, ident, resume, budget, progress, done)
        for s in copies:
            _copy_step(s, scene, writer, result, report)
    finally:
        # what completed is in the manifest even when a later output failed
        with contextlib.suppress(OSError):
            writer.finish()
    remove_orphans(scene)
    result.seconds = time.perf_counter() - t0
    return result


def _bake_step(s: Step, device, luts, rt, ident, resume, budget, progress, done) -> None:
    """Bake one output here: finished under a temporary name, then ``done`` journals
    and publishes it."""
    t = time.perf_counter()
    out = s.output
    if isinstance(out, TableOutput):
        bake = table_bake(out, device, luts, rt.name, resume=resume, budget=budget,
                          progress=progress)
        r = bake.compute(rt, progress, publish=False)
        try:
            detail = f", {r.cells} cells" + (f", resumed {r.resumed_cells}"
                                             if r.resumed_cells else "")
            done(s, time.perf_counter() - t, ident, bake.fingerprint(), bake,
                 {"resumed_cells": r.resumed_cells}, detail)
        except BaseException as exc:
            if not bake.committed:
                bake.abandon(error=exc)
            raise
    else:
        staged = stage_rgl(out.path, rgl_fields(out, device)) if isinstance(out, RGLOutput) \
            else stage_dataset(out.path, bake_lut_dataset(out, device, progress), out.format)
        try:
            done(s, time.perf_counter() - t, ident, staged.fingerprint(), staged)
        except BaseException:
            staged.abandon()
            raise


def _copy_step(s: Step, scene: Scene, writer: _ManifestWriter, result: BakeReport,
               report) -> None:
    """Copy an output from its source (baked or up to date) and enter it in the manifest."""
    t = time.perf_counter()
    out, src = s.output, s.source
    staged = stage_copy(src.path, out.path, out.format,
                        out.material if isinstance(out, (TableOutput, RGLOutput)) else None)
    try:
        src_entry = writer.doc["outputs"].get(scene.manifest_key(src.path), {})
        fp = staged.fingerprint()
        if src_entry.get("data_hash") and fp["data_hash"] != src_entry["data_hash"]:
            raise BrdfgenError(f"copy of {src.path} to {out.path} does not hash the same "
                               "(disk error?)")
        dev = {"device": src_entry.get("device"), "device_id": src_entry.get("device_id")}
        writer.publish(scene.manifest_key(out.path),
                       _entry(s, fp, dev, f"copied from {src.label} "
                              f"({scene.manifest_key(src.path)})", time.perf_counter() - t,
                              staged.staged_state()), staged)
    except BaseException:
        staged.abandon()
        raise
    result.copied.append(out.label)
    report(f"{out.label}: {out.title} -> {scene.show(out.path)} copied from {src.label} "
           f"(same content; {time.perf_counter() - t:.1f} s)")


# -- orphans -------------------------------------------------------------------------------

#: What follows an output's NAME in the temporary names brdfgen gives its next version
#: (after TEMP_PREFIX): a table's partial file and its journal, a staged file and its
#: sidecar (``NAME.<16 hex>.part[.EXT][.journal|.json]``), brdfgen.io.atomic's
#: ``NAME.<8 random>[.EXT]`` for a file or its sidecar (``NAME.json.<8 random>.json``),
#: and one written atomically under another temporary name (the pieces repeated).
_ORPHAN_TAIL = re.compile(r"(?:\.[0-9a-f]{16}\.part(?:\.[^./]+)?(?:\.journal|\.json)?"
                          r"|(?:\.json)?\.[a-z0-9_]{8}(?:\.[^./]+)?)+")


def _orphan_of(name: str, names) -> bool:
    """Whether ``name`` is a temporary name brdfgen gives the next version of one of
    ``names`` (:data:`_ORPHAN_TAIL`)."""
    if not name.startswith(TEMP_PREFIX):
        return False
    rest = name
    while rest.startswith(TEMP_PREFIX):
        rest = rest[len(TEMP_PREFIX):]
    # rest[:i] is the output's name, or its shortened form in a long name (temp_stem)
    return any(stands_for(rest[:i], names) and _ORPHAN_TAIL.fullmatch(rest[i:])
               for i, ch in enumerate(rest) if ch == ".")


def orphans(scene: Scene) -> list:
    """The temporary files of this scene's outputs left in their folders by interrupted
    bakes: names brdfgen's temporary-name patterns make from the name of one of the
    scene's outputs in that same folder (:func:`_orphan_of`), regular files or symbolic
    links (never a folder), not in use (a partial file whose journal another process
    holds locked is left alone)."""
    by_folder: dict = {}
    for out in scene.outputs:
        by_folder.setdefault(out.path.parent, set()).add(out.path.name)
    found = []
    for folder, names in by_folder.items():
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            if _orphan_of(e.name, names) and not e.is_dir(follow_symlinks=False):
                found.append(Path(folder) / e.name)
    return [p for p in found if not _in_use(p)]


def _in_use(path: Path) -> bool:
    """Whether ``path`` is a partial file (or journal) whose journal another process
    holds locked (a bake of it running now)."""
    import fcntl
    journal = path if path.name.endswith(".journal") else Path(str(path) + ".journal")
    try:
        fd = os.open(journal, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)        # closing releases a lock taken here
    return False


def remove_orphans(scene: Scene) -> list:
    """Remove :func:`orphans` (a link is removed itself, never what it points to);
    returns the paths removed."""
    removed = []
    for p in orphans(scene):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(p)
            removed.append(p)
    return removed
