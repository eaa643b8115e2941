"""Scene files (DESIGN.md §5-7): the whole scene validated before any work, a dependency
graph of what to bake, selective and resumable baking, and the CI manifest.

A scene is a TOML file of ``[materials.NAME]`` tables and ``[[outputs]]`` entries::

    [[outputs]]
    material = "brushed_gold"        # a [materials.NAME] of the same file
    kind = "table"
    format = "merl4d"                # merl (isotropic, MERL's fixed layout) | merl4d | exr | npy
    resolution = [90, 180, 90, 180]  # optional; axes in the parameterisation's order
    path = "out/gold.brdf4d"         # relative to the scene file (or --out-dir)
    parameterization = "rusinkiewicz"  # optional: rusinkiewicz | spherical
    precision = "float32"            # optional: float32 | float64
    options = { cosine = "half" }    # optional ModelOptions
    model = "calibrated"             # optional: analytic (default) | calibrated
    calibration = { samples = 1048576, nodes = [10, 8] }   # optional: the calibrated model's
                                     # settings (docs/calibrated.md; defaults otherwise)
    allow_inexact_fold = false       # optional: write MERL for a non-reciprocal material
    tolerance = { rtol = 1e-3, atol = 1e-6 }   # optional: verify's tolerance across devices

LUT entries::

    [[outputs]]
    kind = "lut"
    lut = "dfg"                      # a brdfgen.lut.LUTS name (docs/luts.md)
    format = "exr"                   # optional: exr (default) | npy | merl4d
    resolution = [128, 128]          # optional; one size per axis
    samples = 16                     # optional: the quadrature order
    nov = "sqrt"                     # optional: that LUT's switches (LUTS[name].switches)
    path = "out/dfg.exr"

are resolved by ``brdfgen.lut.resolve`` at validation, baked by ``brdfgen.lut.bake_lut``
and written with ``brdfgen.io.write``; without brdfgen.lut they are refused.

Pipeline (``brdfgen bake SCENE``):

1. :func:`load_scene` validates everything — TOML syntax (line and column), keys (the
   nearest valid key suggested), types, ranges, NaN/∞, layer order, resolutions, memory
   estimates, output paths (inside the output folder, writable) — and raises
   :class:`SceneError` (an :class:`~brdfgen.errors.InputError` naming the file and the
   key) before anything is touched.  No OpenCL work happens here.
2. :func:`plan_bake` builds the graph: every output gets a *content hash* over what
   determines its data — the material's layers (and their packed numbers, so a changed
   conductor preset counts), the table spec, format, options, precision and code version
   (package version, :func:`brdfgen.cl.runtime.kernels_digest`, the lobe-cache size and,
   for LUT-driven energy modes, the LUT code).  Material names and descriptions are not
   part of it: outputs with equal hashes are one bake, the others are copied from it.  An
   output whose hash matches its manifest entry and whose file is readable (and unchanged
   since, by size and mtime, or else by its data hash) is skipped.  Tables in the ``fgd``
   / ``fgd_tir`` energy modes depend on the model's FGD/TIR LUTs, computed once per run
   for all of them.  The free disk space is checked against the outputs to write.
3. :func:`bake_scene` runs the plan, locally or over a Dask cluster
   (:mod:`brdfgen.distributed`), and rewrites the manifest atomically after every
   completed output.  Tables stream through :func:`brdfgen.tables.bake_table`, whose
   journal lets an interrupted bake resume from its completed chunks.

:func:`verify_manifest` (``brdfgen verify``) re-reads or re-bakes what a manifest lists
and compares it: exact where device and precision promise bit-identical output, within
the entry's tolerance otherwise.
"""

from __future__ import annotations

import contextlib
import difflib
import functools
import hashlib
import importlib
import importlib.util
import inspect
import json
import math
import os
import re
import shutil
import tempfile
import time
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from ._version import __version__
from .errors import BrdfgenError, InputError
from .material import Material
from .options import ModelOptions
from .tables.bake import DEFAULT_CHUNK_BYTES, FORMATS, IN_MEMORY_LIMIT, check_bake
from .tables.spec import PARAMETERIZATIONS, TableSpec, table_spec

__all__ = ["SceneError", "Scene", "TableOutput", "LutOutput", "Step", "Plan", "read_scene",
           "bake_lut_dataset", "copy_output", "fingerprint_file", "verified_spec",
           "load_scene", "plan_outputs", "plan_bake", "format_plan", "bake_scene",
           "content_parts", "verify_manifest", "VerifyResult", "default_manifest_path",
           "SCENE_KEYS", "TABLE_KEYS", "LUT_KEYS", "LUT_FORMATS"]

