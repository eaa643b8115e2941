"""The output kinds of a scene — :class:`TableOutput` (a material's dense table),
:class:`RGLOutput` (a material's RGL ``.bsdf`` file for renderers: a table output with
``format = "rgl"``) and :class:`LutOutput` (a catalogue LUT) — validated, and their
*content hash*: a hash over what determines an output's data (docs/design.md §5-6).

Material names and descriptions are not part of the hash, so outputs with equal hashes
are one bake; the code part (:func:`code_identity`) makes a new kernel or LUT code
version a reason to bake again.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..cl.runtime import kernels_digest
from ..io import merl
from ..material import Material
from ..model import TABLE_LOBE_CACHE_NODES
from ..options import ModelOptions
from ..tables.bake import BakePlan
from ..tables.spec import TableSpec

__all__ = ["TableOutput", "RGLOutput", "LutOutput", "content_parts", "content_hash",
           "code_identity", "rgl_code_digest", "KINDS", "PRECISIONS", "RGL_TOLERANCE"]

KINDS = ("table", "lut")
PRECISIONS = ("float32", "float64")
#: Slack added to a table's data size for its header / sidecar in the disk estimate.
FILE_OVERHEAD = 256 << 10
_PACKAGE = Path(__file__).resolve().parent.parent


def _sha(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"))
                          .encode()).hexdigest()


@functools.lru_cache(maxsize=1)
def _lut_code_digest() -> str:
    """SHA-256 of the Python sources that compute LUTs (brdfgen/lut/ and the LUT
    quadrature of brdfgen/reference/): their data is not in kernels_digest()."""
    h = hashlib.sha256()
    files = sorted((_PACKAGE / "lut").rglob("*.py")) + \
        sorted((_PACKAGE / "reference").glob("lut_*.py"))
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def rgl_code_digest() -> str:
    """SHA-256 of the Python sources that make an RGL ``.bsdf`` file from a material
    (brdfgen/adaptive/, the file writer and the RGB → spectrum recovery): their work is
    not in kernels_digest()."""
    h = hashlib.sha256()
    files = sorted((_PACKAGE / "adaptive").glob("*.py")) + [
        _PACKAGE / "io" / "rgl.py", _PACKAGE / "io" / "tensor_file.py",
        _PACKAGE / "spectral_recovery.py"]
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def code_identity(uses_luts: bool) -> dict:
    """What of the code determines baked values: package version, kernel sources, the
    tables' lobe-cache size and (``uses_luts``) the LUT code."""
    ident = {"brdfgen": __version__, "kernels": kernels_digest(),
             "lobe_cache_nodes": TABLE_LOBE_CACHE_NODES}
    if uses_luts:
        ident["lut_code"] = _lut_code_digest()
    return ident


class _Output:
    """What both kinds share: ``index`` in the scene's ``[[outputs]]``, ``path``,
    ``tolerance`` and the label messages and the manifest name them by."""

    @property
    def label(self) -> str:
        return f"outputs[{self.index}]"


@dataclass
class TableOutput(_Output):
    """One validated table output.  ``spec`` is built from the request with the symmetry
    claims of the material (no device work); the bake checks the claims numerically
    (:func:`brdfgen.scene.jobs.verified_spec`).  ``resolution`` is as written in the scene
    (None: the default).  ``plan``: the sizes :func:`brdfgen.tables.bake.check_request`
    gave the request at validation, for the ``budget`` (chunk_bytes, memory_limit) it was
    checked with (None: not checked yet, e.g. rebuilt from a manifest)."""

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
    plan: BakePlan | None = None
    budget: tuple | None = None
    model: str = "analytic"
    calibration: object = None      # the calibrated model's CalibrationSettings
    kind: str = field(default="table", init=False)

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
        if self.format == "merl":
            return merl.FILE_SIZE + FILE_OVERHEAD
        item = 4 if self.format == "exr" or self.precision == "float32" else 8
        return self.spec.n_cells * len(self.spec.channels) * item + FILE_OVERHEAD

    def memory_bytes(self, chunk_bytes: int) -> int:
        c = len(self.spec.channels)
        item = 4 if self.precision == "float32" else 8
        whole = self.spec.n_cells * c * (item + 8) if self.format == "exr" else 0
        return whole + chunk_bytes


#: verify's tolerance for RGL files baked elsewhere (rtol, atol; atol in the colour
#: field's unit, f cos θ · 4σ/D): float64 evaluations agree to ~1e-12 across devices and
#: the file rounds them to float32, so a value may move by an ulp or two (1.2e-7 each);
#: float32 evaluations differ as float32 tables do (brdfgen.manifest.DEFAULT_TOLERANCE).
RGL_TOLERANCE = {"float64": {"rtol": 1e-6, "atol": 1e-9},
                 "float32": {"rtol": 1e-3, "atol": 1e-6}}


