"""Table specs: which angles a dense BRDF table samples, and which symmetries fold them.

Two parameterisations (docs/design.md §3):

``rusinkiewicz`` (default)
    (θh, φh, θd, φd), Rusinkiewicz 1998 half/difference angles (kernels/table_param.h).
    θh ∈ [0, π/2] with MERL's sqrt warp (bins crowd toward the specular peak θh = 0),
    θd ∈ [0, π/2] linear, φh and φd azimuths.
``spherical``
    (θi, φi, θo, φo): the two directions' own angles, θ ∈ [0, π/2] linear.

Every axis samples cell centres (MERL's bins; docs/formats.md, MERL).

Symmetries (:func:`table_symmetries`), each a map T of direction pairs with f(T(wi, wo)) =
f(wi, wo), claimed only where the material and options really have it:

``isotropy``
    rotation of both directions about the normal by any angle: every interface has
    α_x = α_y.  The table drops φh (resp. φi: φo is then the azimuth of wo relative to wi)
    and is 3D; this is detected, not configured.
``half_turn``
    rotation by π about the normal, (x, y, z) → (−x, −y, z).  Every stack of anisotropic
    GGX interfaces has it whatever the rotations: D, Λ and Fresnel depend on the slope only
    through quadratic forms and dot products, which a point reflection of the tangent plane
    keeps (and the layered model's covariances are quadratic forms too).  Folds φh (resp.
    φi) to [0, π).
``mirror``
    reflection of both directions in the xz plane, y → −y; claimed for isotropic stacks
    (an isotropic stack is symmetric about every plane through the normal).  In
    Rusinkiewicz angles it is (φh, φd) → (−φh, −φd) (the frame rotations commute with the
    mirror up to the sign of φ), so an isotropic table needs φd ∈ [0, π] only.
``reciprocity``
    f(wi, wo) = f(wo, wi), i.e. φd → φd + π.  Holds for a single interface whose lobe is
    the exact microfacet BRDF (Fresnel at the half vector) and for the options with
    ``ModelOptions.reciprocal`` (the half-vector-driven recursion); the default
    view-driven layered model is **not** reciprocal.  Folds φd to [0, π).

Folds: an isotropic Rusinkiewicz table stores φd over [0, π) (periodic, MERL's range) when
the material is reciprocal, else over [0, π] by the mirror (exact, not periodic).  MERL's
``.binary`` fixes φd ∈ [0, π) and every MERL reader folds φd < 0 by +π, which is exact only
with reciprocity; for a non-reciprocal material :func:`table_spec` therefore **refuses**
format ``merl`` (InputError) unless ``allow_inexact_fold=True``, which bakes it anyway
with a :class:`~brdfgen.material.BrdfgenWarning` and records the fold as inexact.

Before a spec folds by a symmetry, :func:`verify_symmetries` checks it numerically on a
few hundred direction pairs with the device evaluation of the same material and options;
a claim that fails is dropped with a warning (the table is then unfolded, still exact).

Why one module of ~550 lines: the parameterisations, their folds and the symmetry claims
checked on the device are one concept (which cells a table holds); every fold is decided
against the others.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..cl.runtime import get_runtime
from ..errors import InputError, external_stacklevel
from ..estimate import BakeEstimate
from ..io.dataset import Axis
from ..material import BrdfgenWarning, Material
from ..model import device_brdf
from ..options import ModelOptions
from ..reference.table_param import TABLE_INVALID, TABLE_PARAM_RUSINKIEWICZ, \
    TABLE_PARAM_SPHERICAL, table_trig

__all__ = ["PARAMETERIZATIONS", "SYMMETRIES", "CHANNELS", "MAX_CELLS", "MAX_AXIS_SAMPLES",
           "TableSpec", "table_spec", "table_symmetries", "is_reciprocal",
           "symmetry_transform", "symmetry_test_pairs", "verify_symmetries",
           "verified_symmetries", "default_resolution", "TABLE_RATES"]

PARAMETERIZATIONS = ("rusinkiewicz", "spherical")
SYMMETRIES = ("isotropy", "half_turn", "mirror", "reciprocity")
CHANNELS = ("R", "G", "B")
#: The kernel indexes cells with 32-bit unsigned integers.
MAX_CELLS = (1 << 32) - 1
#: Samples per axis: 2^16 resolves 0.0014° over π/2, finer than any measured BRDF, and
#: keeps the per-axis arrays built before the bake (sample angles, the kernel's cos/sin
#: table) under 2 MiB; the check comes before they are built.
MAX_AXIS_SAMPLES = 1 << 16
#: Rate constants of :meth:`TableSpec.estimate` (float32): seconds per cell and interface
#: of each evaluation path of brdfgen.tables.kernel -- "rows" the row kernel, "cells" the
#: per-cell kernel (lobe cache), "recursion" the exact recursion in every cell -- bytes
#: written per second, and a bake's fixed cost.  From docs/performance.md (`brdfgen bench
#: perf` on the idle reference machine, PoCL 3.0 CPU device, 2 cores: row kernel 0.43 s
#: for 2.6e8 cells x 3 interfaces, per-cell kernel 2.23e7 cells/s and recursion 1.2e6
#: cells/s for 3 interfaces, 0.35 GB/s written with fsync); the fixed cost (0.013-0.021 s
#: fitted) and the float64 factor of the per-cell kernel (1.12) from
#: scripts/calibrate_estimates.py, which re-measures all of them (under the shared
#: machine's load its disk bakes took 0.57-0.98 of the estimates).
#: "refracted": the refracted lobes' per-cell evaluation (issue 13; 16.4e6 cells of the
#: three-interface table end to end in 30.4 s, docs/accuracy.md "The bake-time trade");
#: "refracted_rows": their row evaluation (kernels/refracted_rows.h; the standard table of
#: the three-interface stack end to end in 53.8 s, the same section, less the write time).
TABLE_RATES = {"seconds_per_cell_interface": {"rows": 5.5e-10, "cells": 1.5e-8,
                                              "recursion": 2.8e-7, "refracted": 6.1e-7,
                                              "refracted_rows": 5.7e-8},
               "write_bytes_per_second": 3.5e8, "fixed_seconds": 0.02, "float64_factor": 1.2}
#: MERL's fixed layout (θh, θd, φd) (docs/formats.md, MERL).
MERL_RESOLUTION = (90, 90, 180)
#: Largest deviation |f(T x) − f(x)| / max(|f|) a verified symmetry may show
#: (device evaluation in float64; float32 devices get the float32 bound).
SYMMETRY_TOLERANCE = {"float64": 1e-7, "float32": 2e-3}

HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi
_AXIS_NAMES = {
    "rusinkiewicz": ("theta_h", "phi_h", "theta_d", "phi_d"),
    "spherical": ("theta_i", "phi_i", "theta_o", "phi_o"),
}
#: index (in the 4 logical axes) of the azimuth isotropy drops
_DROPPED_AZIMUTH = 1


def _options(options) -> ModelOptions:
    return ModelOptions.coerce(options)


def is_reciprocal(material: Material, options: ModelOptions | None = None) -> bool:
    """Whether f(wi, wo) = f(wo, wi) for this material under these options: always with
    the half-vector-driven recursion (``options.reciprocal``); otherwise only for a single
    interface evaluated as the exact microfacet lobe (D G2 F(wi·h) / 4 cos θi cos θo is
    symmetric in wi, wo)."""
    options = _options(options)
    return options.reciprocal or not options.runs_recursion(material)


def table_symmetries(material: Material, options: ModelOptions | None = None) -> tuple:
    """The symmetries (names from :data:`SYMMETRIES`, in that order) that the material
    has under these options, by construction; see the module docstring for each."""
    have = {"half_turn"}
    if material.is_isotropic:
        have |= {"isotropy", "mirror"}
    if is_reciprocal(material, options):
        have.add("reciprocity")
    return tuple(s for s in SYMMETRIES if s in have)


# -- numerical checks -------------------------------------------------------------------

def _rotate_z(w, angle):
    c, s = np.cos(angle), np.sin(angle)
    c, s = np.asarray(c)[..., None], np.asarray(s)[..., None]
    x, y, z = w[..., 0:1], w[..., 1:2], w[..., 2:3]
    return np.concatenate([c * x - s * y, s * x + c * y, z], -1)


def symmetry_transform(name: str, wi, wo, angle=None):
    """The direction-pair map of symmetry ``name``: (wi, wo) -> (wi', wo') with
    f(wi', wo') = f(wi, wo) when the material has it.  angle: rotation about z for
    ``isotropy`` (radians, broadcast over pairs; default 1 rad)."""
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    if name == "isotropy":
        a = 1.0 if angle is None else angle
        return _rotate_z(wi, a), _rotate_z(wo, a)
    if name == "half_turn":
        flip = np.array([-1.0, -1.0, 1.0])
        return wi * flip, wo * flip
    if name == "mirror":
        flip = np.array([1.0, -1.0, 1.0])
        return wi * flip, wo * flip
    if name == "reciprocity":
        return wo.copy(), wi.copy()
    raise InputError("symmetry", f"{name!r} is not one of {', '.join(SYMMETRIES)}")


def symmetry_test_pairs(rng, n: int):
    """n direction pairs for symmetry checks: half uniform on the upper hemisphere, half
    near the mirror configuration (half vectors within 0.6°-45° of the normal, where
    peaked lobes carry their value), all at least 1° above the horizon."""
    def hemisphere(m):
        w = rng.normal(size=(m, 3))
        w /= np.linalg.norm(w, axis=1)[:, None]
        w[:, 2] = np.abs(w[:, 2])
        return w
    out_i, out_o, have = [], [], 0
    floor = math.sin(math.radians(1.0))
    while have < n:
        m = 4 * n
        wi = hemisphere(m)
        wo = hemisphere(m)
        spread = 10.0 ** rng.uniform(-2.0, 0.0, m // 2)
        h = np.concatenate([rng.normal(size=(m // 2, 2)) * spread[:, None],
                            np.ones((m // 2, 1))], 1)
        h /= np.linalg.norm(h, axis=1)[:, None]
        wo[: m // 2] = 2.0 * np.sum(wi[: m // 2] * h, 1)[:, None] * h - wi[: m // 2]
        ok = (wi[:, 2] > floor) & (wo[:, 2] > floor)
        out_i.append(wi[ok])
        out_o.append(wo[ok])
        have += int(ok.sum())
    return np.concatenate(out_i)[:n], np.concatenate(out_o)[:n]


def verify_symmetries(material: Material, options=None, symmetries=None, device=None,
                      n: int = 384, seed: int = 20240607, luts=None,
                      calibration=None) -> dict:
    """Largest relative deviation max|f(T x) − f(x)| / max|f(x)| of each symmetry over
    ``n`` pairs (:func:`symmetry_test_pairs`), from the device evaluation of the material
    with these options (float64 when the device has it), or of its calibrated model with
    ``calibration`` (a brdfgen.calibrated.Calibration).  luts: packed LUTs the options
    need (default: the model's own, :func:`brdfgen.lut.model_luts`).  Returns name ->
    deviation."""
    options = _options(options)
    symmetries = table_symmetries(material, options) if symmetries is None else symmetries
    rt = get_runtime(device)
    precision = "float64" if rt.has_fp64 else "float32"
    rng = np.random.default_rng(seed)
    wi, wo = symmetry_test_pairs(rng, n)
    def brdf(a, b):
        if calibration is not None:
            from ..calibrated.model import run_calibrated
            return run_calibrated(material, options, calibration.pack(), a, b, precision,
                                  device, luts)
        return device_brdf(material, a, b, options, precision, device, luts)

    base = brdf(wi, wo)
    scale = max(float(np.max(np.abs(base))), 1e-30)
    out = {}
    for name in symmetries:
        angle = rng.uniform(0.0, TWO_PI, n) if name == "isotropy" else None
        ti, to = symmetry_transform(name, wi, wo, angle)
        got = brdf(ti, to)
        out[name] = float(np.max(np.abs(got - base)) / scale)
    return out


def _verified(material, options, claims, device, luts, calibration=None) -> tuple:
    if not claims:
        return claims
    dev = verify_symmetries(material, options, claims, device, luts=luts,
                            calibration=calibration)
    tol = SYMMETRY_TOLERANCE["float64" if get_runtime(device).has_fp64 else "float32"]
    kept = []
    for name in claims:
        if dev[name] <= tol:
            kept.append(name)
        else:
            warnings.warn(f"material {material.name!r}: the {name} symmetry claimed for it "
                          f"fails numerically (deviation {dev[name]:.3g} > {tol:g}); the "
                          "table is baked without that fold", BrdfgenWarning,
                          stacklevel=external_stacklevel())
    return tuple(kept)


def verified_symmetries(material: Material, options=None, claims=(), device=None,
                        luts=None, calibration=None) -> tuple:
    """The symmetries of ``claims`` (e.g. the ``symmetries`` of a spec built with
    ``verify=False``) that hold numerically on the device (:func:`verify_symmetries`; of
    the calibrated model with ``calibration``); a failing one is dropped with a warning, as
    :func:`table_spec` does when it verifies."""
    return _verified(material, _options(options), tuple(claims), device, luts, calibration)


# -- the spec ---------------------------------------------------------------------------

def theta_h_axis(n: int) -> Axis:
    """θh ∈ [0, π/2], MERL's sqrt warp: bin j covers θh ∈ [(j/n)², ((j+1)/n)²]·π/2."""
    return Axis.regular("theta_h", 0.0, HALF_PI, n, warp="sqrt")


def polar_axis(name: str, n: int) -> Axis:
    """A polar angle (θd, θi, θo) over [0, π/2], linear."""
    return Axis.regular(name, 0.0, HALF_PI, n)


def azimuth_axis(name: str, n: int, hi: float, periodic: bool) -> Axis:
    """An azimuth over [0, hi): periodic with period hi, or over [0, hi] clamped (a
    mirror fold's range, whose ends are the mirror lines)."""
    return Axis.regular(name, 0.0, hi, n, periodic=periodic)


@dataclass(frozen=True, eq=False)
class TableSpec:
    """What a dense table samples.

    parameterization: "rusinkiewicz" or "spherical".  axes: the data axes (3 for an
    isotropic material, 4 otherwise) in order.  folds: the symmetries the φ ranges are
    folded by.  symmetries: every symmetry the material has (recorded, not all used).
    inexact_folds: folds applied although the material lacks the symmetry (only MERL with
    ``allow_inexact_fold``).  Values are f in 1/sr without the cosine; cells whose pair has
    a direction at or below the horizon hold ``invalid_value`` (negative = no value).
    """

    parameterization: str
    axes: tuple
    folds: tuple = ()
    symmetries: tuple = ()
    inexact_folds: tuple = ()
    channels: tuple = CHANNELS
    invalid_value: float = TABLE_INVALID
    extra: dict = field(default_factory=dict)

    @property
    def names(self) -> tuple:
        return tuple(a.name for a in self.axes)

    @property
    def shape(self) -> tuple:
        return tuple(a.values.size for a in self.axes)

    @property
    def n_cells(self) -> int:
        """Cells per channel, exact (Python integers: numpy's int64 product wraps)."""
        return math.prod(self.shape)

    @property
    def is_isotropic(self) -> bool:
        return len(self.axes) == 3

    @property
    def param_code(self) -> int:
        return TABLE_PARAM_RUSINKIEWICZ if self.parameterization == "rusinkiewicz" \
            else TABLE_PARAM_SPHERICAL

    def logical_values(self) -> list:
        """Sample angles of the 4 logical axes of table_param.h (the dropped azimuth of
        an isotropic table is the single angle 0)."""
        vals = [a.values for a in self.axes]
        if self.is_isotropic:
            vals.insert(_DROPPED_AZIMUTH, np.zeros(1))
        return vals

    def logical_sizes(self) -> tuple:
        return tuple(v.size for v in self.logical_values())

    def trig(self) -> np.ndarray:
        """The kernel's per-axis cos/sin table (float64; cast to the bake precision)."""
        return table_trig(self.logical_values())

    def nbytes(self, dtype) -> int:
        """Bytes of the table's values in ``dtype`` (exact; a file adds its header)."""
        return self.n_cells * len(self.channels) * np.dtype(dtype).itemsize

    def check_limits(self) -> None:
        """InputError naming ``resolution`` unless every axis has at most
        :data:`MAX_AXIS_SAMPLES` samples and the table at most :data:`MAX_CELLS` cells."""
        _check_sizes(self.shape, self.describe())

    def estimate(self, precision: str = "float32", evaluation: str = "rows",
                 interfaces: int = 1) -> BakeEstimate:
        """Exact cells and bytes of the table's values and the estimated bake time
        (:data:`TABLE_RATES`) with the given evaluation path ("rows", "cells", "refracted",
        "recursion") for a stack of ``interfaces`` interfaces; the output's file format
        adds at most its header.  :func:`brdfgen.tables.bake.estimate_table_bake` picks
        the evaluation."""
        if evaluation not in TABLE_RATES["seconds_per_cell_interface"]:
            raise InputError("evaluation", f"{evaluation!r} is not one of "
                             f"{', '.join(TABLE_RATES['seconds_per_cell_interface'])}")
        if precision not in ("float32", "float64"):
            raise InputError("precision", f"{precision!r} is not one of float32, float64")
        cells = self.n_cells
        nbytes = self.nbytes(precision)
        per_cell = TABLE_RATES["seconds_per_cell_interface"][evaluation] * max(1, interfaces)
        if precision == "float64":
            per_cell *= TABLE_RATES["float64_factor"]
        seconds = TABLE_RATES["fixed_seconds"] + cells * per_cell + \
            nbytes / TABLE_RATES["write_bytes_per_second"]
        return BakeEstimate(cells, nbytes, cells, seconds,
                            f"{evaluation} evaluation, {max(1, interfaces)} interface(s), "
                            f"{precision}: TABLE_RATES (scripts/calibrate_estimates.py)")

    def describe(self) -> str:
        dims = "×".join(str(n) for n in self.shape)
        return f"{self.parameterization} {dims} ({', '.join(self.names)})"

    def table_meta(self) -> dict:
        """The ``meta["table"]`` entry of a baked file (layout-independent facts)."""
        return {"parameterization": self.parameterization, "folds": list(self.folds),
                "symmetries": list(self.symmetries), "inexact_folds": list(self.inexact_folds),
                "invalid_value": self.invalid_value,
                "invalid": "negative values: no value (a direction of the cell's pair is at "
                           "or below the horizon)",
                "units": "1/sr", "cosine_weighted": False,
                "values_at": "cell centres of every axis (in its warped coordinate)",
                **self.extra}

    def to_json(self) -> dict:
        return {**self.table_meta(), "axes": [a.to_json() for a in self.axes],
                "channels": list(self.channels)}

    def __eq__(self, other) -> bool:
        return isinstance(other, TableSpec) and self.to_json() == other.to_json()

    __hash__ = None


def _check_sizes(res, what: str) -> None:
    """Each sample count at most MAX_AXIS_SAMPLES, their exact product at most MAX_CELLS."""
    for i, n in enumerate(res):
        if n > MAX_AXIS_SAMPLES:
            raise InputError(f"resolution[{i}]", f"{n} samples; at most {MAX_AXIS_SAMPLES} "
                             "(2^16) per axis are supported")
    cells = math.prod(res)
    if cells > MAX_CELLS:
        raise InputError("resolution", f"{what} has {cells} cells; at most {MAX_CELLS} "
                         "(2^32 − 1, the kernel's cell index) are supported")


def default_resolution(parameterization: str, isotropic: bool) -> tuple:
    """1°-class default sample counts: (90, 180, 90, 180), or (90, 90, 180) isotropic."""
    return (90, 90, 180) if isotropic else (90, 180, 90, 180)


def _resolution(resolution, isotropic: bool, parameterization: str, name: str) -> tuple:
    if resolution is None:
        return default_resolution(parameterization, isotropic)
    if isinstance(resolution, (str, bytes)) or not hasattr(resolution, "__len__"):
        raise InputError("resolution", f"expected a list of sample counts, got {resolution!r}")
    res = list(resolution)
    for i, n in enumerate(res):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError(f"resolution[{i}]", f"sample counts must be integers >= 1, "
                             f"got {n!r}")
    axes = _AXIS_NAMES[parameterization]
    if isotropic:
        if len(res) == 4:
            # isotropy is detected, not configured: a 4-entry resolution written for the
            # anisotropic case drops its azimuth entry with the axis.
            del res[_DROPPED_AZIMUTH]
        if len(res) != 3:
            raise InputError("resolution", f"{name} is isotropic: give 3 sample counts "
                             f"({', '.join(a for i, a in enumerate(axes) if i != 1)}) or 4, "
                             f"got {len(res)}")
    elif len(res) != 4:
        raise InputError("resolution", f"{name} is anisotropic: give 4 sample counts "
                         f"({', '.join(axes)}), got {len(res)}")
    res = tuple(int(n) for n in res)
    # before any axis is built: [4e8, 1, 1, 1] would otherwise take 13.6 GB of sample
    # arrays, and 65536^4 cells wrap numpy's int64 product to 0
    _check_sizes(res, f"{parameterization} {'×'.join(map(str, res))}")
    return res


def table_spec(material: Material, resolution=None, parameterization: str = "rusinkiewicz",
               options=None, *, format: str | None = None, allow_inexact_fold: bool = False,
               verify: bool = True, device=None, luts=None, symmetries=None,
               calibration=None) -> TableSpec:
    """The spec of ``material``'s dense table.

    resolution: sample counts in the parameterisation's axis order — 4 for an anisotropic
    material, 3 (or 4, the azimuth entry then ignored) for an isotropic one, whose table
    drops φh / φi; default :func:`default_resolution`.  format: "merl" enforces MERL's
    fixed layout (isotropic, rusinkiewicz, 90 × 90 × 180, φd ∈ [0, π)).  verify: check
    every symmetry numerically on the device before folding by it -- of the calibrated
    model when ``calibration`` (a brdfgen.calibrated.Calibration) is given: it has the
    analytic model's symmetries by construction (docs/calibrated.md).  symmetries: the ones
    already checked (:func:`verified_symmetries`): folded by without checking again.
    """
    if not isinstance(material, Material):
        raise InputError("material", f"expected a brdfgen.Material, got "
                         f"{type(material).__name__}")
    if parameterization not in PARAMETERIZATIONS:
        raise InputError("parameterization", f"{parameterization!r} is not one of "
                         f"{', '.join(PARAMETERIZATIONS)}")
    options = _options(options)
    claims = table_symmetries(material, options)
    if format != "merl":
        # counts and sizes checked before the device checks any symmetry
        _resolution(resolution, "isotropy" in claims, parameterization, material.name)
    if symmetries is not None:
        syms, verify = tuple(symmetries), True
    else:
        syms = _verified(material, options, claims, device, luts, calibration) if verify \
            else claims
    iso = "isotropy" in syms
    inexact = ()
    if format == "merl":
        syms, inexact = _merl_checks(material, syms, parameterization, resolution,
                                     allow_inexact_fold)
        resolution = MERL_RESOLUTION
    res = _resolution(resolution, iso, parameterization, material.name)
    if parameterization == "rusinkiewicz":
        axes, folds = _rusinkiewicz_axes(res, syms, inexact)
    else:
        axes, folds = _spherical_axes(res, syms)
    spec = TableSpec(parameterization, tuple(axes), folds, claims if not verify else syms,
                     inexact)
    spec.check_limits()
    return spec


def _merl_checks(material, syms, parameterization, resolution, allow_inexact_fold):
    if "isotropy" not in syms:
        raise InputError("format", f"merl holds isotropic tables only and {material.name!r} "
                         "is anisotropic (an interface has alpha_x != alpha_y); use merl4d")
    if parameterization != "rusinkiewicz":
        raise InputError("parameterization", "merl is a Rusinkiewicz (θh, θd, φd) table; "
                         f"got {parameterization!r}")
    if resolution is not None and _resolution(resolution, True, parameterization,
                                              material.name) != MERL_RESOLUTION:
        raise InputError("resolution", f"MERL's layout is fixed at 90 × 90 × 180 (θh, θd, "
                         f"φd); got {list(resolution)}")
    if "reciprocity" in syms:
        return syms, ()
    msg = (f"{material.name!r} with these options is not reciprocal (f(wi, wo) != f(wo, wi): "
           "the view-driven layered recursion), but MERL stores φd over [0, π) and every MERL "
           "reader folds φd < 0 by +π, which assumes reciprocity")
    if not allow_inexact_fold:
        raise InputError("format", msg + "; use merl4d/exr/npy (exact: φd over [0, π] by the "
                         "mirror symmetry), options.cosine = 'half' (reciprocal), or "
                         "allow_inexact_fold = true to write it anyway")
    warnings.warn(msg + "; writing it anyway (allow_inexact_fold): lookups with φd < 0 will "
                  "be off by the model's non-reciprocity", BrdfgenWarning,
                  stacklevel=external_stacklevel())
    return syms, ("reciprocity",)


def _rusinkiewicz_axes(res, syms, inexact):
    folds = []
    axes = [theta_h_axis(res[0])]
    if "isotropy" in syms:
        folds.append("isotropy")
        n_td, n_pd = res[1], res[2]
    else:
        if "half_turn" in syms:
            folds.append("half_turn")
            axes.append(azimuth_axis("phi_h", res[1], math.pi, True))
        else:
            axes.append(azimuth_axis("phi_h", res[1], TWO_PI, True))
        n_td, n_pd = res[2], res[3]
    axes.append(polar_axis("theta_d", n_td))
    if "reciprocity" in syms or "reciprocity" in inexact:
        folds.append("reciprocity")
        axes.append(azimuth_axis("phi_d", n_pd, math.pi, True))
    elif "mirror" in syms and "isotropy" in syms:
        folds.append("mirror")
        axes.append(azimuth_axis("phi_d", n_pd, math.pi, False))
    else:
        axes.append(azimuth_axis("phi_d", n_pd, TWO_PI, True))
    return axes, tuple(folds)


def _spherical_axes(res, syms):
    folds = []
    if "isotropy" in syms:
        folds.append("isotropy")
        axes = [polar_axis("theta_i", res[0]), polar_axis("theta_o", res[1])]
        if "mirror" in syms:
            folds.append("mirror")
            axes.append(azimuth_axis("phi_o", res[2], math.pi, False))
        else:
            axes.append(azimuth_axis("phi_o", res[2], TWO_PI, True))
        return axes, tuple(folds)
    axes = [polar_axis("theta_i", res[0])]
    if "half_turn" in syms:
        folds.append("half_turn")
        axes.append(azimuth_axis("phi_i", res[1], math.pi, True))
    else:
        axes.append(azimuth_axis("phi_i", res[1], TWO_PI, True))
    axes += [polar_axis("theta_o", res[2]), azimuth_axis("phi_o", res[3], TWO_PI, True)]
    return axes, tuple(folds)
