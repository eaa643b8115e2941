"""Stage 1 of a scene bake: a TOML scene file → a validated :class:`Scene`.

:func:`load_scene` validates everything — TOML syntax (line and column), keys (the
nearest valid key suggested), types, ranges, NaN/∞, layer order, resolutions, the table
baker's chunk budget and memory estimate (:func:`brdfgen.tables.bake.check_request`),
output paths (inside the output folder, writable) — and raises :class:`SceneError` naming
the file and the key before anything is touched.  No OpenCL work happens here.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path

from .. import lut
from ..errors import InputError, did_you_mean
from ..io import formats
from ..io.atomic import TEMP_PREFIX, check_path
from ..material import Material
from ..options import ModelOptions
from ..tables.bake import DEFAULT_CHUNK_BYTES, FORMATS, IN_MEMORY_LIMIT, check_request
from ..tables.spec import PARAMETERIZATIONS, table_spec
from .errors import SceneError, rekey
from .outputs import KINDS, PRECISIONS, LutOutput, RGLOutput, TableOutput

__all__ = ["Scene", "load_scene", "plan_outputs", "read_scene", "default_manifest_path",
           "existing_ancestor", "resolve_lut", "lock_path", "check_manifest_path", "SCENE_KEYS",
           "TABLE_KEYS", "LUT_KEYS", "RGL_KEYS", "TABLE_FORMATS",
           "LUT_FORMATS", "TOLERANCE_KEYS"]

SCENE_KEYS = ("materials", "outputs")
TABLE_KEYS = ("material", "kind", "format", "resolution", "path", "parameterization",
              "precision", "options", "allow_inexact_fold", "tolerance", "model", "calibration")
LUT_KEYS = ("kind", "lut", "format", "resolution", "samples", "path", "tolerance")
#: Keys of a table output with ``format = "rgl"`` (an RGL .bsdf file; brdfgen.io.rgl).
RGL_KEYS = ("material", "kind", "format", "resolution", "path", "precision", "options",
            "spectral", "wavelength_step", "ndf", "reduction", "tolerance")
#: Formats of a table output: the dense tables' and the renderers' RGL .bsdf.
TABLE_FORMATS = FORMATS + ("rgl",)
#: Formats a LUT can be written in (brdfgen.io; MERL's layout holds tables only).
LUT_FORMATS = ("exr", "npy", "merl4d")
TOLERANCE_KEYS = ("rtol", "atol")


@dataclass
class Scene:
    """A validated scene: its file, output folder, materials and outputs in order."""

    file: str
    path: Path
    root: Path
    manifest_path: Path
    materials: dict
    outputs: list
    chunk_bytes: int = DEFAULT_CHUNK_BYTES
    memory_limit: int = IN_MEMORY_LIMIT

    def show(self, path) -> str:
        """A path as printed: relative to the scene's folder when inside it."""
        path = Path(path)
        with contextlib.suppress(ValueError):
            return path.relative_to(self.path.parent).as_posix()
        return str(path)

    def manifest_key(self, path) -> str:
        return Path(os.path.relpath(path, self.manifest_path.parent)).as_posix()


def default_manifest_path(scene_path) -> Path:
    """``<scene name>.manifest.json`` beside the scene file."""
    p = Path(scene_path).resolve()
    return p.with_name(p.stem + ".manifest.json")


def lock_path(scene_path) -> Path:
    """The lock file of a scene's bakes (brdfgen.scene.bake.scene_lock): ``.NAME.lock``
    beside the scene file ``NAME``."""
    p = Path(scene_path).resolve()
    return p.with_name(f".{p.name}.lock")


_TOML_POS = re.compile(r"\(at line (\d+), column (\d+)\)")