SCENE_KEYS = ("materials", "outputs")
TABLE_KEYS = ("material", "kind", "format", "resolution", "path", "parameterization",
              "precision", "options", "allow_inexact_fold", "tolerance", "model", "calibration")
LUT_KEYS = ("kind", "lut", "format", "resolution", "samples", "path", "tolerance")
#: Formats a LUT can be written in (brdfgen.io; MERL's layout holds tables only).
LUT_FORMATS = ("exr", "npy", "merl4d")
KINDS = ("table", "lut")
PRECISIONS = ("float32", "float64")
TOLERANCE_KEYS = ("rtol", "atol")
#: Slack added to a table's data size for its header / sidecar in the disk estimate.
_FILE_OVERHEAD = 256 << 10


# -- errors ------------------------------------------------------------------------------

class SceneError(InputError):
    """Bad scene input: ``file`` (as given), ``parameter`` (the dotted key, e.g.
    ``outputs[1].resolution``, or a line and column) and the message."""

    def __init__(self, file, parameter: str | None, message: str):
        self.file = str(file)
        super().__init__(parameter or "", message)
        self.args = (f"{self.file}: {parameter}: {message}" if parameter
                     else f"{self.file}: {message}",)

    def __str__(self) -> str:
        return self.args[0]


def _rekey(file, prefix: str | None, exc: InputError) -> SceneError:
    """An InputError from a lower layer (material, options, spec) as a SceneError whose
    key is prefixed with where it came from in the scene."""
    if isinstance(exc, SceneError):
        return exc
    text = str(exc)
    head = f"{exc.parameter}: "
    message = text[len(head):] if text.startswith(head) else text
    key = f"{prefix}.{exc.parameter}" if prefix else exc.parameter
    return SceneError(file, key, message)


# -- validated outputs ------------------------------------------------------------------

def _sha(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"))
                          .encode()).hexdigest()


@functools.lru_cache(maxsize=1)
def _lut_code_digest() -> str:
    """SHA-256 of the Python sources that compute LUTs (brdfgen/lut/ and the LUT
    quadrature of brdfgen/reference/): their data is not in kernels_digest()."""
    h = hashlib.sha256()
    roots = []
    spec = importlib.util.find_spec("brdfgen.lut")
    if spec is not None and spec.submodule_search_locations:
        roots += [Path(p) for p in spec.submodule_search_locations]
    elif spec is not None and spec.origin:
        roots.append(Path(spec.origin))
    ref = Path(__file__).resolve().parent / "reference"
    files = []
    for root in roots:
        files += sorted(root.rglob("*.py")) if root.is_dir() else [root]
    files += sorted(ref.glob("lut_*.py"))
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def code_identity(uses_luts: bool) -> dict:
    """What of the code determines baked values: package version, kernel sources, the
    tables' lobe-cache size and (``uses_luts``) the LUT code."""
    from .cl.runtime import kernels_digest
    from .model import TABLE_LOBE_CACHE_NODES
    ident = {"brdfgen": __version__, "kernels": kernels_digest(),
             "lobe_cache_nodes": TABLE_LOBE_CACHE_NODES}
    if uses_luts:
        ident["lut_code"] = _lut_code_digest()
    return ident


