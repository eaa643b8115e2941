"""What a plot shows: a BRDF given by a material (the analytic model, the calibrated model
of docs/calibrated.md, or the Monte Carlo reference) or by a baked table, behind one
interface.

Every source has ``evaluate(wi, wo)`` → f (..., 3) in 1/sr (RGB, no cosine; docs/design.md §1)
for unit vectors (..., 3) in the surface frame, and a ``label``.  :func:`load_source`
resolves the SOURCE argument of the commands: a scene file (``.toml``) plus a material
name, or any table file :func:`brdfgen.io.read` opens.
"""

from __future__ import annotations

import abc

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..material import Material

__all__ = ["Source", "AnalyticSource", "ReferenceSource", "TableSource", "load_source",
           "as_source", "check_angle", "SCENE_SUFFIXES"]

SCENE_SUFFIXES = (".toml",)


class Source(abc.ABC):
    """Base of the plot sources.  ``kind``: "analytic", "calibrated", "reference" or
    "table";
    ``material``: the stack (None for tables); ``label``: a short caption."""

    kind = "source"
    label = ""
    material: Material | None = None

    @abc.abstractmethod
    def evaluate(self, wi, wo) -> np.ndarray:
        """f(wi, wo) (..., 3) in 1/sr for unit directions (..., 3) in the surface frame."""


@dataclass(eq=False)
class AnalyticSource(Source):
    """The analytic layered model (:func:`brdfgen.evaluate`) of ``material``, or with
    model="calibrated" its calibrated model (``calibration``: a
    brdfgen.calibrated.Calibration or its settings; computed, or read from the cache, when
    the source is made)."""

    material: Material
    options: object = None
    backend: str = "opencl"
    precision: str = "float64"
    device: str | None = None
    label: str = ""
    model: str = "analytic"
    calibration: object = None
    kind: str = field(default="analytic", init=False)

    def __post_init__(self):
        from ..calibrated import check_model
        from ..options import ModelOptions
        if not isinstance(self.options, ModelOptions):
            self.options = ModelOptions.from_dict(self.options)
        self.kind = check_model(self.model)
        if self.model == "calibrated":
            from ..calibrated import resolve_calibration
            self.calibration = resolve_calibration(self.material, self.calibration,
                                                   self.options, self.device)
        elif self.calibration is not None:
            raise InputError("calibration", "only the calibrated model takes a calibration")
        self.label = self.label or f"{self.material.name} ({self.model})"

    def evaluate(self, wi, wo) -> np.ndarray:
        from ..evaluate import evaluate
        return np.asarray(evaluate(self.material, wi, wo, backend=self.backend,
                                   precision=self.precision, device=self.device,
                                   options=self.options, model=self.model,
                                   calibration=self.calibration), np.float64)


@dataclass(eq=False)
class ReferenceSource(Source):
    """The Monte Carlo ground truth (:func:`brdfgen.montecarlo.mc_evaluate`) of
    ``material``: ``samples`` walks per direction pair, deterministic for ``seed``."""

    material: Material
    samples: int = 256
    seed: int = 0
    backend: str = "opencl"
    precision: str = "float32"
    device: str | None = None
    label: str = ""
    progress: bool = True
    kind: str = field(default="reference", init=False)

    def __post_init__(self):
        self.label = self.label or f"{self.material.name} (Monte Carlo, {self.samples} spp)"

    def evaluate_with_error(self, wi, wo):
        """(f, standard error), each (..., 3) in 1/sr; a progress bar on stderr while the
        walks run (on a terminal, after 2 s; ``progress=False`` silences it)."""
        # imported here: the Monte Carlo module pulls in its kernels' twins, and most
        # plots never need it
        from ..montecarlo import BLOCK, mc_evaluate
        from ..progress import Progress
        with Progress(None, f"{self.material.name}: Monte Carlo reference",
                      unit=f"x{BLOCK} walks", enabled=self.progress) as bar:
            f, se = mc_evaluate(self.material, wi, wo, samples=self.samples, seed=self.seed,
                                backend=self.backend, precision=self.precision,
                                device=self.device, progress=bar)
        return np.asarray(f, np.float64), np.asarray(se, np.float64)

    def evaluate(self, wi, wo) -> np.ndarray:
        return self.evaluate_with_error(wi, wo)[0]


