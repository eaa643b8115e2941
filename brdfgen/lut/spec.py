"""A LUT is a declared spec, not a loop in a script (issue 3).

:class:`LUTSpec` names everything that determines a LUT's bytes -- the integrand, every
axis with its range, warp, sampling and resolution, the channels, the stored dtype, the
estimator and its sample count, the compute precision -- and :meth:`LUTSpec.resolve`
applies user choices (resolution, samples, switches) to a catalogue entry, validating
each at the boundary (docs/design.md §7).  The resolved spec's JSON travels into every file
written (``Dataset.meta["lut"]``) and its hash keys caches.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field

from ..errors import InputError
from ..estimate import BakeEstimate, format_seconds
from ..io.dataset import SAMPLINGS, WARPS, axis_values
from ..reference.lut_integrands import LUT_FGD_MOMENTS
from ..reference.lut_quadrature import LUT_PHI_BREAKS, LUT_PSI_BREAKS

__all__ = ["AxisSpec", "Switch", "LUTSpec", "ESTIMATOR", "MAX_CELLS", "MAX_SAMPLES",
           "MAX_NODES", "RULE_PIECES", "LUT_RATES"]

#: The quadrature every LUT uses (docs/luts.md §2, kernels/lut_quadrature.h).
ESTIMATOR = ("deterministic product Gauss-Legendre rule over microfacet normals h: "
             "psi = atan(tan(theta_h)/alpha) (flattens D cos(theta_h)), half-angle tangents "
             "t = tan(psi/2), u = tan(phi_h/2); phi_h in [0, pi] and each ray split at the "
             "closed-form kinks (reflection/refraction horizon, critical angle) and graded "
             "toward grazing layers; order-n Gauss-Legendre composed with a smoothstep in "
             "every piece")

#: Upper bounds that keep a bake finite (cells of one LUT, Gauss order).
MAX_CELLS = 1 << 25
MAX_SAMPLES = 64
MAX_AXIS = 8192
#: Pieces of the rule per cell integral (kernels/lut_quadrature.h): two quarter turns of
#: LUT_PHI_BREAKS + 1 azimuth pieces, each ray LUT_PSI_BREAKS + 1 radial pieces; each
#: piece is a samples × samples Gauss product.
RULE_PIECES = 2 * (LUT_PHI_BREAKS + 1) * (LUT_PSI_BREAKS + 1)
#: Most quadrature nodes one LUT may take (:meth:`LUTSpec.quadrature_nodes`): 2^40, about
#: 1024 × 1024 cells at 64 samples, some 9 minutes for dfg at :data:`LUT_RATES` (FGD's
#: integrand, 4x slower per node, some 40 minutes); the catalogue's defaults take 4e7 to
#: 4e9 nodes.
MAX_NODES = 1 << 40
#: Rate constants of :meth:`LUTSpec.estimate`: seconds per quadrature node for each
#: integrand kind (an ``_avg`` LUT runs its base kind's integrals) and a bake's fixed cost.
#: From docs/performance.md's LUT table (`brdfgen bench perf` on the idle reference
#: machine, PoCL 3.0 CPU device, 2 cores, the catalogue's default specs at 12 samples:
#: dfg 0.30 s, dfg_multiscatter 0.26 s, fgd 2.05 s, kulla_conty 0.04 s,
#: kulla_conty_dielectric 3.34 s, tir 2.41 s) divided by their node counts;
#: scripts/calibrate_estimates.py re-measures them (on the shared machine under load it
#: measures 1.5-3.6x slower).  dielectric_avg, which perf did not time, is 2.6 times
#: dielectric's rate: their ratio in one calibrate_estimates run (side by side, so the
#: load cancels).
LUT_RATES = {"seconds_per_node": {"albedo": 5.4e-10, "dfg": 5.0e-10, "dfg_multiscatter": 4.4e-10,
                                  "dielectric": 1.4e-9, "dielectric_avg": 3.7e-9,
                                  "tir": 6.8e-10, "fgd": 2.1e-9},
             "fixed_seconds": 0.01}
_DTYPE_BYTES = {"float16": 2, "float32": 4, "float64": 8}


@dataclass(frozen=True)
class AxisSpec:
    """One axis: docs/design.md §4 name, physical range [lo, hi], warp (samples evenly spaced in
    warp(x)), sampling (cell ``centers`` or ``nodes``), default size, and why."""

    name: str
    lo: float
    hi: float
    warp: str
    sampling: str
    size: int
    why: str = ""
    descending: bool = False

    def to_json(self) -> dict:
        return {"name": self.name, "range": [self.lo, self.hi], "warp": self.warp,
                "sampling": self.sampling, "size": self.size,
                "order": "descending" if self.descending else "ascending", "why": self.why}


@dataclass(frozen=True)
class Switch:
    """A parameterisation choice engines need: allowed values, default, what it does."""

    values: tuple
    default: str
    doc: str


@dataclass(frozen=True)
class LUTSpec:
    """A catalogue entry (defaults) or, after :meth:`resolve`, one concrete LUT."""

    name: str
    title: str
    integrand: str
    quantity: str
    axes: tuple
    channels: tuple
    kind: str
    samples: int
    switches: dict = field(default_factory=dict)
    chosen: dict = field(default_factory=dict)
    fixed: dict = field(default_factory=dict)
    notes: str = ""

    # -- derived views ---------------------------------------------------------------------
    @property
    def shape(self) -> tuple:
        return tuple(a.size for a in self.axes) + (len(self.channels),)

    @property
    def resolution(self) -> tuple:
        return tuple(a.size for a in self.axes)

    @property
    def cells(self) -> int:
        """Cells of the LUT (exact)."""
        return math.prod(self.resolution)

    @property
    def nbytes(self) -> int:
        """Bytes of the LUT's values in its stored dtype (exact; a file adds a header)."""
        return self.cells * len(self.channels) * _DTYPE_BYTES.get(self.dtype, 8)

    def quadrature_nodes(self) -> int:
        """Integrand evaluations of the bake (exact count of the rule's nodes): per cell
        RULE_PIECES × samples² -- times the μ nodes of an ``_avg`` LUT
        (``fixed["mu_nodes"]``).  FGD on its (μ, α, η, κ) grid
        (brdfgen.lut.bake.run_fgd): the rule once per (μ, α) pair for the moment weights,
        LUT_FGD_MOMENTS per cell to apply them, and the whole rule again in the cells that
        integrate directly (α > 0 with a TIR kink: η < 1, κ = 0)."""
        rule = RULE_PIECES * self.samples ** 2
        names = tuple(a.name for a in self.axes)
        if self.kind == "fgd" and names == ("cos_theta", "alpha", "eta", "kappa"):
            mu, alpha, eta, kappa = (self._values(a) for a in self.axes)
            direct = (mu.size * int((alpha > 0).sum()) * int((eta < 1).sum()) *
                      int((kappa <= 0).sum()))
            return (mu.size * alpha.size + direct) * rule + self.cells * LUT_FGD_MOMENTS
        inner = int(self.fixed.get("mu_nodes", 1)) if self.kind.endswith("_avg") else 1
        return self.cells * inner * rule

    @staticmethod
    def _values(a: AxisSpec):
        return axis_values(a.lo, a.hi, a.size, a.warp, a.sampling)

    def estimate(self) -> BakeEstimate:
        """Exact cells, bytes and quadrature nodes of the bake and its estimated time
        (:data:`LUT_RATES`)."""
        nodes = self.quadrature_nodes()
        rates = LUT_RATES["seconds_per_node"]
        kind = self.kind if self.kind in rates else self.kind.removesuffix("_avg")
        rate = rates.get(kind, max(rates.values()))
        return BakeEstimate(self.cells, self.nbytes, nodes,
                            LUT_RATES["fixed_seconds"] + nodes * rate,
                            f"{nodes} quadrature nodes at LUT_RATES['seconds_per_node']"
                            f"[{kind!r}] (scripts/calibrate_estimates.py)")

    def switch(self, name: str) -> str:
        if name in self.chosen:
            return self.chosen[name]
        return self.switches[name].default

    @property
    def dtype(self) -> str:
        return self.switch("dtype")

    @property
    def precision(self) -> str:
        return self.switch("precision")

    # -- resolution of user choices ----------------------------------------------------------
    def resolve(self, resolution=None, samples=None, **switches) -> "LUTSpec":
        """The concrete spec for these choices (unknown or bad values raise InputError
        naming the parameter)."""
        chosen = {}
        for key, value in switches.items():
            if value is None:
                continue
            sw = self.switches.get(key)
            if sw is None:
                allowed = ", ".join(sorted(self.switches)) or "none"
                raise InputError(key, f"{key!r} is not a switch of LUT {self.name!r} "
                                 f"(its switches: {allowed})")
            if value not in sw.values:
                raise InputError(key, f"{value!r} is not one of {', '.join(sw.values)} "
                                 f"(LUT {self.name!r})")
            chosen[key] = value
        spec = dataclasses.replace(self, chosen={**self.chosen, **chosen})
        axes = [spec._apply_switches(a) for a in spec.axes]
        axes = spec._apply_resolution(axes, resolution)
        n = self.samples if samples is None else samples
        if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= MAX_SAMPLES:
            raise InputError("samples", f"{samples!r} is not an integer in [2, {MAX_SAMPLES}] "
                             "(Gauss-Legendre order per piece and dimension)")
        out = dataclasses.replace(spec, axes=tuple(axes), samples=n)
        nodes = out.quadrature_nodes()
        if nodes > MAX_NODES:
            est = out.estimate()
            raise InputError("samples", f"LUT {self.name!r} at resolution "
                             f"{list(out.resolution)} with {n} samples needs {nodes} "
                             f"quadrature nodes (about {format_seconds(est.seconds)}), more "
                             f"than the {MAX_NODES} (2^40) a LUT may take; lower the samples "
                             "or the resolution")
        return out

    def _apply_switches(self, a: AxisSpec) -> AxisSpec:
        sw = self.switches
        if a.name == "cos_theta" and "nov" in sw:
            a = dataclasses.replace(a, warp=self.switch("nov"))      # linear | sqrt
        if a.name == "alpha" and "roughness" in sw:
            a = dataclasses.replace(a, warp={"alpha": "linear",
                                             "perceptual": "sqrt"}[self.switch("roughness")])
        if a.name == "alpha" and "row_order" in sw:
            a = dataclasses.replace(a, descending=self.switch("row_order") == "top_down")
        if a.name == "eta" and "side" in sw:
            lo, hi = self.fixed["eta_range"][self.switch("side")]
            a = dataclasses.replace(a, lo=lo, hi=hi)
        if "sampling" in sw:
            a = dataclasses.replace(a, sampling=self.switch("sampling"))
        assert a.warp in WARPS and a.sampling in SAMPLINGS
        return a

    def _apply_resolution(self, axes, resolution):
        if resolution is None:
            return axes
        if isinstance(resolution, (int,)) and not isinstance(resolution, bool):
            resolution = (resolution,) * len(axes)
        try:
            res = tuple(resolution)
        except TypeError:
            raise InputError("resolution", f"{resolution!r} is not a sequence of "
                             f"{len(axes)} integers") from None
        names = ", ".join(a.name for a in axes)
        if len(res) != len(axes):
            raise InputError("resolution", f"{list(res)} has {len(res)} entries; LUT "
                             f"{self.name!r} has {len(axes)} axes ({names})")
        out, cells = [], 1
        for a, n in zip(axes, res):
            lo = 2 if a.sampling == "nodes" else 1
            if isinstance(n, bool) or not isinstance(n, int) or not lo <= n <= MAX_AXIS:
                raise InputError("resolution", f"{n!r} for axis {a.name!r} is not an integer "
                                 f"in [{lo}, {MAX_AXIS}]")
            cells *= n
            out.append(dataclasses.replace(a, size=n))
        if cells > MAX_CELLS:
            raise InputError("resolution", f"{list(res)} is {cells} cells, more than "
                             f"{MAX_CELLS}")
        return out

    # -- serialisation -----------------------------------------------------------------------
    def to_json(self) -> dict:
        """Everything that determines the LUT's values, JSON-able (goes into Dataset.meta)."""
        return {
            "name": self.name, "title": self.title, "integrand": self.integrand,
            "quantity": self.quantity, "kind": self.kind,
            "axes": [a.to_json() for a in self.axes], "channels": list(self.channels),
            "dtype": self.dtype, "precision": self.precision,
            "estimator": {"rule": ESTIMATOR, "samples": self.samples,
                          "samples_meaning": "Gauss-Legendre order per piece and dimension"},
            "switches": {k: self.switch(k) for k in sorted(self.switches)},
            "fixed": self.fixed, "notes": self.notes,
        }

    def hash(self, code_digest: str = "") -> str:
        """SHA-256 (hex, 16 digits) of the canonical spec JSON and the LUT code digest; the
        prose (title, notes, each axis' "why") is left out, so editing it keeps caches."""
        spec = self.to_json()
        for key in ("title", "notes"):
            spec.pop(key)
        for a in spec["axes"]:
            a.pop("why")
        doc = json.dumps({"spec": spec, "code": code_digest}, sort_keys=True)
        return hashlib.sha256(doc.encode()).hexdigest()[:16]