@dataclass
class TableOutput:
    """One validated table output.  ``spec`` is built from the request with the symmetry
    claims of the material (no device work); the bake re-derives it with the numerical
    symmetry check.  ``resolution`` is as written in the scene (None: the default)."""

    index: int
    material: Material
    spec: TableSpec
    format: str
    path: Path
    options: ModelOptions
    precision: str
    parameterization: str = "rusinkiewicz"
    resolution: list | None = None
    allow_inexact_fold: bool = False
    tolerance: dict | None = None
    model: str = "analytic"
    calibration: object = None      # CalibrationSettings of the calibrated model
    kind: str = field(default="table", init=False)

    @property
    def label(self) -> str:
        return f"outputs[{self.index}]"

    @property
    def name(self) -> str:
        return self.material.name

    @property
    def title(self) -> str:
        return self.material.name

    def recipe(self) -> dict:
        """Everything needed to bake this output again (stored in the manifest)."""
        return {"kind": "table", "material": {"name": self.material.name,
                                              **self.material.to_dict()},
                "format": self.format, "resolution": self.resolution,
                "parameterization": self.parameterization, "precision": self.precision,
                "options": self.options.to_dict(),
                "allow_inexact_fold": self.allow_inexact_fold, **self.model_recipe()}

    def model_recipe(self) -> dict:
        """The recipe's model entries: {} for the analytic model, else the model and the
        calibration settings."""
        if self.model == "analytic":
            return {}
        return {"model": self.model, "calibration": self.calibration.to_dict()}

    def describe(self) -> str:
        text = f"{self.format}, {self.spec.describe()}, {self.precision}"
        if self.model == "calibrated":
            text += f", calibrated ({self.calibration.describe()})"
        if self.spec.is_isotropic and self.resolution is not None and len(self.resolution) == 4:
            azimuth = "phi_h" if self.parameterization == "rusinkiewicz" else "phi_i"
            text += f" ({self.name} is isotropic: {azimuth} dropped)"
        return text

    def estimated_bytes(self) -> int:
        """Size of the file on disk, bytes (OpenEXR: uncompressed float32, an upper bound)."""
        from .io import merl
        if self.format == "merl":
            return merl.FILE_SIZE + _FILE_OVERHEAD
        item = 4 if self.format == "exr" or self.precision == "float32" else 8
        return self.spec.n_cells * len(self.spec.channels) * item + _FILE_OVERHEAD

    def memory_bytes(self, chunk_bytes: int) -> int:
        c = len(self.spec.channels)
        item = 4 if self.precision == "float32" else 8
        whole = self.spec.n_cells * c * (item + 8) if self.format == "exr" else 0
        return whole + chunk_bytes


@dataclass
class LutOutput:
    """One validated LUT output: ``brdfgen.lut.bake_lut(name, **params)`` written to
    ``path`` in ``format``.  ``spec``: the resolved ``brdfgen.lut.LUTSpec`` (None when the
    output was rebuilt without brdfgen.lut at hand)."""

    index: int
    name: str
    path: Path
    format: str = "exr"
    params: dict = field(default_factory=dict)
    tolerance: dict | None = None
    spec: object | None = None
    kind: str = field(default="lut", init=False)

    @property
    def label(self) -> str:
        return f"outputs[{self.index}]"

    @property
    def title(self) -> str:
        return f"LUT {self.name}"

    @property
    def precision(self) -> str:
        if self.spec is not None:
            return self.spec.precision
        return self.params.get("precision", "float64")

    def recipe(self) -> dict:
        return {"kind": "lut", "lut": self.name, "format": self.format, **self.params}

    def describe(self) -> str:
        if self.spec is not None:
            dims = "×".join(str(n) for n in self.spec.resolution)
            names = ", ".join(a.name for a in self.spec.axes)
            text = f"{self.format}, LUT {self.name} {dims} ({names}), {self.spec.samples} " \
                   f"samples, {self.spec.precision}"
        else:
            text = f"{self.format}, LUT {self.name}"
        extra = {k: v for k, v in self.params.items() if k not in ("resolution", "samples")}
        return text + (f" ({', '.join(f'{k}={v}' for k, v in sorted(extra.items()))})"
                       if extra else "")

    def estimated_bytes(self) -> int:
        if self.spec is not None:
            return math.prod(self.spec.shape) * 8 + _FILE_OVERHEAD
        return _FILE_OVERHEAD


def content_parts(out) -> dict:
    """The named parts of an output's content hash (which of them changed is what a
    re-bake reports as its reason)."""
    if isinstance(out, TableOutput):
        m = out.material
        parts = {"material": _sha({"layers": m.to_dict()["layers"],
                                   "packed": m.pack().tobytes().hex()}),
                 "spec": _sha({"spec": out.spec.to_json(), "format": out.format}),
                 "options": _sha(out.options.to_dict()),
                 "precision": out.precision,
                 "code": _sha(code_identity(bool(out.options.luts_for(out.material))))}
        if out.model != "analytic":
            from .calibrated.cache import code_digest
            parts["model"] = _sha({**out.model_recipe(), "code": code_digest()})
        return parts
    lut = out.spec.to_json() if out.spec is not None else {"name": out.name,
                                                              "params": out.params}
    return {"lut": _sha({"lut": lut, "format": out.format}),
            "precision": out.precision, "code": _sha(code_identity(True))}


def content_hash(parts: dict) -> str:
    return _sha(parts)


# -- the scene -----------------------------------------------------------------------------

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


