"""The work items the later stages share (beneath :mod:`~brdfgen.scene.bake`,
:mod:`~brdfgen.scene.verify` and :mod:`~brdfgen.scene.distributed`): the device identity
bit-identical output is promised for, the model LUTs computed once per run, a table
output's spec checked on the device and its :class:`~brdfgen.tables.bake.TableBake`, a
LUT output's bake, an RGL output's fields (:func:`rgl_fields`), and :class:`Staged`: a
finished output under temporary names, renamed into place when its manifest entry is
journalled (:mod:`brdfgen.scene.record`).
"""

from __future__ import annotations

import contextlib
import secrets
from pathlib import Path

from .. import lut
from ..cl.runtime import get_runtime
from ..errors import BrdfgenError
from ..io import write
from ..io.atomic import temp_name
from ..lut.model import packed_model_lut
from ..tables.fingerprint import fingerprint_file
from ..tables.sinks import rename_into_place
from ..tables.bake import DEFAULT_CHUNK_BYTES, IN_MEMORY_LIMIT, TableBake, check_request
from ..tables.spec import TableSpec, table_spec, verified_symmetries
from .errors import SceneError
from .outputs import LutOutput, RGLOutput, TableOutput

__all__ = ["device_identity", "runtime_identity", "check_precisions", "ModelLuts",
           "verified_spec", "table_bake", "bake_lut_dataset", "write_lut", "Staged",
           "staged_name", "stage_dataset", "rgl_fields", "write_rgl", "stage_rgl",
           "output_calibration"]


def runtime_identity(rt) -> dict:
    """{device, device_id} of a runtime's OpenCL device: its name, and the name with
    platform and driver versions — what bit-identical output is promised for."""
    d = rt.device
    return {"device": rt.name,
            "device_id": f"{rt.name} | {d.platform.version.strip()} | driver "
                         f"{d.driver_version.strip()}"}


def device_identity(device=None) -> dict:
    """:func:`runtime_identity` of a device spec (:func:`brdfgen.cl.runtime.get_runtime`)."""
    return runtime_identity(get_runtime(device))


def check_precisions(rt, outputs, file) -> None:
    """Refuse, before any work, a table (or RGL) output whose precision the device lacks
    (float64 without cl_khr_fp64): SceneError naming its ``precision`` key."""
    for out in outputs:
        if isinstance(out, (TableOutput, RGLOutput)):
            try:
                rt.check_precision(out.precision)
            except BrdfgenError as exc:
                raise SceneError(file, f"{out.label}.precision", str(exc)) from None


class ModelLuts:
    """The model LUTs the outputs' options need (:func:`brdfgen.lut.model.packed_model_lut`, the
    one model-LUT source), fetched once per run: the shared node of the dependency graph,
    kept as the packed arrays the kernels take."""

    def __init__(self):
        self.packed: dict = {}

    def get(self, names) -> dict | None:
        """name -> packed array for ``names`` (None when there are none)."""
        if not names:
            return None
        for n in names:
            if n not in self.packed:
                self.packed[n] = packed_model_lut(n)
        return {n: self.packed[n] for n in names}


def output_calibration(out: TableOutput, device=None, progress: bool = True):
    """The brdfgen.calibrated.Calibration of a calibrated table output (None for the
    analytic model): computed once per material, options and settings, then read from
    the on-disk cache (docs/calibrated.md)."""
    if out.model == "analytic":
        return None
    from ..calibrated import calibrate
    return calibrate(out.material, out.calibration, out.options, device, progress)


def verified_spec(out: TableOutput, device=None, luts=None) -> TableSpec:
    """The spec the output's table is baked with: its symmetry claims checked numerically
    on the device (of the calibrated model for a calibrated output).  When they hold, that
    is the spec :func:`~brdfgen.scene.load.load_scene` built; it is built again only with
    fewer folds (a claim failed, with a warning) or for MERL's inexact fold (whose warning
    belongs to the bake)."""
    kept = verified_symmetries(out.material, out.options, out.spec.symmetries, device, luts,
                               output_calibration(out, device))
    if kept == tuple(out.spec.symmetries) and not out.spec.inexact_folds:
        return out.spec
    return table_spec(out.material, out.resolution, out.parameterization, out.options,
                      format=out.format, allow_inexact_fold=out.allow_inexact_fold,
                      symmetries=kept)


