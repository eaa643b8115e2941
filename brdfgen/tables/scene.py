"""The ``[[outputs]]`` of a scene file (DESIGN.md §5), validated before any work.

Table entries::

    [[outputs]]
    material = "brushed_gold"        # a [materials.NAME] of the same file
    kind = "table"
    format = "merl4d"                # merl (isotropic, MERL's fixed layout) | merl4d | exr | npy
    resolution = [90, 180, 90, 180]  # optional; axes in the parameterisation's order
    path = "out/gold.brdf4d"         # relative to the scene file
    parameterization = "rusinkiewicz"  # optional: rusinkiewicz | spherical
    precision = "float32"            # optional: float32 | float64
    options = { cosine = "half" }    # optional ModelOptions
    allow_inexact_fold = false       # optional: write MERL for a non-reciprocal material

LUT entries (``kind = "lut"``, ``lut = NAME``, ``path``, optional ``format``,
``resolution`` and the LUT baker's own keys) go to ``brdfgen.lut.bake_lut`` when that
module is installed; otherwise they are refused at validation.

Every problem raises :class:`~brdfgen.errors.InputError` naming the key, e.g.
``outputs[1].resolution`` or ``materials.gold.layers[0].alpha``, before anything is baked.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import inspect
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from ..material import Material
from ..options import ModelOptions
from .bake import DEFAULT_CHUNK_BYTES, FORMATS, IN_MEMORY_LIMIT, bake_table, check_bake
from .spec import PARAMETERIZATIONS, TableSpec, model_luts, table_spec

__all__ = ["TableOutput", "LutOutput", "read_scene", "plan_outputs", "bake_outputs",
           "TABLE_KEYS", "LUT_KEYS"]

TABLE_KEYS = ("material", "kind", "format", "resolution", "path", "parameterization",
              "precision", "options", "allow_inexact_fold")
LUT_KEYS = ("kind", "lut", "format", "resolution", "path")
KINDS = ("table", "lut")
PRECISIONS = ("float32", "float64")


@dataclass
class TableOutput:
    """One validated table output: what to bake and where."""

    index: int
    material: Material
    spec: TableSpec
    format: str
    path: Path
    options: ModelOptions
    precision: str

    @property
    def label(self) -> str:
        return f"outputs[{self.index}]"


@dataclass
class LutOutput:
    """One validated LUT output, handed to ``brdfgen.lut.bake_lut``."""

    index: int
    name: str
    path: Path
    kwargs: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        return f"outputs[{self.index}]"


def _prefixed(prefix: str, exc: InputError) -> InputError:
    text = str(exc)
    head = f"{exc.parameter}: "
    return InputError(f"{prefix}.{exc.parameter}", text[len(head):] if text.startswith(head)
                      else text)


def read_scene(path) -> dict:
    """The parsed TOML of a scene file."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(str(path), "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(path), f"malformed TOML: {exc}") from None


