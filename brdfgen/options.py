"""Named options of the analytic layered model (docs/design.md §2): every choice the literature
disagrees on is an option, so the accuracy benchmark can compare them.

The kernel sees them as the bit field of ``kernels/model_options.h`` (:meth:`ModelOptions.bits`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from .cl.headers import header_defines
from .errors import InputError

__all__ = ["ModelOptions", "LOBE_MODELS", "ENERGY_MODES", "S_MODES", "COSINE_MODES",
           "TRAPPED_MODES", "PAPER_DEFAULTS"]

LOBE_MODELS = ("refracted", "statistical")
ENERGY_MODES = ("fresnel", "fgd", "fgd_tir")
S_MODES = ("normal", "angular", "measured", "measured_rms")
COSINE_MODES = ("view", "half")
TRAPPED_MODES = ("recycled", "none")

# The bits, read from kernels/model_options.h (their one definition).
_H = header_defines("model_options.h")
OPT_ENERGY_MASK = _H["OPT_ENERGY_MASK"]
OPT_ENERGY_FRESNEL = _H["OPT_ENERGY_FRESNEL"]
OPT_ENERGY_FGD = _H["OPT_ENERGY_FGD"]
OPT_ENERGY_FGD_TIR = _H["OPT_ENERGY_FGD_TIR"]
OPT_S_ANGULAR = _H["OPT_S_ANGULAR"]
OPT_HALF_VECTOR = _H["OPT_HALF_VECTOR"]
OPT_EXACT_TOP = _H["OPT_EXACT_TOP"]
OPT_REFRACTED = _H["OPT_REFRACTED"]
OPT_S_MEASURED = _H["OPT_S_MEASURED"]
OPT_TRAPPED = _H["OPT_TRAPPED"]
OPT_S_RMS = _H["OPT_S_RMS"]
#: energy mode -> its back-end code in the OPT_ENERGY_MASK bits
_ENERGY_BITS = {"fresnel": OPT_ENERGY_FRESNEL, "fgd": OPT_ENERGY_FGD,
                "fgd_tir": OPT_ENERGY_FGD_TIR}


@dataclass(frozen=True)
class ModelOptions:
    """lobes: how the deeper interfaces are rendered -- "refracted" (each as its own
    microfacet reflection at the directions refracted into the medium above it, weighted
    by the transmittance along both directions and capped so that the directional albedo
    stays <= 1: kernels/refracted.h, docs/accuracy.md) or
    "statistical" (Belcour 2018's lobes with Yamaguchi et al. 2019's covariances, as GGX
    lobes of the outside: kernels/layered.h).
    energy: interface energies from exact Fresnel at the propagated mean cosine
    ("fresnel"), the LUTs of the rough interfaces ("fgd": FGD, and for the refracted lobes
    the fgt LUT's transmitted energy) or, statistical only, FGD plus the TIR LUT
    ("fgd_tir").
    s_mode: the spread a rough coat adds to the light it transmits -- Belcour's
    transmitted-roughness scale s at normal incidence ("normal", his reference code) or
    angle-dependent ("angular", the paper / HDRP), or, refracted only, the measured spread
    of the spread LUT along and across the plane of incidence ("measured"), or the same
    two ratios root-mean-squared onto both axes ("measured_rms": an isotropic Jacobian,
    which turns no lobe; docs/accuracy.md "The spread's Jacobian").
    cosine (statistical only): recursion driven by the view cosine ("view", Yamaguchi /
    HDRP) or by |wi·h| ("half", reciprocal); the refracted lobes are reciprocal anyway.
    exact_top: the top lobe as the exact microfacet BRDF with Fresnel at the half vector
    instead of a statistical lobe (the refracted lobes need it).
    trapped (refracted only): "recycled" re-emits the light the coat totally reflects
    after the first bounce as a wider lobe; "none" drops it."""

    # Defaults: the accuracy benchmark's pick (docs/accuracy.md, issue 13: lobe rRMSE
    # 6.2 % and albedo error 3.9 % against 9.1 % / 8.9 % for PAPER_DEFAULTS, the previous
    # defaults and the benchmark's anchor, in one full run).
    lobes: str = "refracted"
    energy: str = "fgd"
    s_mode: str = "measured"
    cosine: str = "half"
    exact_top: bool = True
    trapped: str = "recycled"

    def __post_init__(self):
        for name, allowed in (("lobes", LOBE_MODELS), ("energy", ENERGY_MODES),
                              ("s_mode", S_MODES), ("cosine", COSINE_MODES),
                              ("trapped", TRAPPED_MODES)):
            v = getattr(self, name)
            if v not in allowed:
                raise InputError(f"options.{name}", f"{v!r} is not one of {', '.join(allowed)}")
        if not isinstance(self.exact_top, bool):
            raise InputError("options.exact_top", f"must be true or false, got {self.exact_top!r}")
        if self.lobes == "statistical":
            if self.s_mode in ("measured", "measured_rms"):
                raise InputError("options.s_mode", f"{self.s_mode!r} is an option of "
                                 "lobes = 'refracted'; the statistical lobes take 'normal' "
                                 "or 'angular'")
            # the trapped light is a term of the refracted lobes only
            object.__setattr__(self, "trapped", "none")
        else:
            if self.energy == "fgd_tir":
                raise InputError("options.energy", "'fgd_tir' is an option of lobes = "
                                 "'statistical' (the refracted lobes trap light by "
                                 "themselves); use 'fgd' or 'fresnel'")
            if not self.exact_top:
                raise InputError("options.exact_top", "lobes = 'refracted' renders the top "
                                 "interface exactly; exact_top must be true")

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
        valid = ("lobes", "energy", "s_mode", "cosine", "exact_top", "trapped")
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
        if self.s_mode in ("measured", "measured_rms"):
            b |= OPT_S_MEASURED
        if self.s_mode == "measured_rms":
            b |= OPT_S_RMS
        if self.lobes == "refracted":
            b |= OPT_REFRACTED
            if self.trapped == "recycled":
                b |= OPT_TRAPPED
        if self.cosine == "half":
            b |= OPT_HALF_VECTOR
        if self.exact_top:
            b |= OPT_EXACT_TOP
        return b

    @property
    def needs_luts(self) -> tuple[str, ...]:
        if self.lobes == "refracted":
            luts = ("fgd", "fgt") if self.energy == "fgd" else ()
            measured = self.s_mode in ("measured", "measured_rms")
            return luts + (("spread",) if measured else ())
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
        return self.lobes == "refracted" or self.cosine == "half"


#: The defaults before issue 13: Belcour 2018's statistical lobes with Yamaguchi et al.
#: 2019's covariances, FGD energies, angle-dependent s, the reciprocal half-vector
#: recursion, exact top lobe -- the accuracy benchmark's anchor ("v1 defaults").
PAPER_DEFAULTS = ModelOptions(lobes="statistical", energy="fgd", s_mode="angular",
                              cosine="half", exact_top=True)