def table_bake(out: TableOutput, device, model_luts: ModelLuts, device_name: str, *,
               path=None, resume: bool = True, budget: tuple | None = None,
               progress: bool = True) -> TableBake:
    """The :class:`~brdfgen.tables.bake.TableBake` of a table output into ``path``
    (default: its own): the spec checked on ``device`` (:func:`verified_spec`), the model
    LUTs it needs from the run's ``model_luts``, ``device_name`` recorded in the file.
    budget: (chunk_bytes, memory_limit) of the bake; None: the one the output was
    validated with (the baker's defaults for an output rebuilt from a manifest).
    A calibrated output's calibration is computed here, on ``device``, or read from the
    cache (progress: its progress bar).

    The sizes are those :func:`~brdfgen.scene.load.load_scene` checked; the request is
    checked again only where the bake differs from what was checked: a claimed symmetry
    failed on the device (the table is unfolded, so larger), another budget, or an output
    not checked yet.
    """
    packed = model_luts.get(out.options.luts_for(out.material))
    spec = verified_spec(out, device, packed)
    if budget is None:
        budget = out.budget or (DEFAULT_CHUNK_BYTES, IN_MEMORY_LIMIT)
    plan = out.plan
    if plan is None or tuple(budget) != out.budget or spec != out.spec:
        plan = check_request(out.material, spec, out.format, out.options, out.precision,
                             *budget)
    return TableBake(out.material, spec, out.path if path is None else Path(path),
                     out.format, out.options, out.precision, device_name, plan, luts=packed,
                     resume=resume, calibration=output_calibration(out, device, progress))


def bake_lut_dataset(out: LutOutput, device=None, progress: bool = False):
    """The Dataset of a LUT output: ``brdfgen.lut.bake_lut(name, resolution, samples,
    device, **switches)``; progress: a progress bar on stderr (brdfgen.progress)."""
    if not progress:
        return lut.bake_lut(out.name, **dict(out.params, device=device))
    from ..progress import Progress
    with Progress(None, f"baking {out.name}") as bar:
        return lut.bake_lut(out.name, **dict(out.params, device=device), progress=bar)


def write_lut(out: LutOutput, path: Path, device=None, progress: bool = False) -> None:
    """Bake a LUT output and write it to ``path`` (atomically, brdfgen.io)."""
    write(path, bake_lut_dataset(out, device, progress), format=out.format)


def staged_name(path: Path) -> Path:
    """A fresh temporary name beside ``path`` for its next version:
    ``.brdfgen-tmp-NAME.<16 hex>.part<extension>`` (the extension kept: brdfgen.io picks
    the reader by it)."""
    path = Path(path)
    # NAME shortened where the name limit needs it (brdfgen.io.atomic.temp_name), room
    # left for the staged file's ".json" sidecar
    return temp_name(path, f".{secrets.token_hex(8)}.part{path.suffix}", len(".json"))


def _sidecar(path: Path) -> Path:
    return Path(str(path) + ".json")


class Staged:
    """A finished output under a temporary name (:func:`staged_name`), with its sidecar
    (``<tmp>.json``, npy and MERL) if it has one: :meth:`fingerprint` reads it back,
    :meth:`publish` renames the sidecar, then the data file, into place."""

    def __init__(self, tmp: Path, path: Path):
        self.tmp, self.path = Path(tmp), Path(path)

    def _renames(self) -> list:
        side = _sidecar(self.tmp)
        pairs = [(side, _sidecar(self.path))] if side.exists() else []
        return pairs + [(self.tmp, self.path)]

    def fingerprint(self) -> dict:
        """The fingerprint the manifest records (the file as brdfgen.io reads it)."""
        return fingerprint_file(self.tmp)

    def staged_state(self) -> dict:
        """{size, mtime_ns} of the data file, which the rename keeps."""
        st = self.tmp.stat()
        return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}

    def publish(self) -> None:
        for src, dst in self._renames():
            rename_into_place(src, dst)

    def abandon(self) -> None:
        for src, _ in self._renames():
            with contextlib.suppress(FileNotFoundError):
                src.unlink()


def stage_dataset(path: Path, ds, fmt: str) -> Staged:
    """``ds`` written (brdfgen.io, format ``fmt``) under a temporary name beside ``path``."""
    staged = Staged(staged_name(path), path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        write(staged.tmp, ds, format=fmt)
    except BaseException:
        staged.abandon()
        raise
    return staged


def rgl_fields(out: RGLOutput, device=None) -> dict:
    """The fields of an RGL output's ``.bsdf`` file, in memory
    (:func:`brdfgen.io.rgl.material_fields` with the output's request; the symmetries
    are checked on ``device`` before the file folds by them)."""
    from ..io import rgl
    return rgl.material_fields(out.material, out.resolution, out.options,
                               spectral=out.spectral, wavelength_step=out.wavelength_step,
                               ndf=out.ndf, reduction=out.reduction, device=device,
                               precision=out.precision)


def write_rgl(out: RGLOutput, path: Path, device=None) -> None:
    """Make an RGL output's file and write it to ``path`` (atomically)."""
    from ..io import rgl
    rgl.write_fields(path, rgl_fields(out, device))


def stage_rgl(path: Path, fields: dict) -> Staged:
    """The fields of an RGL file written under a temporary name beside ``path``."""
    from ..io import rgl
    staged = Staged(staged_name(path), path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        rgl.write_fields(staged.tmp, fields)
    except BaseException:
        staged.abandon()
        raise
    return staged
