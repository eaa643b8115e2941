"""The option sets the accuracy benchmark compares (DESIGN.md §2: every choice that
changes accuracy is a named option of :class:`brdfgen.ModelOptions`, plus the kernel's
precision).

An option set is (energy, s_mode, cosine, exact_top, precision).  The FGD / FGD+TIR energy
back-ends need ``brdfgen.lut.model_lut``; whether they can run is checked at run time by
evaluating one direction pair, never assumed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..options import COSINE_MODES, ENERGY_MODES, S_MODES, ModelOptions

__all__ = ["OptionSet", "all_option_sets", "energy_availability", "PRECISIONS"]

PRECISIONS = ("float32", "float64")


@dataclass(frozen=True)
class OptionSet:
    """One point of the option matrix: the model options and the kernel precision."""

    options: ModelOptions
    precision: str

    @property
    def key(self) -> str:
        """Short stable label, e.g. ``fresnel/normal/view/top/f32``."""
        o = self.options
        return "/".join((o.energy, o.s_mode, o.cosine, "top" if o.exact_top else "stat",
                         "f32" if self.precision == "float32" else "f64"))

    @property
    def model_key(self) -> str:
        """The label without the precision (the lobe statistics do not depend on it)."""
        return self.key.rsplit("/", 1)[0]

    def describe(self) -> str:
        o = self.options
        return (f"energy={o.energy}, s_mode={o.s_mode}, cosine={o.cosine}, "
                f"exact_top={o.exact_top}, {self.precision}")


def energy_availability(material=None, device=None) -> dict:
    """energy mode -> None when it runs, else the reason it does not (a string).

    The FGD modes are tried on one direction pair through ``brdfgen.evaluate`` (OpenCL)
    and ``brdfgen.lobes`` (the NumPy twin), the two paths the benchmark uses."""
    from .. import evaluate, lobes
    from ..material import Material
    if material is None:
        material = Material.from_dict({"layers": [
            {"type": "dielectric", "ior": 1.5, "alpha": 0.1},
            {"type": "conductor", "ior": "Au", "alpha": 0.2}]})
    w = np.array([0.0, 0.0, 1.0])
    out = {}
    for energy in ENERGY_MODES:
        if energy == "fresnel":
            out[energy] = None
            continue
        try:
            opts = ModelOptions(energy=energy)
            f = evaluate(material, w, w, options=opts, device=device)
            lobes(material, w, opts)
            if not np.all(np.isfinite(f)):
                raise ValueError("non-finite BRDF value")
            out[energy] = None
        except Exception as exc:   # any failure means: not available in this checkout
            out[energy] = f"{type(exc).__name__}: {exc}"
    return out


def all_option_sets(energies=ENERGY_MODES, precisions=PRECISIONS) -> list:
    """Every combination energy × s mode × recursion cosine × exact top × precision."""
    return [OptionSet(ModelOptions(energy=e, s_mode=s, cosine=c, exact_top=t), p)
            for e, s, c, t, p in itertools.product(energies, S_MODES, COSINE_MODES,
                                                   (True, False), precisions)]
