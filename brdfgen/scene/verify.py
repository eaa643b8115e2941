"""Stage 4: check what a manifest lists (:func:`verify_manifest`, ``brdfgen verify``).

Every output is rebuilt from its manifest recipe (:func:`output_from_recipe`), its file
re-read and its data hash compared; outputs are re-baked (through the jobs a bake uses,
:mod:`brdfgen.scene.jobs`) to locate a difference or, with ``rebake``, to compare a fresh
bake: exact where device and precision promise bit-identical output, within the entry's
tolerance otherwise (docs/design.md §6).
"""

from __future__ import annotations

import contextlib
import re
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from ..cl.runtime import get_runtime
from ..errors import InputError
from ..manifest import compare_datasets, compare_summaries
from ..material import Material
from ..options import ModelOptions
from ..tables.fingerprint import UnreadableOutput, fingerprint_existing, fingerprint_file, \
    read_existing, read_quietly
from ..tables.spec import table_spec
from .errors import SceneError, rekey
from .jobs import ModelLuts, device_identity, table_bake, write_lut, write_rgl
from .load import model_entry, resolve_lut
from .outputs import KINDS, LutOutput, RGLOutput, TableOutput
from .record import read_manifest

__all__ = ["verify_manifest", "VerifyResult", "output_from_recipe"]


@dataclass
class VerifyResult:
    """Per output (manifest key) whether it passed and the lines describing it."""

    ok: bool
    outputs: dict = field(default_factory=dict)


def output_from_recipe(entry: dict, path: Path, file: str):
    """A validated TableOutput / RGLOutput / LutOutput rebuilt from a manifest entry's
    recipe."""
    recipe = entry.get("recipe")
    key = entry.get("output", "outputs[?]")
    index = int(re.sub(r"\D", "", key) or 0)
    if not isinstance(recipe, dict) or recipe.get("kind") not in KINDS:
        raise SceneError(file, f"{key}.recipe", "missing or not a table/lut recipe")
    if recipe["kind"] == "lut":
        params = {k: v for k, v in recipe.items() if k not in ("kind", "lut", "format")}
        try:
            spec = resolve_lut(recipe["lut"], params)
        except InputError as exc:
            raise rekey(file, f"{key}.recipe", exc) from None
        return LutOutput(index, recipe["lut"], path, recipe.get("format", "exr"), params,
                         entry.get("tolerance"), spec)
    if recipe.get("format") == "rgl":
        return _rgl_from_recipe(recipe, entry, index, path, file, key)
    try:
        mat = dict(recipe["material"])
        name = mat.pop("name", "material")
        material = Material.from_dict(mat, name=name)
        options = ModelOptions.from_dict(recipe.get("options"))
        model, calibration = model_entry(file, recipe, f"{key}.recipe")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            spec = table_spec(material, recipe.get("resolution"),
                              recipe.get("parameterization", "rusinkiewicz"), options,
                              format=recipe["format"],
                              allow_inexact_fold=recipe.get("allow_inexact_fold", False),
                              verify=False)
    except (InputError, KeyError, TypeError) as exc:
        raise SceneError(file, f"{key}.recipe", f"cannot rebuild the output: {exc}") from None
    return TableOutput(index, material, spec, recipe["format"], path, options,
                       recipe.get("precision", "float32"),
                       recipe.get("parameterization", "rusinkiewicz"),
                       recipe.get("resolution"), recipe.get("allow_inexact_fold", False),
                       entry.get("tolerance"), model=model, calibration=calibration)


def _rgl_from_recipe(recipe, entry, index, path, file, key) -> RGLOutput:
    from ..adaptive.build import request_layout
    try:
        mat = dict(recipe["material"])
        name = mat.pop("name", "material")
        material = Material.from_dict(mat, name=name)
        options = ModelOptions.from_dict(recipe.get("options"))
        layout = request_layout(material, options, recipe.get("resolution"),
                                recipe.get("ndf", "auto"), recipe.get("reduction"))
        return RGLOutput(index, material, path, options, layout,
                         recipe.get("precision", "float64"), recipe.get("resolution"),
                         bool(recipe.get("spectral", False)),
                         recipe.get("wavelength_step", 5), recipe.get("ndf", "auto"),
                         recipe.get("reduction"), entry.get("tolerance"))
    except (InputError, KeyError, TypeError) as exc:
        raise SceneError(file, f"{key}.recipe", f"cannot rebuild the output: {exc}") from None


def _rebake(out, folder: Path, device, luts: ModelLuts, progress: bool) -> Path:
    """Bake ``out`` again into ``folder`` as ``<index>-<file name>``; returns the path."""
    path = folder / f"{out.index}-{out.path.name}"
    if isinstance(out, RGLOutput):
        write_rgl(out, path, device)
    elif isinstance(out, TableOutput):
        rt = get_runtime(device)
        table_bake(out, device, luts, rt.name, path=path, resume=False,
                   progress=progress).compute(rt, progress)
    else:
        write_lut(out, path, device)
    return path


