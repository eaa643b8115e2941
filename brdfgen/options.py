"""Named options of the analytic layered model (DESIGN.md §2): every choice the literature
disagrees on is an option, so the accuracy benchmark can compare them.

The kernel sees them as the bit field of ``kernels/model_options.h`` (:meth:`ModelOptions.bits`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from .cl.headers import header_defines
from .errors import InputError

__all__ = ["ModelOptions", "ENERGY_MODES", "S_MODES", "COSINE_MODES"]

ENERGY_MODES = ("fresnel", "fgd", "fgd_tir")
S_MODES = ("normal", "angular")
COSINE_MODES = ("view", "half")

# The bits, read from kernels/model_options.h (their one definition).
_H = header_defines("model_options.h")
OPT_ENERGY_MASK = _H["OPT_ENERGY_MASK"]
OPT_ENERGY_FRESNEL = _H["OPT_ENERGY_FRESNEL"]
OPT_ENERGY_FGD = _H["OPT_ENERGY_FGD"]
OPT_ENERGY_FGD_TIR = _H["OPT_ENERGY_FGD_TIR"]
OPT_S_ANGULAR = _H["OPT_S_ANGULAR"]
OPT_HALF_VECTOR = _H["OPT_HALF_VECTOR"]
OPT_EXACT_TOP = _H["OPT_EXACT_TOP"]
#: energy mode -> its back-end code in the OPT_ENERGY_MASK bits
_ENERGY_BITS = {"fresnel": OPT_ENERGY_FRESNEL, "fgd": OPT_ENERGY_FGD,
                "fgd_tir": OPT_ENERGY_FGD_TIR}


@dataclass(frozen=True)
class ModelOptions:
    """energy: interface energies from exact Fresnel at the propagated mean cosine
    ("fresnel"), the FGD LUT ("fgd") or FGD plus the TIR LUT ("fgd_tir").
    s_mode: transmitted-roughness scale at normal incidence ("normal", Belcour's reference
    code) or angle-dependent ("angular", the paper / HDRP).
    cosine: recursion driven by the view cosine ("view", Yamaguchi / HDRP) or by |wi·h|
    ("half", reciprocal).  exact_top: the top lobe as the exact microfacet BRDF with
    Fresnel at the half vector instead of a statistical lobe."""

    # Defaults: the accuracy benchmark's overall pick (docs/accuracy.md, issue 6): lobe
    # rRMSE 10.2 % and albedo error 7.6 % against the Monte Carlo reference, vs 13.6 % /
    # 11.5 % for fresnel/normal/view, at the same cost per table cell (lobe cache).
    energy: str = "fgd"
    s_mode: str = "angular"
    cosine: str = "half"
    exact_top: bool = True

    def __post_init__(self):
        for name, allowed in (("energy", ENERGY_MODES), ("s_mode", S_MODES),
                              ("cosine", COSINE_MODES)):
            v = getattr(self, name)
            if v not in allowed:
                raise InputError(f"options.{name}", f"{v!r} is not one of {', '.join(allowed)}")
        if not isinstance(self.exact_top, bool):
            raise InputError("options.exact_top", f"must be true or false, got {self.exact_top!r}")

    @classmethod
    def coerce(cls, options) -> "ModelOptions":
        """None (the defaults), a dict of fields, or a ModelOptions → ModelOptions."""
        if options is None:
            return cls()
        if isinstance(options, cls):
            return options
        if isinstance(options, dict):
            return cls.from_dict(options)
        raise InputError("options", f"expected ModelOptions or a dict, got "
                         f"{type(options).__name__}")

    @classmethod
    def from_dict(cls, d: dict | None) -> "ModelOptions":
        d = dict(d or {})
        valid = ("energy", "s_mode", "cosine", "exact_top")
        for k in d:
            if k not in valid:
                raise InputError(f"options.{k}", f"unknown option; valid: {', '.join(valid)}")
        return cls(**d)

    def to_dict(self) -> dict:
        return asdict(self)

    def bits(self) -> int:
        b = _ENERGY_BITS[self.energy]
        if self.s_mode == "angular":
            b |= OPT_S_ANGULAR
        if self.cosine == "half":
            b |= OPT_HALF_VECTOR
        if self.exact_top:
            b |= OPT_EXACT_TOP
        return b

    @property
    def needs_luts(self) -> tuple[str, ...]:
        return {"fresnel": (), "fgd": ("fgd",), "fgd_tir": ("fgd", "tir")}[self.energy]

    def runs_recursion(self, material) -> bool:
        """Whether evaluating ``material`` runs the layered recursion: not for a single
        interface with the exact top lobe, which is the exact microfacet BRDF (material.h
        material_brdf); then the other options do not matter."""
        return not (len(material.layers) == 1 and self.exact_top)

    def luts_for(self, material) -> tuple[str, ...]:
        """The LUTs evaluating ``material`` needs: :attr:`needs_luts` where the recursion
        runs (:meth:`runs_recursion`), else none."""
        return self.needs_luts if self.runs_recursion(material) else ()

    @property
    def reciprocal(self) -> bool:
        """Whether f(wi, wo) = f(wo, wi) holds for every stack under these options."""
        return self.cosine == "half"
