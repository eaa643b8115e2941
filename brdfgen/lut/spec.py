"""A LUT is a declared spec, not a loop in a script (issue 3).

:class:`LUTSpec` names everything that determines a LUT's bytes -- the integrand, every
axis with its range, warp, sampling and resolution, the channels, the stored dtype, the
estimator and its sample count, the compute precision -- and :meth:`LUTSpec.resolve`
applies user choices (resolution, samples, switches) to a catalogue entry, validating
each at the boundary (DESIGN.md §7).  The resolved spec's JSON travels into every file
written (``Dataset.meta["lut"]``) and its hash keys caches.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field

from ..errors import InputError
from ..io.dataset import SAMPLINGS, WARPS

__all__ = ["AxisSpec", "Switch", "LUTSpec", "ESTIMATOR", "MAX_CELLS", "MAX_SAMPLES"]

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


@dataclass(frozen=True)
class AxisSpec:
    """One axis: DESIGN.md §4 name, physical range [lo, hi], warp (samples evenly spaced in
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
        return dataclasses.replace(spec, axes=tuple(axes), samples=n)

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