def read_scene(path) -> dict:
    """The parsed TOML of a scene file (SceneError naming the file and, for a syntax
    error, the line and column with the offending line quoted)."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SceneError(path, None, "scene file not found") from None
    except IsADirectoryError:
        raise SceneError(path, None, "is a folder, not a scene file") from None
    except UnicodeDecodeError as exc:
        raise SceneError(path, None, f"not UTF-8 text ({exc.reason} at byte {exc.start})") \
            from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        pos = _TOML_POS.search(msg)
        if not pos:
            raise SceneError(path, None, f"malformed TOML: {msg}") from None
        line, col = int(pos.group(1)), int(pos.group(2))
        lines = text.splitlines()
        quoted = ""
        if 1 <= line <= len(lines):
            quoted = f"\n    {lines[line - 1]}\n    {' ' * (col - 1)}^"
        raise SceneError(path, f"line {line}, column {col}",
                         f"malformed TOML: {_TOML_POS.sub('', msg).strip()}{quoted}") from None


# -- values --------------------------------------------------------------------------------

# one hint rule for scene files and materials alike (brdfgen.errors.did_you_mean)
_did_you_mean = did_you_mean


def _unknown(file, entry: dict, valid, where: str) -> None:
    for key in entry:
        if key not in valid:
            raise SceneError(file, f"{where}.{key}" if where else str(key),
                             f"unknown key{_did_you_mean(key, valid)}; valid keys: "
                             f"{', '.join(valid)}")


def _string(file, entry, key, where, required=True, choices=None):
    if key not in entry:
        if required:
            raise SceneError(file, f"{where}.{key}", "missing (required)" +
                             (f"; one of {', '.join(choices)}" if choices else ""))
        return None
    v = entry[key]
    if not isinstance(v, str) or not v:
        raise SceneError(file, f"{where}.{key}", f"expected a non-empty string, got {v!r}"
                         + (f"; one of {', '.join(choices)}" if choices else ""))
    if choices is not None and v not in choices:
        raise SceneError(file, f"{where}.{key}", f"{v!r} is not one of "
                         f"{', '.join(choices)}{_did_you_mean(v, choices)}")
    return v


def _tolerance(file, entry, where):
    if "tolerance" not in entry:
        return None
    tol = entry["tolerance"]
    key = f"{where}.tolerance"
    if not isinstance(tol, dict):
        raise SceneError(file, key, f"expected a table {{ rtol = …, atol = … }}, got {tol!r}")
    _unknown(file, tol, TOLERANCE_KEYS, key)
    out = {}
    for k in TOLERANCE_KEYS:
        v = tol.get(k, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise SceneError(file, f"{key}.{k}", f"expected a number >= 0, got {v!r}")
        if not math.isfinite(v) or v < 0:
            raise SceneError(file, f"{key}.{k}", f"must be finite and >= 0, got {v}")
        out[k] = float(v)
    return out


# -- paths ---------------------------------------------------------------------------------

def _is_within(path: Path, root: Path) -> bool:
    try:
        path.relative_to(root)
        return True
    except ValueError:
        return False


def existing_ancestor(path: Path) -> Path:
    """The nearest folder of ``path`` (or itself) that exists."""
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_writable(file, path: Path, key: str, what: str = "output") -> None:
    """Refuse an output path that cannot be written: a folder in its place, a file where
    a parent folder must go, a parent that is not writable or on a read-only file system."""
    if path.is_dir():
        raise SceneError(file, key, f"{path} is a folder; the {what} needs a file name")
    anc = existing_ancestor(path.parent)
    if not anc.is_dir():
        raise SceneError(file, key, f"cannot create {path.parent}: {anc} is a file, not a "
                         "folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise SceneError(file, key, f"{anc} is not writable (permission denied); cannot "
                         f"write the {what} {path}")
    with contextlib.suppress(OSError):
        if os.statvfs(anc).f_flag & os.ST_RDONLY:
            raise SceneError(file, key, f"{anc} is on a read-only file system; cannot "
                             f"write the {what} {path}")


def _output_path(file, rel: str, fmt: str, root: Path, allow_outside: bool,
                 where: str) -> Path:
    """The resolved path of an output: a file name (with the format's extension) inside
    the output folder unless ``allow_outside``, in a writable place."""
    key = f"{where}.path"
    try:
        check_path(rel, key)
    except InputError as exc:
        raise rekey(file, None, exc) from None
    p = Path(rel)
    if rel.endswith(("/", os.sep)) or p.name in ("", ".", ".."):
        raise SceneError(file, key, f"{rel!r} names a folder; give a file name")
    if p.is_absolute() and not allow_outside:
        raise SceneError(file, key, f"{rel!r} is an absolute path; outputs go inside the "
                         f"output folder {root} (give a path relative to it, or pass "
                         "--out-dir DIR / --allow-outside)")
    full = p if p.is_absolute() else root / p
    lexical = Path(os.path.abspath(full))
    real = full.resolve()
    if not allow_outside and not (_is_within(lexical, root) and _is_within(real, root)):
        raise SceneError(file, key, f"{rel!r} resolves to {real}, outside the output folder "
                         f"{root}; keep outputs inside it (or pass --out-dir DIR / "
                         "--allow-outside)")
    module = formats().get(fmt)
    exts = tuple(getattr(module, "EXTENSIONS", ())) if module is not None else ()
    if exts and not rel.lower().endswith(exts):
        raise SceneError(file, key, f"{rel!r} does not end in the {fmt} extension "
                         f"({', '.join(exts)}); brdfgen.io reads files by it")
    _check_writable(file, real, key)
    return real


# -- entries -------------------------------------------------------------------------------

def _materials(file, doc) -> dict:
    mats = doc.get("materials", {})
    if not isinstance(mats, dict):
        raise SceneError(file, "materials", "must be tables [materials.NAME] with a layers "
                         f"list, got {type(mats).__name__}")
    out = {}
    for name, d in mats.items():
        try:
            out[name] = Material.from_dict(d, name=name)
        except InputError as exc:
            raise rekey(file, "materials", exc) from None
    return out


def _material_of(file, materials, entry, where):
    name = _string(file, entry, "material", where)
    if name not in materials:
        have = ", ".join(materials) or "none"
        raise SceneError(file, f"{where}.material", f"no material {name!r} in the scene"
                         f"{_did_you_mean(name, materials)} (it has: {have})")
    return materials[name]


def _table_output(file, materials, entry, i, root, allow_outside, chunk_bytes, memory_limit):
    where = f"outputs[{i}]"
    if entry.get("format") == "rgl":
        return _rgl_output(file, materials, entry, i, root, allow_outside, memory_limit)
    _unknown(file, entry, TABLE_KEYS, where)
    material = _material_of(file, materials, entry, where)
    fmt = _string(file, entry, "format", where, choices=TABLE_FORMATS)
    rel = _string(file, entry, "path", where)
    param = _string(file, entry, "parameterization", where, required=False,
                    choices=PARAMETERIZATIONS) or "rusinkiewicz"
    precision = _string(file, entry, "precision", where, required=False,
                        choices=PRECISIONS) or "float32"
    opts = entry.get("options", {})
    if not isinstance(opts, dict):
        raise SceneError(file, f"{where}.options", f"expected a table of model options "
                         f"(energy, s_mode, cosine, exact_top), got {opts!r}")
    inexact = entry.get("allow_inexact_fold", False)
    if not isinstance(inexact, bool):
        raise SceneError(file, f"{where}.allow_inexact_fold", f"expected true or false, got "
                         f"{inexact!r}")
    resolution = entry.get("resolution")
    if resolution is not None and not isinstance(resolution, list):
        raise SceneError(file, f"{where}.resolution", f"expected a list of sample counts, "
                         f"got {resolution!r}")
    tolerance = _tolerance(file, entry, where)
    model, calibration = model_entry(file, entry, where)
    try:
        # no options: the model's own defaults (the calibrated model corrects its base)
        from ..calibrated import base_options
        options = base_options(opts if "options" in entry else None, model)
        with warnings.catch_warnings():
            # allow_inexact_fold warns here and again when the table is baked
            warnings.simplefilter("ignore")
            spec = table_spec(material, resolution, param, options, format=fmt,
                              allow_inexact_fold=inexact, verify=False)
        plan = check_request(material, spec, fmt, options, precision, chunk_bytes,
                             memory_limit)
    except InputError as exc:
        raise rekey(file, where, exc) from None
    path = _output_path(file, rel, fmt, root, allow_outside, where)
    return TableOutput(i, material, spec, fmt, path, options, precision, param,
                       list(resolution) if resolution is not None else None, inexact,
                       tolerance, plan, (chunk_bytes, memory_limit), model, calibration)


def model_entry(file, entry, where):
    """(model, CalibrationSettings or None) of a table output (or of its manifest
    recipe): ``model`` (default "analytic") and, for the calibrated model, its
    ``calibration`` table of settings (docs/calibrated.md)."""
    from ..calibrated import MODELS, CalibrationSettings
    model = _string(file, entry, "model", where, required=False, choices=MODELS) or "analytic"
    cal = entry.get("calibration")
    if model == "analytic":
        if cal is not None:
            raise SceneError(file, f"{where}.calibration", "only model = 'calibrated' takes "
                             "calibration settings")
        return model, None
    if cal is not None and not isinstance(cal, dict):
        raise SceneError(file, f"{where}.calibration", f"expected a table of calibration "
                         f"settings (samples, nodes, bins, seed), got {cal!r}")
    try:
        return model, CalibrationSettings.from_dict(cal or {})
    except InputError as exc:
        raise rekey(file, where, exc) from None


def _rgl_output(file, materials, entry, i, root, allow_outside, memory_limit):
    """A table output with ``format = "rgl"``: an RGL ``.bsdf`` file of the material
    (:class:`RGLOutput`; keys :data:`RGL_KEYS`)."""
    from ..adaptive.build import request_layout
    from ..adaptive.ndf import NDF_METHODS
    where = f"outputs[{i}]"
    _unknown(file, entry, RGL_KEYS, where)
    material = _material_of(file, materials, entry, where)
    rel = _string(file, entry, "path", where)
    precision = _string(file, entry, "precision", where, required=False,
                        choices=PRECISIONS) or "float64"
    ndf = _string(file, entry, "ndf", where, required=False,
                  choices=("auto",) + NDF_METHODS) or "auto"
    opts = entry.get("options", {})
    if not isinstance(opts, dict):
        raise SceneError(file, f"{where}.options", f"expected a table of model options "
                         f"(energy, s_mode, cosine, exact_top), got {opts!r}")
    spectral = entry.get("spectral", False)
    if not isinstance(spectral, bool):
        raise SceneError(file, f"{where}.spectral", f"expected true or false, got "
                         f"{spectral!r}")
    step = entry.get("wavelength_step", 5)
    reduction = entry.get("reduction")
    for key, v in (("wavelength_step", step), ("reduction", reduction)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int)):
            raise SceneError(file, f"{where}.{key}", f"expected an integer, got {v!r}")
    resolution = entry.get("resolution")
    if resolution is not None and not isinstance(resolution, list):
        raise SceneError(file, f"{where}.resolution", "expected a list of sample counts "
                         f"[theta_i, phi_i, grid], got {resolution!r}")
    tolerance = _tolerance(file, entry, where)
    try:
        options = ModelOptions.from_dict(opts)
        if spectral:
            from ..spectral_recovery import recovery_wavelengths
            recovery_wavelengths(step)          # InputError naming wavelength_step
        layout = request_layout(material, options, resolution, ndf, reduction)
    except InputError as exc:
        raise rekey(file, where, exc) from None
    out = RGLOutput(i, material, None, options, layout, precision,
                    list(resolution) if resolution is not None else None, spectral, step,
                    ndf, reduction, tolerance)
    need = out.memory_bytes()
    if need > memory_limit:
        raise SceneError(file, f"{where}.resolution", f"an RGL file of {out.describe()} "
                         f"needs about {need / 1e9:.2f} GB in memory while it is made, over "
                         f"the {memory_limit / 1e9:.2f} GB limit; lower the resolution or "
                         "raise --memory-limit-mb")
    out.path = _output_path(file, rel, "rgl", root, allow_outside, where)
    return out


def _lut_output(file, entry, i, root, allow_outside):
    where = f"outputs[{i}]"
    name = _string(file, entry, "lut", where)
    if name not in lut.LUTS:
        raise SceneError(file, f"{where}.lut", f"{name!r} is not a LUT"
                         f"{_did_you_mean(name, lut.LUTS)}; one of {', '.join(lut.LUTS)}")
    switches = tuple(lut.LUTS[name].switches or {})
    _unknown(file, entry, LUT_KEYS + switches, where)
    rel = _string(file, entry, "path", where)
    fmt = _string(file, entry, "format", where, required=False, choices=LUT_FORMATS) or "exr"
    tolerance = _tolerance(file, entry, where)
    params = {k: v for k, v in entry.items()
              if k not in ("kind", "lut", "path", "format", "tolerance")}
    try:
        spec = resolve_lut(name, params)
    except InputError as exc:
        raise rekey(file, where, exc) from None
    path = _output_path(file, rel, fmt, root, allow_outside, where)
    return LutOutput(i, name, path, fmt, params, tolerance, spec)


def resolve_lut(name: str, params: dict):
    """The concrete ``brdfgen.lut.LUTSpec`` of catalogue LUT ``name`` for a request's
    ``params`` (resolution, samples and that LUT's switches); InputError naming the key."""
    switches = tuple(getattr(lut.LUTS.get(name), "switches", None) or {})
    return lut.resolve(name, params.get("resolution"), params.get("samples"),
                       **{k: v for k, v in params.items() if k in switches})


def load_scene(path, *, out_dir=None, allow_outside: bool = False, manifest=None,
               chunk_bytes: int = DEFAULT_CHUNK_BYTES,
               memory_limit: int = IN_MEMORY_LIMIT) -> Scene:
    """Read and validate a whole scene file; nothing is baked or written.

    out_dir: folder that relative output paths start from and must stay in (default: the
    scene file's folder).  allow_outside: accept absolute paths and paths that leave it.
    manifest: manifest path (default :func:`default_manifest_path`).  chunk_bytes,
    memory_limit: the table baker's chunk budget and the in-memory limit (bytes) that
    outputs are checked against.  Raises :class:`SceneError`.
    """
    file = str(path)
    path = Path(path)
    doc = read_scene(path)
    _unknown(file, doc, SCENE_KEYS, "")
    materials = _materials(file, doc)
    outputs = doc.get("outputs")
    if outputs is None:
        raise SceneError(file, "outputs", f"{path.name} lists no [[outputs]]")
    if not isinstance(outputs, list) or not all(isinstance(e, dict) for e in outputs):
        raise SceneError(file, "outputs", "must be an array of tables ([[outputs]] entries)")
    if out_dir is not None:
        root = Path(out_dir).resolve()
        if root.exists() and not root.is_dir():
            raise SceneError(file, "--out-dir", f"{root} is a file, not a folder")
    else:
        root = path.resolve().parent
    plan, seen = [], {}
    for i, entry in enumerate(outputs):
        kind = _string(file, entry, "kind", f"outputs[{i}]", choices=KINDS)
        if kind == "table":
            out = _table_output(file, materials, entry, i, root, allow_outside, chunk_bytes,
                                memory_limit)
        else:
            out = _lut_output(file, entry, i, root, allow_outside)
        if out.path in seen:
            raise SceneError(file, f"outputs[{i}].path", f"{out.path} is also the path of "
                             f"outputs[{seen[out.path]}]")
        seen[out.path] = i
        plan.append(out)
    manifest_path = Path(manifest).resolve() if manifest is not None else \
        default_manifest_path(path)
    key = "--manifest" if manifest is not None else "manifest"
    check_manifest_path(file, manifest_path, path.resolve(), seen, key)
    _check_writable(file, manifest_path, key, what="manifest")
    return Scene(file, path.resolve(), root, manifest_path, materials, plan, chunk_bytes,
                 memory_limit)


#: Endings of the names of files brdfgen owns other than outputs: sidecars' JSON is
#: checked against the outputs (and the files beside it), these never name a manifest.
_OWNED_SUFFIXES = (".journal", ".lock", ".part", ".toml")


def check_manifest_path(file, manifest_path: Path, scene_path: Path, outputs: dict,
                        key: str = "--manifest") -> None:
    """Refuse (SceneError naming ``key``) a manifest path that is not the manifest's to
    take: the scene itself, an output (``outputs``: path -> index) or an output's
    sidecar, a file brdfgen owns (a temporary, journal or lock file; a scene; a file of a
    brdfgen.io format, by its extension or its content; the sidecar of such a file), so
    that writing the manifest can never replace one of them."""
    name = manifest_path.name

    def refuse(what: str):
        raise SceneError(file, key, f"{manifest_path} is {what}; the manifest must be a "
                         "file of its own (e.g. SCENE.manifest.json beside the scene)")

    if manifest_path == scene_path:
        refuse("the scene file itself")
    if manifest_path in outputs:
        refuse(f"the path of outputs[{outputs[manifest_path]}]")
    for out, i in outputs.items():
        if manifest_path == Path(str(out) + ".json"):
            refuse(f"the sidecar of outputs[{i}] ({out.name})")
    if manifest_path == lock_path(scene_path):
        refuse("the scene's lock file")
    if name.startswith(TEMP_PREFIX):
        refuse(f"named like brdfgen's temporary files ({TEMP_PREFIX}*)")
    exts = [e for m in formats().values() for e in getattr(m, "EXTENSIONS", ())]
    lower = name.lower()
    for ext in exts + list(_OWNED_SUFFIXES):
        if lower.endswith(ext):
            refuse(f"named like a file brdfgen reads or writes (*{ext})")
    if lower.endswith(".json"):
        data_file = manifest_path.with_name(name[:-len(".json")])
        if data_file.is_file() and _is_brdfgen_file(data_file):
            refuse(f"the sidecar of {data_file.name}")
    if manifest_path.is_file() and _is_brdfgen_file(manifest_path):
        refuse("a table or LUT file")


def _is_brdfgen_file(path: Path) -> bool:
    """Whether ``path`` is a file of a brdfgen.io format (by extension or content)."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
    except OSError:
        return False
    for module in formats().values():
        sniff = getattr(module, "sniff", None)
        if (sniff is not None and sniff(head)) or path.name.lower().endswith(
                tuple(getattr(module, "EXTENSIONS", ()))):
            return True
    return False


def plan_outputs(scene_path, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 memory_limit: int = IN_MEMORY_LIMIT, **kwargs) -> list:
    """Every ``[[outputs]]`` entry of the scene, validated (:func:`load_scene`)."""
    return load_scene(scene_path, chunk_bytes=chunk_bytes, memory_limit=memory_limit,
                      **kwargs).outputs