def _unknown(entry: dict, valid, where: str) -> None:
    for key in entry:
        if key not in valid:
            near = difflib.get_close_matches(str(key), valid, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise InputError(f"{where}.{key}", f"unknown key{hint}; valid keys: "
                             f"{', '.join(valid)}")


def _string(entry, key, where, required=True, choices=None):
    if key not in entry:
        if required:
            raise InputError(f"{where}.{key}", "missing (required)")
        return None
    v = entry[key]
    if not isinstance(v, str) or not v:
        raise InputError(f"{where}.{key}", f"expected a non-empty string, got {v!r}")
    if choices is not None and v not in choices:
        raise InputError(f"{where}.{key}", f"{v!r} is not one of {', '.join(choices)}")
    return v


def _material(doc: dict, name: str, where: str, cache: dict) -> Material:
    mats = doc.get("materials", {})
    if not isinstance(mats, dict) or name not in mats:
        have = ", ".join(mats) if isinstance(mats, dict) and mats else "none"
        raise InputError(f"{where}.material", f"no material {name!r} in the scene "
                         f"(it has: {have})")
    if name not in cache:
        try:
            cache[name] = Material.from_dict(mats[name], name=name)
        except InputError as exc:
            raise _prefixed("materials", exc) from None
    return cache[name]


def _table_output(doc, entry, i, base, device, chunk_bytes, memory_limit, cache):
    where = f"outputs[{i}]"
    _unknown(entry, TABLE_KEYS, where)
    material = _material(doc, _string(entry, "material", where), where, cache)
    fmt = _string(entry, "format", where, choices=FORMATS)
    rel = _string(entry, "path", where)
    param = _string(entry, "parameterization", where, required=False,
                    choices=PARAMETERIZATIONS) or "rusinkiewicz"
    precision = _string(entry, "precision", where, required=False,
                        choices=PRECISIONS) or "float32"
    opts = entry.get("options", {})
    if not isinstance(opts, dict):
        raise InputError(f"{where}.options", f"expected a table of model options, got {opts!r}")
    inexact = entry.get("allow_inexact_fold", False)
    if not isinstance(inexact, bool):
        raise InputError(f"{where}.allow_inexact_fold", f"expected true or false, got "
                         f"{inexact!r}")
    resolution = entry.get("resolution")
    if resolution is not None and not isinstance(resolution, list):
        raise InputError(f"{where}.resolution", f"expected a list of sample counts, got "
                         f"{resolution!r}")
    try:
        options = ModelOptions.from_dict(opts)
        spec = table_spec(material, resolution, param, options, format=fmt,
                          allow_inexact_fold=inexact, device=device)
        check_bake(material, spec, fmt, options, precision, chunk_bytes, memory_limit,
                   model_luts(options))
    except InputError as exc:
        raise _prefixed(where, exc) from None
    return TableOutput(i, material, spec, fmt, (base / rel).resolve(), options, precision)


def _bake_lut_function():
    if importlib.util.find_spec("brdfgen.lut") is None:
        return None
    module = importlib.import_module("brdfgen.lut")
    return getattr(module, "bake_lut", None)


def _lut_output(entry, i, base):
    where = f"outputs[{i}]"
    bake_lut = _bake_lut_function()
    if bake_lut is None:
        raise InputError(f"{where}.kind", "LUT outputs are not available: brdfgen.lut "
                         "(bake_lut) is not part of this installation")
    name = _string(entry, "lut", where)
    rel = _string(entry, "path", where)
    kwargs = {k: v for k, v in entry.items() if k not in ("kind", "lut", "path")}
    params = inspect.signature(bake_lut).parameters
    open_ended = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    for key in kwargs:
        if not open_ended and key not in params:
            raise InputError(f"{where}.{key}", f"unknown key for LUT outputs; brdfgen.lut."
                             f"bake_lut takes: {', '.join(p for p in params if p != 'name')}")
    return LutOutput(i, name, (base / rel).resolve(), kwargs)


def plan_outputs(scene_path, device=None, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 memory_limit: int = IN_MEMORY_LIMIT) -> list:
    """Every ``[[outputs]]`` entry of the scene, validated (InputError naming the key)."""
    scene_path = Path(scene_path)
    doc = read_scene(scene_path)
    outputs = doc.get("outputs")
    if outputs is None:
        raise InputError("outputs", f"{scene_path.name} lists no [[outputs]]")
    if not isinstance(outputs, list) or not all(isinstance(e, dict) for e in outputs):
        raise InputError("outputs", "must be an array of tables ([[outputs]] entries)")
    base = scene_path.resolve().parent
    plan, cache, seen = [], {}, {}
    for i, entry in enumerate(outputs):
        kind = _string(entry, "kind", f"outputs[{i}]", choices=KINDS)
        if kind == "table":
            out = _table_output(doc, entry, i, base, device, chunk_bytes, memory_limit, cache)
        else:
            out = _lut_output(entry, i, base)
        if out.path in seen:
            raise InputError(f"outputs[{i}].path", f"{out.path} is also the path of "
                             f"outputs[{seen[out.path]}]")
        seen[out.path] = i
        plan.append(out)
    return plan


def bake_outputs(plan, device=None, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 progress: bool = True, resume: bool = True, report=print) -> list:
    """Bake a validated plan in order; ``report`` gets one line per output."""
    results = []
    for out in plan:
        t0 = time.perf_counter()
        if isinstance(out, TableOutput):
            r = bake_table(out.material, out.spec, out.path, out.format, out.options,
                           out.precision, device, chunk_bytes, progress, resume=resume)
            extra = f", resumed {r.resumed_cells} cells" if r.resumed_cells else ""
            report(f"{out.label}: {out.material.name} -> {out.path} ({out.format}, "
                   f"{out.spec.describe()}, {r.cells} cells, {out.precision}, "
                   f"{r.seconds:.1f} s{extra})")
            results.append(r)
        else:
            bake_lut = _bake_lut_function()
            kwargs = dict(out.kwargs)
            params = inspect.signature(bake_lut).parameters
            if "device" in params:
                kwargs.setdefault("device", device)
            results.append(bake_lut(out.name, path=out.path, **kwargs))
            report(f"{out.label}: LUT {out.name} -> {out.path} "
                   f"({time.perf_counter() - t0:.1f} s)")
    return results