@dataclass(eq=False)
class TableSource(Source):
    """Lookups in a baked table (:func:`brdfgen.tables.sample_table`); ``method``
    "linear" or "nearest"."""

    dataset: object
    method: str = "linear"
    label: str = ""
    path: str | None = None
    kind: str = field(default="table", init=False)

    def __post_init__(self):
        from ..tables.sample import table_parameterization
        try:
            self.parameterization = table_parameterization(self.dataset)
        except InputError as exc:
            raise InputError("source", f"{self.label or 'dataset'} is not a BRDF table "
                             f"({str(exc).split(': ', 1)[-1]})") from None
        if tuple(self.dataset.channels) != ("R", "G", "B"):
            raise InputError("source", f"a BRDF table has channels R, G, B; got "
                             f"{list(self.dataset.channels)}")
        if self.method not in ("linear", "nearest"):
            raise InputError("method", f"{self.method!r} is not one of linear, nearest")
        if not self.label:
            name = (self.dataset.meta.get("material") or {}) if isinstance(
                self.dataset.meta, dict) else {}
            name = name.get("name") if isinstance(name, dict) else None
            self.label = f"{Path(self.path).name if self.path else (name or 'table')} (table)"

    def evaluate(self, wi, wo) -> np.ndarray:
        from ..tables.sample import sample_table
        return sample_table(self.dataset, wi, wo, method=self.method)

    def recorded_material(self) -> Material | None:
        """The material the table was baked from, as its metadata records it (None when
        the file does not say, e.g. a MERL file from elsewhere)."""
        d = self.dataset.meta.get("material") if isinstance(self.dataset.meta, dict) else None
        if not isinstance(d, dict) or "layers" not in d:
            return None
        try:
            return Material.from_dict({k: v for k, v in d.items() if k != "name"},
                                      name=str(d.get("name", "table")))
        except InputError:
            return None


def _scene_material(path: Path, name: str | None) -> Material:
    if name is None:
        import tomllib
        try:
            mats = tomllib.loads(path.read_text()).get("materials", {})
        except FileNotFoundError:
            raise InputError("source", f"{path}: file not found") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError("source", f"{path}: malformed TOML: {exc}") from None
        if len(mats) != 1:
            raise InputError("material", f"{path} is a scene file: name one of its materials "
                             f"with --material ({', '.join(mats) or 'it has none'})")
        name = next(iter(mats))
    return Material.from_toml(path, name)


def load_source(source, material: str | None = None, *, reference: bool = False,
                samples: int = 256, seed: int = 0, options=None, device: str | None = None,
                method: str = "linear", model: str = "analytic",
                calibration=None) -> Source:
    """Resolve a SOURCE: a path to a scene file (``.toml``; ``material`` names one of its
    materials, optional when it has just one) or to a table file (merl ``.binary``,
    merl4d, exr, npy).  A material gives the analytic model, or with ``reference`` the
    Monte Carlo reference at ``samples`` walks per pair and ``seed``; options: the
    analytic model's :class:`~brdfgen.options.ModelOptions` (or dict); model: "analytic"
    or "calibrated" (docs/calibrated.md) with ``calibration`` its settings (dict) or a
    Calibration.  method: table interpolation ("linear" | "nearest").  Also accepts a
    Material, a Dataset or a Source.
    """
    if isinstance(source, Source):
        return source
    if isinstance(source, (Material, dict)):
        m = source if isinstance(source, Material) else Material.from_dict(source)
        return _material_source(m, reference, samples, seed, options, device, model,
                                calibration)
    from ..io.dataset import Dataset
    if isinstance(source, Dataset):
        return TableSource(source, method=method)
    if not isinstance(source, (str, Path)):
        raise InputError("source", f"expected a path, Material or Dataset, got "
                         f"{type(source).__name__}")
    path = Path(source)
    if path.suffix.lower() in SCENE_SUFFIXES:
        m = _scene_material(path, material)
        return _material_source(m, reference, samples, seed, options, device, model,
                                calibration)
    if not path.is_file():
        raise InputError("source", f"{path}: file not found")
    if material is not None:
        raise InputError("material", f"{path.name} is a table file, not a scene; --material "
                         "only applies to scene files (.toml)")
    if reference:
        raise InputError("reference", "the Monte Carlo reference needs a material (a scene "
                         "file), not a table")
    from ..io import read
    try:
        ds = read(path)
    except InputError as exc:
        raise InputError("source", f"{path.name}: {str(exc).split(': ', 1)[-1]} "
                         "(or give a scene file .toml)") from None
    return TableSource(ds, method=method, path=str(path))


def _material_source(m, reference, samples, seed, options, device, model="analytic",
                     calibration=None) -> Source:
    if reference:
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) \
                or samples < 2:
            raise InputError("samples", f"must be an integer >= 2, got {samples!r}")
        return ReferenceSource(m, samples=int(samples), seed=seed, device=device)
    return AnalyticSource(m, options=options, device=device, model=model,
                          calibration=calibration)


def as_source(obj) -> Source:
    """A Source from a Source, Material, dict or Dataset (see :func:`load_source`)."""
    return load_source(obj)


def check_angle(value, name: str, lo: float, hi: float, hi_open: bool = False) -> float:
    """A finite angle in degrees within [lo, hi] (or [lo, hi) with ``hi_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(name, f"expected a number of degrees, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < lo or v > hi or (hi_open and v == hi):
        raise InputError(name, f"{v} degrees is out of range: must be >= {lo} and "
                         f"{'<' if hi_open else '<='} {hi}")
    return v