@dataclass
class RGLOutput(_Output):
    """One validated RGL ``.bsdf`` output (a table output with ``format = "rgl"``):
    ``brdfgen.io.rgl.material_fields(material, resolution, options, spectral=…,
    wavelength_step=…, ndf=…, reduction=…, precision=…)`` written to ``path``.
    ``resolution`` is as written in the scene ([theta_i, phi_i, grid] or, isotropic,
    [theta_i, grid]; None: the default), ``layout`` what it resolves to for the material
    (:func:`brdfgen.adaptive.build.request_layout`).  ``precision`` is the evaluation's
    (the file stores float32 either way)."""

    index: int
    material: Material
    path: Path
    options: ModelOptions
    layout: object
    precision: str = "float64"
    resolution: list | None = None
    spectral: bool = False
    wavelength_step: int = 5
    ndf: str = "auto"
    reduction: int | None = None
    tolerance: dict | None = None
    kind: str = field(default="table", init=False)
    format: str = field(default="rgl", init=False)

    def __post_init__(self):
        if self.tolerance is None:
            self.tolerance = dict(RGL_TOLERANCE.get(self.precision, RGL_TOLERANCE["float32"]))

    @property
    def name(self) -> str:
        return self.material.name

    @property
    def title(self) -> str:
        return self.material.name

    @property
    def n_channels(self) -> int:
        if not self.spectral:
            return 3
        from ..spectral_recovery import recovery_wavelengths
        return len(recovery_wavelengths(self.wavelength_step))

    def recipe(self) -> dict:
        """Everything needed to bake this output again (stored in the manifest)."""
        return {"kind": "table", "material": {"name": self.material.name,
                                              **self.material.to_dict()},
                "format": "rgl", "resolution": self.resolution, "precision": self.precision,
                "options": self.options.to_dict(), "spectral": self.spectral,
                "wavelength_step": self.wavelength_step, "ndf": self.ndf,
                "reduction": self.reduction}

    def describe(self) -> str:
        r = self.layout.resolution
        slices = f"{r.theta_i} theta_i" if self.layout.isotropic else \
            f"{r.theta_i} theta_i × {r.phi_i} phi_i"
        colour = f"spectral every {self.wavelength_step} nm" if self.spectral else "RGB"
        text = f"rgl, {slices} × {r.grid}² samples, {colour}, ndf {self.layout.ndf_method}"
        if self.layout.isotropic:
            text += f" ({self.name} is isotropic: one phi_i slice)"
        else:
            text += f", reduction {self.layout.reduction}"
        return text + f", {self.precision} evaluation"

    def estimated_bytes(self) -> int:
        """Size of the file on disk, bytes."""
        return self.layout.file_bytes(self.n_channels)

    def memory_bytes(self) -> int:
        """About the most the bake holds in memory, bytes."""
        return self.layout.memory_bytes(self.n_channels)

    def estimated_seconds(self) -> float:
        """About how long the bake takes on the reference machine (2-core PoCL CPU
        device): its sample nodes at :data:`RGL_NODES_PER_SECOND` per interface."""
        interfaces = max(1, len(self.material.interfaces))
        return self.layout.nodes * interfaces / RGL_NODES_PER_SECOND


#: Sample nodes of an RGL file made per second per interface of the material, end to end
#: (evaluation, warps, horizon support) on the reference machine: the default files of
#: the rotated conductor (1 interface) and of lacquered_brushed_gold (2) took 21 s and
#: 43 s for 3.7·10⁶ nodes each on a busy 2-core machine.
RGL_NODES_PER_SECOND = 1.7e5


@dataclass
class LutOutput(_Output):
    """One validated LUT output: ``brdfgen.lut.bake_lut(name, **params)`` written to
    ``path`` in ``format``.  ``spec``: the resolved ``brdfgen.lut.LUTSpec`` (None for an
    output built without one: then only name and params describe it)."""

    index: int
    name: str
    path: Path
    format: str = "exr"
    params: dict = field(default_factory=dict)
    tolerance: dict | None = None
    spec: object | None = None
    kind: str = field(default="lut", init=False)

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
            return math.prod(self.spec.shape) * 8 + FILE_OVERHEAD
        return FILE_OVERHEAD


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
            # the calibrated model: its settings and the calibration's code
            from ..calibrated.cache import code_digest
            parts["model"] = _sha({**out.model_recipe(), "code": code_digest()})
        return parts
    if isinstance(out, RGLOutput):
        return _rgl_parts(out)
    lut = out.spec.to_json() if out.spec is not None else {"name": out.name,
                                                              "params": out.params}
    return {"lut": _sha({"lut": lut, "format": out.format}),
            "precision": out.precision, "code": _sha(code_identity(True))}


def content_hash(parts: dict) -> str:
    return _sha(parts)


def _rgl_parts(out: RGLOutput) -> dict:
    """The content parts of an RGL output: the material, the resolved resolution
    ([theta_i, phi_i, grid] as the layout gives it, with the NDF source and the φ
    reduction), the model options, the colour form, the evaluation's precision and the
    code (kernels, the writer's Python, the model LUT code when the options use LUTs)."""
    m = out.material
    spectral = {"spectral": out.spectral,
                "wavelength_step": out.wavelength_step if out.spectral else None}
    code = dict(code_identity(bool(out.options.luts_for(m))), rgl_code=rgl_code_digest())
    return {"material": _sha({"layers": m.to_dict()["layers"],
                              "packed": m.pack().tobytes().hex()}),
            "resolution": _sha({"format": "rgl", **out.layout.to_json()}),
            "options": _sha(out.options.to_dict()),
            "spectral": _sha(spectral),
            "precision": out.precision,
            "code": _sha(code)}