def verify_manifest(manifest_path, *, rebake: bool = False, device=None, locate: bool = True,
                    rtol: float | None = None, atol: float | None = None,
                    progress: bool = True, keep=None, report=print) -> VerifyResult:
    """Check every output of a manifest; ``report`` gets readable lines.

    Each file present is re-read and its canonical data hash compared with the manifest's;
    on a mismatch the output is re-baked into a temporary folder (``locate``, or always
    with ``rebake``) to show where the file differs: the worst cell by axis coordinates and
    by how much.  With ``rebake`` every output is also baked again and compared with the
    manifest: bit-identical when the device (name, platform and driver versions) and
    precision are the recorded ones, else within the entry's tolerance (or
    ``rtol``/``atol``) against the file on disk when that still matches the manifest, or
    against the manifest's summary statistics when the file is gone (a CI job holding only
    the manifest).  ``keep``: folder for the re-baked files (default: a temporary folder,
    removed afterwards; InputError naming ``--keep`` when it is not a folder that can be
    made).  Outputs of one content hash are re-baked once.  A damaged file (whatever its
    reader raises) is reported as drift and the later outputs are still checked.  The
    journal of a bake that was killed is applied first (:mod:`brdfgen.scene.record`).
    """
    manifest_path = Path(manifest_path)
    if keep is not None:
        _check_keep(Path(keep))
    doc, _ = read_manifest(manifest_path, missing_ok=False)
    base = manifest_path.resolve().parent
    file = str(manifest_path)
    entries = sorted(doc["outputs"].items(),
                     key=lambda kv: int(re.sub(r"\D", "", kv[1].get("output", "")) or 0))
    outputs = {key: output_from_recipe(entry, base / key, file) for key, entry in entries}
    here = device_identity(device)["device_id"] if rebake else None
    result = VerifyResult(True)
    luts = ModelLuts()
    with contextlib.ExitStack() as stack:
        if keep is not None:
            folder = Path(keep)
            folder.mkdir(parents=True, exist_ok=True)
        else:
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(
                prefix="brdfgen-verify-")))
        rebaked: dict = {}

        def rebake_of(key):
            # outputs with one content hash are one re-bake, as they were one bake
            h = doc["outputs"][key].get("spec_hash") or key
            if h not in rebaked:
                rebaked[h] = _rebake(outputs[key], folder, device, luts, progress)
            return rebaked[h]

        for key, entry in entries:
            ok, lines = _verify_entry(entry, outputs[key], base / key, rebake, locate,
                                      here, rtol, atol, rebake_of, key)
            result.outputs[key] = (ok, lines)
            result.ok = result.ok and ok
            label = entry.get("output", "?")
            report(f"{'ok  ' if ok else 'FAIL'} {key} ({label}, {entry.get('name')}): "
                   f"{lines[0] if lines else ''}")
            for ln in lines[1:]:
                report(f"     {ln}")
    return result


def _check_keep(folder: Path) -> None:
    """InputError naming --keep unless ``folder`` is a folder or can be made one."""
    p = folder
    while not p.exists() and p != p.parent:
        p = p.parent
    if p.exists() and not p.is_dir():
        what = "is a file" if p == folder else f"lies under the file {p}"
        raise InputError("--keep", f"{folder} {what}, not a folder; give a folder for the "
                         "re-baked files")


def _verify_entry(entry, out, path, rebake, locate, here, rtol, atol, rebake_of, key):
    """(ok, lines) of one manifest entry (:func:`verify_manifest`)."""
    lines, ok = [], True
    tol = entry.get("tolerance") or {}
    r_tol = rtol if rtol is not None else tol.get("rtol", 0.0)
    a_tol = atol if atol is not None else tol.get("atol", 0.0)
    expected = entry.get("data_hash")
    on_disk = None
    if path.is_file():
        try:
            on_disk = fingerprint_existing(path)
        except UnreadableOutput as exc:
            ok = False
            lines.append(f"file changed on disk: unreadable ({exc})")
    elif not rebake:
        ok = False
        lines.append("file missing")
    disk_ok = on_disk is not None and on_disk["data_hash"] == expected
    if on_disk is not None and not disk_ok:
        ok = False
        lines.append(f"file's data hash {on_disk['data_hash'][:16]}… differs from the "
                     f"manifest's {str(expected)[:16]}…")
        if on_disk.get("summary") and entry.get("summary"):
            d = compare_summaries(entry["summary"], on_disk["summary"])
            if not d.ok:
                lines.append(d.message)
        if (locate or rebake) and on_disk["hash_of"] == "decoded data":
            ref = rebake_of(key)
            ref_fp = fingerprint_file(ref)
            same_ref = ref_fp["data_hash"] == expected
            d = compare_datasets(read_quietly(ref), read_existing(path),
                                 0.0 if same_ref else r_tol, 0.0 if same_ref else a_tol)
            what = "a re-bake (which reproduces the manifest)" if same_ref else \
                "a re-bake on this device (which itself differs from the manifest)"
            lines.append(f"against {what}: {d.message}")
    if rebake:
        new = rebake_of(key)
        new_fp = fingerprint_file(new)
        exact = here == entry.get("device_id") and out.precision == entry.get("precision")
        if new_fp["data_hash"] == expected:
            lines.append("re-bake bit-identical to the manifest")
        elif exact or new_fp["hash_of"] != "decoded data":
            ok = False
            why = "same device and precision: bit-identical output expected"
            if disk_ok:
                d = compare_datasets(read_existing(path), read_quietly(new))
                lines.append(f"re-bake differs ({why}): {d.message}")
            else:
                lines.append(f"re-bake's data hash {new_fp['data_hash'][:16]}… differs "
                             f"({why})")
                if new_fp.get("summary") and entry.get("summary"):
                    lines.append(compare_summaries(entry["summary"],
                                                   new_fp["summary"]).message)
        else:
            where = f"device {entry.get('device_id')!r} / {entry.get('precision')}"
            if disk_ok:
                d = compare_datasets(read_existing(path), read_quietly(new), r_tol, a_tol)
                lines.append(f"re-bake vs the file from {where}: {d.message}")
            else:
                d = compare_summaries(entry.get("summary") or {}, new_fp["summary"],
                                      r_tol, a_tol)
                lines.append(f"re-bake vs the manifest's statistics from {where} "
                             f"(file not at hand): {d.message}")
            ok = ok and d.ok
    elif disk_ok:
        lines.append(f"data hash {expected[:16]}… matches")
    return ok, lines
