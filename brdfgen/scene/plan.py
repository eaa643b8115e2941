"""Stage 2 of a scene bake: which outputs to bake, copy or skip, and why (:func:`plan_bake`).

Every output gets a content hash (:mod:`brdfgen.scene.outputs`); outputs with equal
hashes are one bake, the others are copied from it.  An output whose hash matches its
manifest entry and whose file is readable (and unchanged since, by size and mtime, or
else by its data hash) is skipped; a damaged one (any error its reader raises,
:func:`brdfgen.tables.fingerprint.read_existing`) is "changed on disk" and baked again.
Tables in the ``fgd`` / ``fgd_tir`` energy modes depend on the model's FGD/TIR LUTs,
computed once per run for all of them.  The free disk space is checked against the
outputs to write, and each bake's time is estimated (:func:`estimated_seconds`).  No
kernel work happens here.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from .. import estimate
from ..errors import InputError
from ..manifest import MANIFEST_VERSION
from ..tables.fingerprint import UnreadableOutput, fingerprint_existing, readable_by_io, \
    readable_shape
from .errors import SceneError
from .load import Scene, existing_ancestor
from .outputs import RGLOutput, TableOutput, content_hash, content_parts
from .record import read_manifest

__all__ = ["Step", "Plan", "plan_bake", "format_plan", "local_state", "format_size",
           "estimated_seconds", "calibration_seconds", "format_seconds"]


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
    #: a journal of a killed bake was found (and applied to ``manifest``)
    journal: bool = False

    def count(self, action: str) -> int:
        return sum(s.action == action for s in self.steps)


def _load_existing_manifest(scene: Scene, force: bool) -> tuple[dict, bool]:
    """(the manifest with a killed bake's journal applied, whether a journal was there)."""
    fresh = {"brdfgen_manifest": MANIFEST_VERSION, "outputs": {}}
    try:
        return read_manifest(scene.manifest_path)
    except InputError as exc:
        if force:
            return fresh, False
        raise SceneError(scene.manifest_path, None, f"{str(exc).split(': ', 1)[-1]}; move it "
                         "away or pass --force to rebuild it") from None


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
            # the one read of an existing output: a damaged file is "changed on disk"
            shape = list(readable_shape(path))
            if entry.get("shape") is not None and shape != entry["shape"]:
                return False, f"file on disk has shape {shape}, the manifest " \
                              f"{entry['shape']}", None
        if now["size"] == local.get("size") and now["mtime_ns"] == local.get("mtime_ns"):
            return True, f"up to date (content hash {h[:12]} matches the manifest, file " \
                         "readable)", None
        fp = fingerprint_existing(path)
    except UnreadableOutput as exc:
        return False, f"changed on disk: file unreadable ({exc})", None
    except OSError as exc:
        return False, f"changed on disk: file unreadable ({exc.strerror or exc})", None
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
    manifest, journal = _load_existing_manifest(scene, force)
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
    plan = Plan(scene, ordered, manifest, model_luts, force, journal)
    if check_disk:
        _check_disk(plan)
    return plan


def format_size(n: float) -> str:
    """Bytes as printed (:func:`brdfgen.estimate.format_bytes`: B … PiB, one decimal)."""
    return estimate.format_bytes(n)


def estimated_seconds(out) -> float:
    """About how long baking ``out`` takes on the reference machine: the spec-level
    estimates (brdfgen.tables.bake.estimate_table_bake for a table -- its evaluation path,
    interfaces, precision, bytes at the disk's rate -- and LUTSpec.estimate for a LUT, its
    exact quadrature nodes; rate constants TABLE_RATES / LUT_RATES).  A guide for the
    plan (a factor of ~2 on other machines of that class), not a limit."""
    if isinstance(out, RGLOutput):
        return out.estimated_seconds()
    if isinstance(out, TableOutput):
        from ..tables.bake import estimate_table_bake
        return estimate_table_bake(out.material, out.spec, out.options, out.precision).seconds
    return out.spec.estimate().seconds if out.spec is not None else 0.0


def calibration_seconds(out) -> float:
    """About how long the calibration of a calibrated table output takes when it is not
    cached yet (brdfgen.calibrated.settings.SECONDS_PER_WALK); 0 for any other output."""
    if not isinstance(out, TableOutput) or out.model != "calibrated":
        return 0.0
    return out.calibration.estimated_seconds(out.material.is_isotropic)


def _calibration_key(out) -> tuple:
    """What makes two outputs share one calibration (computed once, then cached)."""
    return (out.material.canonical_json(), out.calibration, out.options)


def format_seconds(s: float) -> str:
    """A duration as the plan prints it: "under 0.1 s", else
    :func:`brdfgen.estimate.format_seconds` ("0.4 s", "12 s", "3.5 min", "2.1 h",
    "4.0 days")."""
    return "under 0.1 s" if s < 0.1 else estimate.format_seconds(s)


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
                sized = isinstance(out, (TableOutput, RGLOutput))
                key = f"{out.label}.resolution" if sized else f"{out.label}.path"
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
            cal = calibration_seconds(out)
            if cal:
                extra += f"; calibration about {format_seconds(cal)} unless cached"
            lines.append(f"{head}: bake ({s.reason}); {what}, about "
                         f"{format_size(out.estimated_bytes())} and "
                         f"{format_seconds(estimated_seconds(out))}{extra}")
        elif s.action == "copy":
            src = s.source
            same = f"material identical to {src.name!r}, same spec" if isinstance(
                out, (TableOutput, RGLOutput)) and src.name != out.name else "same content"
            lines.append(f"{head}: copy from {src.label} ({s.reason}; {same}); no kernel work")
        else:
            lines.append(f"{head}: skip, {s.reason}")
    for name, labels in plan.model_luts.items():
        lines.append(f"model LUT {name}: computed once, in memory, for {', '.join(labels)}")
    bakes = [s.output for s in plan.steps if s.action == "bake"]
    # each distinct calibration once: the outputs after the first find it cached
    calibrations = {_calibration_key(o): calibration_seconds(o) for o in bakes
                    if calibration_seconds(o)}
    total = sum(estimated_seconds(o) for o in bakes) + sum(calibrations.values())
    lines.append(f"plan: {plan.count('bake')} to bake, {plan.count('copy')} to copy, "
                 f"{plan.count('skip')} up to date"
                 + (f" (about {format_seconds(total)})" if plan.count("bake") else "")
                 + f"; manifest {scene.show(scene.manifest_path)}")
    return lines