def _unknown(file, entry: dict, valid, where: str) -> None:
    for key in entry:
        if key not in valid:
            near = difflib.get_close_matches(str(key), valid, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise SceneError(file, f"{where}.{key}" if where else str(key),
                             f"unknown key{hint}; valid keys: {', '.join(valid)}")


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
        near = difflib.get_close_matches(v, choices, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise SceneError(file, f"{where}.{key}", f"{v!r} is not one of "
                         f"{', '.join(choices)}{hint}")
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


def _extensions(fmt: str) -> tuple:
    from .io import formats
    module = formats().get(fmt)
    return tuple(getattr(module, "EXTENSIONS", ())) if module is not None else ()


def _is_within(path: Path, root: Path) -> bool:
    try:
        path.relative_to(root)
        return True
    except ValueError:
        return False


def _output_path(file, rel: str, root: Path, allow_outside: bool, key: str) -> Path:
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
    return real


def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_writable(file, path: Path, key: str, what: str = "output") -> None:
    """Refuse an output path that cannot be written: a folder in its place, a file where
    a parent folder must go, a parent that is not writable or on a read-only file system."""
    if path.is_dir():
        raise SceneError(file, key, f"{path} is a folder; the {what} needs a file name")
    anc = _existing_ancestor(path.parent)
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


def _bake_lut_function():
    """``brdfgen.lut.bake_lut`` when that module is installed, else None."""
    if importlib.util.find_spec("brdfgen.lut") is None:
        return None
    module = importlib.import_module("brdfgen.lut")
    return getattr(module, "bake_lut", None)


def _lut_catalogue():
    """(resolve, LUTS) of brdfgen.lut — the concrete spec of a request, raising InputError
    naming the parameter, and the catalogue with each LUT's switches — or None."""
    if importlib.util.find_spec("brdfgen.lut") is None:
        return None
    module = importlib.import_module("brdfgen.lut")
    fns = getattr(module, "resolve", None), getattr(module, "LUTS", None)
    return fns if all(f is not None for f in fns) else None


def _model_lut_functions():
    """(model_lut, pack_for_device) of brdfgen.lut — the contract brdfgen.layered uses for
    the FGD/TIR LUTs of the energy modes — or None when not installed."""
    if importlib.util.find_spec("brdfgen.lut") is None:
        return None
    module = importlib.import_module("brdfgen.lut")
    fns = getattr(module, "model_lut", None), getattr(module, "pack_for_device", None)
    return fns if all(fns) else None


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
            raise _rekey(file, "materials", exc) from None
    return out


def _table_output(file, materials, entry, i, root, allow_outside, chunk_bytes, memory_limit):
    where = f"outputs[{i}]"
    _unknown(file, entry, TABLE_KEYS, where)
    name = _string(file, entry, "material", where)
    if name not in materials:
        have = ", ".join(materials) or "none"
        near = difflib.get_close_matches(name, list(materials), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise SceneError(file, f"{where}.material", f"no material {name!r} in the scene"
                         f"{hint} (it has: {have})")
    material = materials[name]
    fmt = _string(file, entry, "format", where, choices=FORMATS)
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
    try:
        options = ModelOptions.from_dict(opts)
    except InputError as exc:
        raise _rekey(file, where, exc) from None
    model, calibration = _model_entry(file, entry, where)
    needed = options.luts_for(material)
    if needed and _model_lut_functions() is None:
        raise SceneError(file, f"{where}.options.energy", f"{options.energy!r} needs the "
                         f"{' and '.join(needed)} LUT(s), and brdfgen.lut "
                         "(model_lut, pack_for_device) is not part of this installation; "
                         "use energy = 'fresnel'")
    # None marks each LUT the bake will compute; check_bake only asks whether each needed
    # one will be there.
    luts = {n: None for n in needed}
    try:
        with warnings.catch_warnings():
            # allow_inexact_fold warns here and again when the table is baked
            warnings.simplefilter("ignore")
            spec = table_spec(material, resolution, param, options, format=fmt,
                              allow_inexact_fold=inexact, verify=False)
        check_bake(material, spec, fmt, options, precision, chunk_bytes, memory_limit, luts)
    except InputError as exc:
        raise _rekey(file, where, exc) from None
    path = _output_path(file, rel, root, allow_outside, f"{where}.path")
    exts = _extensions(fmt)
    if exts and not rel.lower().endswith(exts):
        raise SceneError(file, f"{where}.path", f"{rel!r} does not end in the {fmt} "
                         f"extension ({', '.join(exts)}); brdfgen.io reads files by it")
    _check_writable(file, path, f"{where}.path")
    return TableOutput(i, material, spec, fmt, path, options, precision, param,
                       list(resolution) if resolution is not None else None, inexact,
                       tolerance, model, calibration)


def _model_entry(file, entry, where):
    """(model, CalibrationSettings or None) of a table output: ``model`` (default
    "analytic") and, for the calibrated model, its ``calibration`` table of settings."""
    from .calibrated import MODELS, CalibrationSettings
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
        raise _rekey(file, where, exc) from None


def _lut_output(file, entry, i, root, allow_outside):
    where = f"outputs[{i}]"
    catalogue = _lut_catalogue()
    if _bake_lut_function() is None or catalogue is None:
        raise SceneError(file, f"{where}.kind", "LUT outputs are not available: brdfgen.lut "
                         "(bake_lut, resolve, LUTS) is not part of this installation; kinds "
                         "available: table")
    resolve, luts = catalogue
    name = _string(file, entry, "lut", where)
    if name not in luts:
        near = difflib.get_close_matches(name, list(luts), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise SceneError(file, f"{where}.lut", f"{name!r} is not a LUT{hint}; one of "
                         f"{', '.join(luts)}")
    switches = tuple(getattr(luts[name], "switches", {}) or {})
    _unknown(file, entry, LUT_KEYS + switches, where)
    rel = _string(file, entry, "path", where)
    fmt = _string(file, entry, "format", where, required=False, choices=LUT_FORMATS) or "exr"
    tolerance = _tolerance(file, entry, where)
    params = {k: v for k, v in entry.items()
              if k not in ("kind", "lut", "path", "format", "tolerance")}
    try:
        spec = resolve(name, params.get("resolution"), params.get("samples"),
                       **{k: v for k, v in params.items() if k in switches})
    except InputError as exc:
        raise _rekey(file, where, exc) from None
    path = _output_path(file, rel, root, allow_outside, f"{where}.path")
    exts = _extensions(fmt)
    if exts and not rel.lower().endswith(exts):
        raise SceneError(file, f"{where}.path", f"{rel!r} does not end in the {fmt} "
                         f"extension ({', '.join(exts)}); brdfgen.io reads files by it")
    _check_writable(file, path, f"{where}.path")
    return LutOutput(i, name, path, fmt, params, tolerance, spec)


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
    if manifest_path in seen:
        raise SceneError(file, "--manifest", f"{manifest_path} is also the path of "
                         f"outputs[{seen[manifest_path]}]")
    _check_writable(file, manifest_path, "--manifest" if manifest is not None
                    else "manifest", what="manifest")
    return Scene(file, path.resolve(), root, manifest_path, materials, plan, chunk_bytes,
                 memory_limit)


def plan_outputs(scene_path, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 memory_limit: int = IN_MEMORY_LIMIT, **kwargs) -> list:
    """Every ``[[outputs]]`` entry of the scene, validated (:func:`load_scene`)."""
    return load_scene(scene_path, chunk_bytes=chunk_bytes, memory_limit=memory_limit,
                      **kwargs).outputs


# -- planning -------------------------------------------------------------------------------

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
    from .manifest import MANIFEST_VERSION, load_manifest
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


def _read_quietly(path):
    """brdfgen.io.read with any warning (e.g. a MERL sidecar that does not match its
    file) turned into an error: a file that needs one is not up to date."""
    from .io import read
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        return read(path)


def _open_for_check(path: Path):
    """The file opened as the skip check needs it: fully decoded, except merl4d, which is
    memory-mapped (its header parsed and its size checked against it — what "readable"
    means for a streamed table that may be gigabytes)."""
    from .io import merl4d
    with open(path, "rb") as f:
        head = f.read(16)
    if merl4d.sniff(head):
        return merl4d.read(path, mmap=True)
    return _read_quietly(path)


def _local_state(path: Path) -> dict:
    st = path.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _readable_by_io(path: Path) -> bool:
    """Whether brdfgen.io knows this file type (else it is hashed as bytes)."""
    from .io import formats
    with open(path, "rb") as f:
        head = f.read(64)
    for module in formats().values():
        sniff = getattr(module, "sniff", None)
        if (sniff is not None and sniff(head)) or path.name.lower().endswith(
                tuple(module.EXTENSIONS)):
            return True
    return False


def _file_hash(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def fingerprint_file(path) -> dict:
    """{data_hash, hash_of, summary, shape, channels, dtype} of a file brdfgen wrote: the
    canonical hash of its decoded data, or the SHA-256 of its bytes for a type brdfgen.io
    does not read (an engine header)."""
    from .manifest import fingerprint
    path = Path(path)
    if not _readable_by_io(path):
        return {"data_hash": _file_hash(path), "hash_of": "file bytes", "summary": None,
                "shape": None, "channels": None, "dtype": None}
    ds = _read_quietly(path)
    digest, stats = fingerprint(ds)
    return {"data_hash": digest, "hash_of": "decoded data", "summary": stats,
            "shape": list(ds.data.shape), "channels": list(ds.channels),
            "dtype": ds.data.dtype.name}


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
        now = _local_state(path)
        if _readable_by_io(path):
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
    """The steps that bring the scene's outputs up to date (module docstring, step 2).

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


def _size(n: float) -> str:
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
        anc = _existing_ancestor(s.output.path.parent)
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
                                 f"would take about {_size(n)} on disk, more than the "
                                 f"{_size(free)} free on the file system of {fs['anchor']}; "
                                 "lower the resolution or free space")
        if fs["total"] > free:
            biggest = ", ".join(f"{o.label} {_size(n)}" for n, o in
                                sorted(fs["items"], key=lambda t: -t[0])[:3])
            raise SceneError(scene.file, "outputs", f"the outputs to bake would take about "
                             f"{_size(fs['total'])} together ({biggest}, …), more than the "
                             f"{_size(free)} free on the file system of {fs['anchor']}")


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
                         f"{_size(out.estimated_bytes())}{extra}")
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


# -- baking ---------------------------------------------------------------------------------

def device_identity(device=None) -> dict:
    """{device, device_id} of an OpenCL device: its name, and the name with platform and
    driver versions — what bit-identical output is promised for."""
    from .cl.runtime import get_runtime
    rt = get_runtime(device)
    d = rt.device
    return {"device": rt.name,
            "device_id": f"{rt.name} | {d.platform.version.strip()} | driver "
                         f"{d.driver_version.strip()}"}


class _ModelLuts:
    """The FGD/TIR LUTs of the energy modes, computed once per run (the shared node of the
    dependency graph) and kept as the packed arrays the kernels take."""

    def __init__(self):
        self.packed: dict = {}

    def get(self, names) -> dict | None:
        if not names:
            return None
        fns = _model_lut_functions()
        if fns is None:
            raise InputError("options.energy", "the FGD/TIR LUTs need brdfgen.lut, which "
                             "this installation lacks")
        model_lut, pack = fns
        for n in names:
            if n not in self.packed:
                self.packed[n] = pack(model_lut(n))
        return {n: self.packed[n] for n in names}


def verified_spec(out: TableOutput, device=None, luts=None) -> TableSpec:
    """The output's spec with every symmetry checked numerically on the device (the one
    bake_table writes) -- of the calibrated model for a calibrated output (its calibration
    is computed, or read from the cache, first)."""
    return table_spec(out.material, out.resolution, out.parameterization, out.options,
                      format=out.format, allow_inexact_fold=out.allow_inexact_fold,
                      device=device, luts=luts, calibration=output_calibration(out, device))


def output_calibration(out: TableOutput, device=None, progress: bool = True):
    """The brdfgen.calibrated.Calibration of a calibrated table output (None for the
    analytic model): computed once per material, options and settings, then cached."""
    if out.model == "analytic":
        return None
    from .calibrated import calibrate
    return calibrate(out.material, out.calibration, out.options, device, progress)


def bake_lut_dataset(out: LutOutput, device=None):
    """The Dataset of a LUT output: ``brdfgen.lut.bake_lut(name, resolution, samples,
    device, **switches)``."""
    bake_lut = _bake_lut_function()
    if bake_lut is None:
        raise InputError(f"{out.label}.kind", "brdfgen.lut is not part of this installation")
    kwargs = dict(out.params)
    if "device" in inspect.signature(bake_lut).parameters:
        kwargs.setdefault("device", device)
    return bake_lut(out.name, **kwargs)


def _call_bake_lut(out: LutOutput, path: Path, device) -> None:
    """Bake a LUT output and write it to ``path`` (atomically, brdfgen.io)."""
    from .io import write
    write(path, bake_lut_dataset(out, device), format=out.format)


def _copy_bytes(src: Path, dst: Path, offset: int = 0, head: bytes = b"") -> None:
    """Atomically write ``head`` + the bytes of ``src`` from ``offset`` to ``dst``."""
    from .io.atomic import atomic_path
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
    from .io import exr, merl, merl4d, npy
    from .io.atomic import atomic_write_bytes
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
        ds = _read_quietly(src)
        ds.meta = dict(ds.meta, material=new_material)
        precision = ds.meta.get("precision", ds.data.dtype.name)
        if precision in PRECISIONS:
            ds.data = ds.data.astype(precision, copy=False)
        exr.write(dst, ds)
    else:
        raise InputError("format", f"cannot copy format {fmt!r}")


class _ManifestWriter:
    """The manifest being updated: entries of this scene's outputs only (others are
    dropped), written atomically whenever its content changes."""

    def __init__(self, plan: Plan):
        from .cl.runtime import kernels_digest
        from .manifest import MANIFEST_VERSION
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
        from .manifest import manifest_bytes, write_manifest
        data = manifest_bytes(self.doc)
        if data != self._written:
            write_manifest(self.path, self.doc)
            self._written = data


def _entry(scene: Scene, step: Step, fp: dict, device: dict, source: str, seconds: float,
           extra: dict | None = None) -> dict:
    from .manifest import default_tolerance
    out = step.output
    tol = out.tolerance or default_tolerance(out.precision)
    return {"output": out.label, "kind": out.kind, "name": out.name, "format": out.format,
            "describe": out.describe(), "recipe": out.recipe(), "spec_hash": step.hash,
            "spec_parts": step.parts, **fp, "device": device.get("device"),
            "device_id": device.get("device_id"), "precision": out.precision,
            "tolerance": tol, "source": source, "brdfgen_version": __version__,
            "local": {**_local_state(out.path), "seconds": round(seconds, 3),
                      **(extra or {})}}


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
    """Run a plan (module docstring, step 3).

    device: OpenCL device spec (:func:`brdfgen.cl.runtime.get_runtime`).  chunk_bytes,
    memory_limit: default to the scene's.  progress: progress bars on stderr.  resume:
    continue interrupted table bakes from their journal.  client: a
    ``distributed.Client`` to bake on (:mod:`brdfgen.distributed`), else this process.
    report: called with one line per output as it completes.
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
    import fcntl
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
    chunk_bytes = scene.chunk_bytes if chunk_bytes is None else chunk_bytes
    memory_limit = scene.memory_limit if memory_limit is None else memory_limit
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
    if bakes:
        ident = device_identity(device)
        from .cl.runtime import get_runtime
        rt = get_runtime(device)
        for s in bakes:     # a device without fp64 is refused before any work
            if isinstance(s.output, TableOutput):
                try:
                    rt.check_precision(s.output.precision)
                except BrdfgenError as exc:
                    raise SceneError(scene.file, f"{s.output.label}.precision", str(exc)) \
                        from None
    writer.flush()
    luts = _ModelLuts()

    def done(step: Step, seconds: float, dev: dict, extra: dict | None = None,
             detail: str = "") -> None:
        fp = fingerprint_file(step.output.path)
        writer.put(scene.manifest_key(step.output.path),
                   _entry(scene, step, fp, dev, "baked", seconds, extra))
        result.baked.append(step.output.label)
        report(f"{step.output.label}: {step.output.title} -> {scene.show(step.output.path)} "
               f"baked ({step.output.describe()}{detail}, {seconds:.1f} s); {step.reason}")

    if bakes and client is not None:
        from .distributed import bake_steps
        result.workers = bake_steps(client, bakes, luts, device=device,
                                    chunk_bytes=chunk_bytes, memory_limit=memory_limit,
                                    progress=progress, resume=resume, on_done=done)
    else:
        for s in bakes:
            t = time.perf_counter()
            out = s.output
            if isinstance(out, TableOutput):
                from .tables.bake import bake_table
                packed = luts.get(out.options.luts_for(out.material))
                spec = verified_spec(out, device, packed)
                r = bake_table(out.material, spec, out.path, out.format, out.options,
                               out.precision, device, chunk_bytes, progress, resume=resume,
                               luts=packed, memory_limit=memory_limit, model=out.model,
                               calibration=output_calibration(out, device, progress))
                detail = f", {r.cells} cells" + (f", resumed {r.resumed_cells}"
                                                 if r.resumed_cells else "")
                done(s, time.perf_counter() - t, ident,
                     {"resumed_cells": r.resumed_cells}, detail)
            else:
                _call_bake_lut(out, out.path, device)
                done(s, time.perf_counter() - t, ident)
    for s in copies:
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
                   _entry(scene, s, fp, dev, f"copied from {src.label} "
                          f"({scene.manifest_key(src.path)})", time.perf_counter() - t))
        result.copied.append(out.label)
        report(f"{out.label}: {out.title} -> {scene.show(out.path)} copied from {src.label} "
               f"(same content; {time.perf_counter() - t:.1f} s)")
    writer.flush()
    result.seconds = time.perf_counter() - t0
    return result


# -- verification ---------------------------------------------------------------------------

@dataclass
class VerifyResult:
    """Per output (manifest key) whether it passed and the lines describing it."""

    ok: bool
    outputs: dict = field(default_factory=dict)


def output_from_recipe(entry: dict, path: Path, file: str):
    """A validated TableOutput / LutOutput rebuilt from a manifest entry's recipe."""
    recipe = entry.get("recipe")
    key = entry.get("output", "outputs[?]")
    index = int(re.sub(r"\D", "", key) or 0)
    if not isinstance(recipe, dict) or recipe.get("kind") not in KINDS:
        raise SceneError(file, f"{key}.recipe", "missing or not a table/lut recipe")
    if recipe["kind"] == "lut":
        params = {k: v for k, v in recipe.items() if k not in ("kind", "lut", "format")}
        spec = None
        catalogue = _lut_catalogue()
        if catalogue is not None:
            resolve, luts = catalogue
            switches = tuple(getattr(luts.get(recipe["lut"]), "switches", {}) or {})
            try:
                spec = resolve(recipe["lut"], params.get("resolution"), params.get("samples"),
                               **{k: v for k, v in params.items() if k in switches})
            except InputError as exc:
                raise _rekey(file, f"{key}.recipe", exc) from None
        return LutOutput(index, recipe["lut"], path, recipe.get("format", "exr"), params,
                         entry.get("tolerance"), spec)
    try:
        mat = dict(recipe["material"])
        name = mat.pop("name", "material")
        material = Material.from_dict(mat, name=name)
        options = ModelOptions.from_dict(recipe.get("options"))
        model, calibration = _model_entry(file, recipe, f"{key}.recipe")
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
                       entry.get("tolerance"), model, calibration)


def _rebake(out, folder: Path, device, progress: bool) -> Path:
    """Bake ``out`` again into ``folder`` as ``<index>-<file name>``; returns the path."""
    path = folder / f"{out.index}-{out.path.name}"
    if isinstance(out, TableOutput):
        from .tables.bake import bake_table
        packed = _ModelLuts().get(out.options.luts_for(out.material))
        spec = verified_spec(out, device, packed)
        bake_table(out.material, spec, path, out.format, out.options, out.precision, device,
                   progress=progress, resume=False, luts=packed, model=out.model,
                   calibration=output_calibration(out, device, progress))
    else:
        _call_bake_lut(out, path, device)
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
    removed afterwards).  Outputs of one content hash are re-baked once.
    """
    from .manifest import compare_datasets, compare_summaries, load_manifest
    manifest_path = Path(manifest_path)
    doc = load_manifest(manifest_path)
    base = manifest_path.resolve().parent
    file = str(manifest_path)
    entries = sorted(doc["outputs"].items(),
                     key=lambda kv: int(re.sub(r"\D", "", kv[1].get("output", "")) or 0))
    outputs = {key: output_from_recipe(entry, base / key, file) for key, entry in entries}
    here = device_identity(device)["device_id"] if rebake else None
    result = VerifyResult(True)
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
                rebaked[h] = _rebake(outputs[key], folder, device, progress)
            return rebaked[h]

        for key, entry in entries:
            out = outputs[key]
            lines, ok = [], True
            path = base / key
            tol = entry.get("tolerance") or {}
            r_tol = rtol if rtol is not None else tol.get("rtol", 0.0)
            a_tol = atol if atol is not None else tol.get("atol", 0.0)
            expected = entry.get("data_hash")
            on_disk = None
            if path.is_file():
                try:
                    on_disk = fingerprint_file(path)
                except (InputError, OSError, ValueError, UserWarning) as exc:
                    ok = False
                    lines.append(f"file unreadable: {exc}")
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
                    d = compare_datasets(_read_quietly(ref), _read_quietly(path),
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
                        d = compare_datasets(_read_quietly(path), _read_quietly(new))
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
                        d = compare_datasets(_read_quietly(path), _read_quietly(new), r_tol,
                                             a_tol)
                        lines.append(f"re-bake vs the file from {where}: {d.message}")
                    else:
                        d = compare_summaries(entry.get("summary") or {}, new_fp["summary"],
                                              r_tol, a_tol)
                        lines.append(f"re-bake vs the manifest's statistics from {where} "
                                     f"(file not at hand): {d.message}")
                    ok = ok and d.ok
            elif disk_ok:
                lines.append(f"data hash {expected[:16]}… matches")
            result.outputs[key] = (ok, lines)
            result.ok = result.ok and ok
            label = entry.get("output", "?")
            report(f"{'ok  ' if ok else 'FAIL'} {key} ({label}, {entry.get('name')}): "
                   f"{lines[0] if lines else ''}")
            for ln in lines[1:]:
                report(f"     {ln}")
    return result
