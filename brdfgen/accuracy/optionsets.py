"""The option sets the accuracy benchmark compares (docs/design.md §2: every choice that
changes accuracy is a named option of :class:`brdfgen.ModelOptions`, plus the kernel's
precision).

An option set is (energy, s_mode, cosine, exact_top, precision) for the statistical lobes
(Belcour 2018 / Yamaguchi et al. 2019, PAPER_DEFAULTS among them) and (energy, s_mode,
trapped, precision) for the refracted lobes (the defaults); its key keeps five fields, the
third "half"/"view" (statistical cosine) or "refr"/"refr-notrap" (refracted lobes with or
without the trapped light).  The FGD / FGD+TIR energy
back-ends need ``brdfgen.lut.model_lut``; whether they can run is checked at run time by
evaluating one direction pair, never assumed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..options import COSINE_MODES, ENERGY_MODES, ModelOptions

__all__ = ["OptionSet", "all_option_sets", "energy_availability", "PRECISIONS",
           "STATISTICAL_S_MODES", "REFRACTED_SETS"]

PRECISIONS = ("float32", "float64")
#: s modes of the statistical lobes (the paper's two)
STATISTICAL_S_MODES = ("normal", "angular")
#: (energy, s_mode, trapped) of the refracted lobes the benchmark compares: the defaults
#: and the alternatives of each of their options
REFRACTED_SETS = (("fgd", "measured", "recycled"), ("fgd", "measured", "none"),
                  ("fgd", "angular", "recycled"), ("fgd", "normal", "recycled"),
                  ("fresnel", "measured", "recycled"), ("fgd", "measured_rms", "recycled"))


@dataclass(frozen=True)
class OptionSet:
    """One point of the option matrix: the model options and the kernel precision."""

    options: ModelOptions
    precision: str

    @property
    def key(self) -> str:
        """Short stable label, e.g. ``fresnel/normal/view/top/f32``."""
        o = self.options
        third = o.cosine if o.lobes == "statistical" else \
            ("refr" if o.trapped == "recycled" else "refr-notrap")
        return "/".join((o.energy, o.s_mode, third, "top" if o.exact_top else "stat",
                         "f32" if self.precision == "float32" else "f64"))

    @property
    def model_key(self) -> str:
        """The label without the precision (the lobe statistics do not depend on it)."""
        return self.key.rsplit("/", 1)[0]

    def describe(self) -> str:
        o = self.options
        if o.lobes == "refracted":
            return (f"lobes=refracted, energy={o.energy}, s_mode={o.s_mode}, "
                    f"trapped={o.trapped}, {self.precision}")
        return (f"lobes=statistical, energy={o.energy}, s_mode={o.s_mode}, "
                f"cosine={o.cosine}, exact_top={o.exact_top}, {self.precision}")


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
            opts = ModelOptions(lobes="statistical", s_mode="angular", energy=energy)
            f = evaluate(material, w, w, options=opts, device=device)
            lobes(material, w, opts)
            if not np.all(np.isfinite(f)):
                raise ValueError("non-finite BRDF value")
            out[energy] = None
        except Exception as exc:   # any failure means: not available in this checkout
            out[energy] = f"{type(exc).__name__}: {exc}"
    return out


def all_option_sets(energies=ENERGY_MODES, precisions=PRECISIONS) -> list:
    """The statistical lobes' every combination energy × s mode × recursion cosine × exact
    top × precision, then the refracted lobes' REFRACTED_SETS × precision (those of the
    available ``energies``)."""
    stat = [OptionSet(ModelOptions(lobes="statistical", energy=e, s_mode=s, cosine=c,
                                   exact_top=t), p)
            for e, s, c, t, p in itertools.product(energies, STATISTICAL_S_MODES,
                                                   COSINE_MODES, (True, False), precisions)]
    refr = [OptionSet(ModelOptions(lobes="refracted", energy=e, s_mode=s, trapped=t), p)
            for (e, s, t), p in itertools.product(REFRACTED_SETS, precisions)
            if e in energies]
    return stat + refr
