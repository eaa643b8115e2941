"""Stage 3 of a scene bake: run a :class:`~brdfgen.scene.plan.Plan` (:func:`bake_scene`).

Outputs to bake go through their job (:mod:`brdfgen.scene.jobs`): a table through its
:class:`~brdfgen.tables.bake.TableBake` — here, or over a Dask cluster
(:mod:`brdfgen.scene.distributed`) — whose journal lets an interrupted bake resume from
its completed chunks; a LUT through ``brdfgen.lut.bake_lut``.  Outputs with the content of
another are copied from it without kernel work (:func:`copy_output`).  The manifest is
rewritten atomically after every completed output (:class:`_ManifestWriter`).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..cl.runtime import get_runtime, kernels_digest
from ..errors import BrdfgenError, InputError
from ..io import exr, merl, merl4d, npy
from ..io.atomic import atomic_path, atomic_write_bytes
from ..manifest import MANIFEST_VERSION, default_tolerance, manifest_bytes, write_manifest
from ..material import Material
from ..tables.fingerprint import fingerprint_file, read_quietly
from . import distributed
from .errors import SceneError
from .jobs import ModelLuts, check_precisions, runtime_identity, table_bake, write_lut
from .load import Scene
from .outputs import PRECISIONS, TableOutput
from .plan import Plan, Step, local_state

__all__ = ["bake_scene", "BakeReport", "copy_output"]


# -- copies --------------------------------------------------------------------------------

def _copy_bytes(src: Path, dst: Path, offset: int = 0, head: bytes = b"") -> None:
    """Atomically write ``head`` + the bytes of ``src`` from ``offset`` to ``dst``."""
    with atomic_path(dst, suffix=dst.suffix) as tmp:
        with open(src, "rb") as fi, open(tmp, "wb") as fo:
            fo.write(head)
            fi.seek(offset)
            shutil.copyfileobj(fi, fo, 16 << 20)


def copy_output(src: Path, dst: Path, fmt: str | None, material: Material | None) -> None:
    """Produce ``dst`` from an output with the same content, atomically, without kernel
    work.  For a table the copy's metadata names its own ``material`` (name and
    description), so the two files differ only there: merl4d gets a new header before
    the same data bytes, npy and MERL the same data file with their own sidecar, OpenEXR
    is rewritten from the decoded table.  Other files are copied with their sidecar."""
    dst.parent.mkdir(parents=True, exist_ok=True)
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
    dropped), written atomically whenever its content changes."""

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

    def put(self, key: str, entry: dict) -> None:
        self.doc["outputs"][key] = entry
        self.flush()

    def refresh(self, key: str, local: dict) -> None:
        if key in self.doc["outputs"]:
            self.doc["outputs"][key] = dict(self.doc["outputs"][key], local=local)

    def flush(self) -> None:
        data = manifest_bytes(self.doc)
        if data != self._written:
            write_manifest(self.path, self.doc)
            self._written = data


def _entry(step: Step, fp: dict, device: dict, source: str, seconds: float,
           extra: dict | None = None) -> dict:
    """The manifest entry of a completed output: what it is, how to bake it again, its
    content hash and parts, its fingerprint ``fp``, where it came from."""
    out = step.output
    tol = out.tolerance or default_tolerance(out.precision)
    return {"output": out.label, "kind": out.kind, "name": out.name, "format": out.format,
            "describe": out.describe(), "recipe": out.recipe(), "spec_hash": step.hash,
            "spec_parts": step.parts, **fp, "device": device.get("device"),
            "device_id": device.get("device_id"), "precision": out.precision,
            "tolerance": tol, "source": source, "brdfgen_version": __version__,
            "local": {**local_state(out.path), "seconds": round(seconds, 3),
                      **(extra or {})}}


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
    """
    scene = plan.scene
    with _scene_lock(scene):
        return _bake_scene(plan, device, chunk_bytes, memory_limit, progress, resume, client,
                           report)


@contextlib.contextmanager
def _scene_lock(scene: Scene):
    """Hold an exclusive flock on the scene file while baking it: a second ``brdfgen bake``
    of the same scene would race for the manifest, so it is refused (no lock file is
    left behind: the lock is on the scene file's own descriptor)."""
    with open(scene.path, "rb") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SceneError(scene.file, None, "another brdfgen bake of this scene is "
                             "running (it holds a lock on the scene file)") from None
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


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
            report(f"{s.output.label}: {scene.show(s.output.path)} skipped, {s.reason}")
    bakes = [s for s in plan.steps if s.action == "bake"]
    copies = [s for s in plan.steps if s.action == "copy"]
    rt = ident = None
    if bakes:
        rt = get_runtime(device)
        ident = runtime_identity(rt)
        # a device without fp64 is refused before any work
        check_precisions(rt, [s.output for s in bakes], scene.file)
    writer.flush()
    luts = ModelLuts()

    def done(step: Step, seconds: float, dev: dict, fp: dict, extra: dict | None = None,
             detail: str = "") -> None:
        writer.put(scene.manifest_key(step.output.path),
                   _entry(step, fp, dev, "baked", seconds, extra))
        result.baked.append(step.output.label)
        report(f"{step.output.label}: {step.output.title} -> {scene.show(step.output.path)} "
               f"baked ({step.output.describe()}{detail}, {seconds:.1f} s); {step.reason}")

    if bakes and client is not None:
        result.workers = distributed.bake_steps(client, bakes, luts, device=device,
                                                budget=budget, progress=progress,
                                                resume=resume, on_done=done)
    else:
        for s in bakes:
            t = time.perf_counter()
            out = s.output
            if isinstance(out, TableOutput):
                bake = table_bake(out, device, luts, rt.name, resume=resume, budget=budget,
                                  progress=progress)
                r = bake.compute(rt, progress)
                detail = f", {r.cells} cells" + (f", resumed {r.resumed_cells}"
                                                 if r.resumed_cells else "")
                done(s, time.perf_counter() - t, ident, bake.fingerprint(),
                     {"resumed_cells": r.resumed_cells}, detail)
            else:
                write_lut(out, out.path, device, progress)
                done(s, time.perf_counter() - t, ident, fingerprint_file(out.path))
    for s in copies:
        _copy_step(s, scene, writer, result, report)
    writer.flush()
    result.seconds = time.perf_counter() - t0
    return result


def _copy_step(s: Step, scene: Scene, writer: _ManifestWriter, result: BakeReport,
               report) -> None:
    """Copy an output from its source (baked or up to date) and enter it in the manifest."""
    t = time.perf_counter()
    out, src = s.output, s.source
    copy_output(src.path, out.path, out.format,
                out.material if isinstance(out, TableOutput) else None)
    src_entry = writer.doc["outputs"].get(scene.manifest_key(src.path), {})
    fp = fingerprint_file(out.path)
    if src_entry.get("data_hash") and fp["data_hash"] != src_entry["data_hash"]:
        raise BrdfgenError(f"copy of {src.path} to {out.path} does not hash the same "
                           "(disk error?)")
    dev = {"device": src_entry.get("device"), "device_id": src_entry.get("device_id")}
    writer.put(scene.manifest_key(out.path),
               _entry(s, fp, dev, f"copied from {src.label} "
                      f"({scene.manifest_key(src.path)})", time.perf_counter() - t))
    result.copied.append(out.label)
    report(f"{out.label}: {out.title} -> {scene.show(out.path)} copied from {src.label} "
           f"(same content; {time.perf_counter() - t:.1f} s)")
