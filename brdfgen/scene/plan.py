"""Stage 2 of a scene bake: which outputs to bake, copy or skip, and why (:func:`plan_bake`).

Every output gets a content hash (:mod:`brdfgen.scene.outputs`); outputs with equal
hashes are one bake, the others are copied from it.  An output whose hash matches its
manifest entry and whose file is readable (and unchanged since, by size and mtime, or
else by its data hash) is skipped.  Tables in the ``fgd`` / ``fgd_tir`` energy modes
depend on the model's FGD/TIR LUTs, computed once per run for all of them.  The free
disk space is checked against the outputs to write.  No kernel work happens here.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..io import merl4d
from ..manifest import MANIFEST_VERSION, load_manifest
from ..tables.fingerprint import fingerprint_file, read_quietly, readable_by_io
from .errors import SceneError
from .load import Scene, existing_ancestor
from .outputs import TableOutput, content_hash, content_parts

__all__ = ["Step", "Plan", "plan_bake", "format_plan", "local_state", "format_size"]


@dataclass
class Step:
    """What happens to one output: ``action`` "bake", "copy" (from ``source``, an output
    with the same content) or "skip" (up to date), and why."""

    output: object
    action: str
    reason: str
    hash: str
    parts: dict
    source: object | None = None
    refresh: dict | None = None

    @property
    def needs(self) -> tuple:
        out = self.output
        return out.options.luts_for(out.material) if isinstance(out, TableOutput) and \
            self.action == "bake" else ()


@dataclass
class Plan:
    """The steps of a bake in scene order, the manifest it starts from, and the model
    LUTs the tables to bake depend on (name -> labels of the outputs needing it)."""

    scene: Scene
    steps: list
    manifest: dict
    model_luts: dict
    force: bool = False

    def count(self, action: str) -> int:
        return sum(s.action == action for s in self.steps)


def _load_existing_manifest(scene: Scene, force: bool) -> dict:
    fresh = {"brdfgen_manifest": MANIFEST_VERSION, "outputs": {}}
    if not scene.manifest_path.exists():
        return fresh
    try:
        return load_manifest(scene.manifest_path)
    except InputError as exc:
        if force:
            return fresh
        raise SceneError(scene.manifest_path, None, f"{str(exc).split(': ', 1)[-1]}; move it "
                         "away or pass --force to rebuild it") from None


def _open_for_check(path: Path):
    """The file opened as the skip check needs it: fully decoded, except merl4d, which is
    memory-mapped (its header parsed and its size checked against it — what "readable"
    means for a streamed table that may be gigabytes)."""
    with open(path, "rb") as f:
        head = f.read(16)
    if merl4d.sniff(head):
        return merl4d.read(path, mmap=True)
    return read_quietly(path)


def local_state(path: Path) -> dict:
    """{size, mtime_ns} of a file: what the skip check compares before re-hashing."""
    st = path.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _disk_state(out, entry, h: str, parts: dict):
    """(up to date?, reason, refreshed local state or None) of one output."""
    path = out.path
    if entry is None:
        if path.exists():
            return False, "not in the manifest (the file on disk is not trusted)", None
        return False, "not baked yet", None
    if entry.get("spec_hash") != h:
        old = entry.get("spec_parts") or {}
        changed = [k for k, v in parts.items() if old.get(k) != v]
        return False, "changed since the last bake: " + (", ".join(changed) or "content"), None
    if not path.is_file():
        return False, "file missing", None
    local = entry.get("local") or {}
    try:
        now = local_state(path)
        if readable_by_io(path):
            ds = _open_for_check(path)
            if entry.get("shape") is not None and list(ds.data.shape) != entry["shape"]:
                return False, f"file on disk has shape {list(ds.data.shape)}, the manifest " \
                              f"{entry['shape']}", None
        if now["size"] == local.get("size") and now["mtime_ns"] == local.get("mtime_ns"):
            return True, f"up to date (content hash {h[:12]} matches the manifest, file " \
                         "readable)", None
        fp = fingerprint_file(path)
    except (InputError, OSError, ValueError, UserWarning) as exc:
        return False, f"file unreadable ({exc})", None
    if fp["data_hash"] == entry.get("data_hash"):
        return True, f"up to date (content hash {h[:12]} matches; file touched, data " \
                     "unchanged)", now
    return False, "file on disk differs from the manifest (data hash)", None


def plan_bake(scene: Scene, *, force: bool = False, check_disk: bool = True) -> Plan:
    """The steps that bring the scene's outputs up to date (module docstring).

    force: bake every output again (identical ones are still baked once and copied).
    check_disk: refuse (SceneError) when the files to write would not fit on disk.
    No kernel work; reads the manifest and the existing outputs' headers.
    """
    manifest = _load_existing_manifest(scene, force)
    entries = manifest.get("outputs", {})
    info = []
    for out in scene.outputs:
        parts = content_parts(out)
        h = content_hash(parts)
        entry = entries.get(scene.manifest_key(out.path))
        if force:
            ok, reason, refresh = False, "--force", None
        else:
            ok, reason, refresh = _disk_state(out, entry, h, parts)
        info.append((out, parts, h, ok, reason, refresh))
    groups: dict = {}
    for item in info:
        groups.setdefault(item[2], []).append(item)
    steps = {}
    for h, members in groups.items():
        fresh = [m for m in members if m[3]]
        source = fresh[0][0] if fresh else None
        for out, parts, _, ok, reason, refresh in members:
            if ok:
                steps[out.index] = Step(out, "skip", reason, h, parts, refresh=refresh)
            elif source is None:
                source = out
                steps[out.index] = Step(out, "bake", reason, h, parts)
            else:
                steps[out.index] = Step(out, "copy", reason, h, parts, source=source)
    ordered = [steps[o.index] for o in scene.outputs]
    model_luts: dict = {}
    for s in ordered:
        for name in s.needs:
            model_luts.setdefault(name, []).append(s.output.label)
    plan = Plan(scene, ordered, manifest, model_luts, force)
    if check_disk:
        _check_disk(plan)
    return plan


def format_size(n: float) -> str:
    """Bytes as printed: B, KiB, MiB, GiB or TiB with one decimal."""
    for scale, unit in ((1 << 40, "TiB"), (1 << 30, "GiB"), (1 << 20, "MiB"), (1 << 10, "KiB")):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} B"


def _free_bytes(path: Path) -> int:
    """Free bytes for an unprivileged writer on the file system holding ``path``."""
    return shutil.disk_usage(path).free


def _check_disk(plan: Plan) -> None:
    scene = plan.scene
    by_fs: dict = {}
    for s in plan.steps:
        if s.action == "skip":
            continue
        anc = existing_ancestor(s.output.path.parent)
        fs = by_fs.setdefault(os.stat(anc).st_dev, {"anchor": anc, "total": 0, "items": []})
        n = s.output.estimated_bytes()
        fs["total"] += n
        fs["items"].append((n, s.output))
    for fs in by_fs.values():
        free = _free_bytes(fs["anchor"])
        for n, out in sorted(fs["items"], key=lambda t: -t[0]):
            if n > free:
                key = f"{out.label}.resolution" if isinstance(out, TableOutput) else \
                    f"{out.label}.path"
                what = out.describe()
                raise SceneError(scene.file, key, f"the output {scene.show(out.path)} ({what}) "
                                 f"would take about {format_size(n)} on disk, more than the "
                                 f"{format_size(free)} free on the file system of "
                                 f"{fs['anchor']}; lower the resolution or free space")
        if fs["total"] > free:
            biggest = ", ".join(f"{o.label} {format_size(n)}" for n, o in
                                sorted(fs["items"], key=lambda t: -t[0])[:3])
            raise SceneError(scene.file, "outputs", f"the outputs to bake would take about "
                             f"{format_size(fs['total'])} together ({biggest}, …), more than "
                             f"the {format_size(free)} free on the file system of "
                             f"{fs['anchor']}")


def format_plan(plan: Plan) -> list:
    """The lines ``brdfgen bake --dry-run`` prints: one per output (action and reason),
    one per model LUT dependency, and a total."""
    scene = plan.scene
    lines = []
    for s in plan.steps:
        out = s.output
        head = f"{out.label} {out.title} -> {scene.show(out.path)}"
        what = out.describe()
        if s.action == "bake":
            extra = f"; needs model LUT {', '.join(s.needs)}" if s.needs else ""
            lines.append(f"{head}: bake ({s.reason}); {what}, about "
                         f"{format_size(out.estimated_bytes())}{extra}")
        elif s.action == "copy":
            src = s.source
            same = f"material identical to {src.name!r}, same spec" if isinstance(
                out, TableOutput) and src.name != out.name else "same content"
            lines.append(f"{head}: copy from {src.label} ({s.reason}; {same}); no kernel work")
        else:
            lines.append(f"{head}: skip, {s.reason}")
    for name, labels in plan.model_luts.items():
        lines.append(f"model LUT {name}: computed once, in memory, for {', '.join(labels)}")
    lines.append(f"plan: {plan.count('bake')} to bake, {plan.count('copy')} to copy, "
                 f"{plan.count('skip')} up to date; manifest {scene.show(scene.manifest_path)}")
    return lines
