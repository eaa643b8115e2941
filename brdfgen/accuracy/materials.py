"""The material matrix of the accuracy benchmark (issue 6).

Every case is a stack in :meth:`brdfgen.Material.from_dict` form with the material class
it is reported under and its sweep coordinates.  The matrix holds:

- the published experiments of Yamaguchi, Tokuyoshi, Yatagawa & Morishima 2019: a
  dielectric coat (IOR 1.5) directly over gold with the coat's (α_x, α_y) fixed at (0.01,
  0.01), (0.05, 0.01), (0.1, 0.01), (0.2, 0.01), (0.5, 0.01) while the base roughness
  sweeps 0.01 → 0.5, and the coat's or the base's tangent frame rotated 0 → 180° with the
  other fixed;
- stacks the paper does not cover: an absorbing and a scattering medium between coat and
  base (Belcour 2018's three-layer demo material), a dielectric base (it loses what it
  transmits, docs/design.md §2) and three interfaces.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Case", "material_matrix", "CLASSES", "SIZES",
           "YAMAGUCHI_COAT_ALPHAS", "YAMAGUCHI_BASE_ALPHAS"]

#: Coat (α_x, α_y) of Yamaguchi et al. 2019's roughness experiment (IOR 1.5 over gold).
YAMAGUCHI_COAT_ALPHAS = ((0.01, 0.01), (0.05, 0.01), (0.1, 0.01), (0.2, 0.01), (0.5, 0.01))
#: Base roughness sweep of that experiment, 0.01 → 0.5.
YAMAGUCHI_BASE_ALPHAS = (0.01, 0.05, 0.1, 0.2, 0.3, 0.5)
#: The anisotropic pair used by the frame-rotation sweeps: coat over gold, both stretched
#: so that turning one frame against the other changes the output lobe.
ROTATION_COAT_ALPHA = (0.2, 0.01)
ROTATION_BASE_ALPHA = (0.3, 0.05)
COAT_IOR = 1.5

#: Material classes of the headline table, in report order.
CLASSES = (
    "smooth coat / gold",
    "rough coat / gold",
    "rotated frames",
    "absorbing / scattering medium",
    "dielectric base",
    "three interfaces",
)

#: Sweep sizes per benchmark size: coat α list, base α list, rotation angles (degrees).
SIZES = {
    "full": dict(coat=YAMAGUCHI_COAT_ALPHAS, base=YAMAGUCHI_BASE_ALPHAS,
                 rotations=(0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0), extras="all"),
    "quick": dict(coat=((0.01, 0.01), (0.1, 0.01), (0.5, 0.01)), base=(0.01, 0.1, 0.5),
                  rotations=(0.0, 45.0, 90.0, 135.0), extras="one"),
    "test": dict(coat=((0.05, 0.01),), base=(0.2,), rotations=(), extras="none"),
}


@dataclass(frozen=True)
class Case:
    """One material of the matrix.  name: unique key; material: the from_dict form;
    klass: one of :data:`CLASSES`; group: the sweep it belongs to ("coat_base",
    "coat_rotation", "base_rotation" or "extra"); params: its sweep coordinates
    (coat_alpha (α_x, α_y), base_alpha, rotation_deg)."""

    name: str
    material: dict
    klass: str
    group: str
    params: dict = field(default_factory=dict)


def _coat(alpha, rotation=0.0, ior=COAT_IOR):
    return {"type": "dielectric", "ior": ior, "alpha": list(alpha), "rotation_deg": rotation}


def _gold(alpha, rotation=0.0):
    a = list(alpha) if isinstance(alpha, (tuple, list)) else [alpha, alpha]
    return {"type": "conductor", "ior": "Au", "alpha": a, "rotation_deg": rotation}


def coat_base_cases(coat_alphas, base_alphas) -> list:
    """Yamaguchi et al.'s coat-roughness × base-roughness grid (IOR 1.5 coat on gold)."""
    out = []
    for ca in coat_alphas:
        klass = CLASSES[0] if max(ca) <= 0.05 else CLASSES[1]
        for ba in base_alphas:
            out.append(Case(f"coat{ca[0]:g}x{ca[1]:g}_gold{ba:g}",
                            {"layers": [_coat(ca), _gold(ba)]}, klass, "coat_base",
                            {"coat_alpha": tuple(ca), "base_alpha": ba}))
    return out


def rotation_cases(rotations) -> list:
    """Frame-rotation sweeps: the coat turned over a fixed base, then the base under a
    fixed coat (both anisotropic, Yamaguchi et al.'s per-layer tangent frames)."""
    out = []
    for r in rotations:
        out.append(Case(f"coat_rot{r:g}", {"layers": [_coat(ROTATION_COAT_ALPHA, r),
                                                      _gold(ROTATION_BASE_ALPHA)]},
                        CLASSES[2], "coat_rotation", {"rotation_deg": r}))
    for r in rotations:
        out.append(Case(f"base_rot{r:g}", {"layers": [_coat(ROTATION_COAT_ALPHA),
                                                      _gold(ROTATION_BASE_ALPHA, r)]},
                        CLASSES[2], "base_rotation", {"rotation_deg": r}))
    return out


def extra_cases(which: str = "all") -> list:
    """Stacks beyond the paper: media, a dielectric base, three interfaces.  which:
    "all", "one" (one per class) or "none"."""
    if which == "none":
        return []
    media = [
        Case("coat_absorbing_gold", {"layers": [
            _coat((0.05, 0.05)), {"type": "medium", "thickness": 0.5,
                                  "sigma_a": [0.2, 0.5, 1.0]}, _gold(0.3)]},
             CLASSES[3], "extra"),
        Case("coat_thick_absorbing_copper", {"layers": [
            _coat((0.1, 0.1)), {"type": "medium", "thickness": 1.0,
                                "sigma_a": [1.0, 0.3, 0.1]},
            {"type": "conductor", "ior": "Cu", "alpha": [0.2, 0.05], "rotation_deg": 30}]},
             CLASSES[3], "extra"),
        Case("coat_scattering_aluminium", {"layers": [
            _coat((0.05, 0.05)),
            {"type": "medium", "thickness": 0.3, "sigma_a": [0.05, 0.1, 0.2], "sigma_s": 0.5,
             "g": 0.9},
            {"type": "conductor", "ior": "Al", "alpha": [0.2, 0.2]}]},
             CLASSES[3], "extra"),
    ]
    dielectric = [
        Case("coat_on_dielectric2", {"layers": [_coat((0.05, 0.05)),
                                                {"type": "dielectric", "ior": 2.0,
                                                 "alpha": [0.2, 0.2]}]},
             CLASSES[4], "extra"),
        Case("rough_coat_absorbing_dielectric", {"layers": [
            _coat((0.2, 0.2), ior=1.3), {"type": "medium", "thickness": 0.4,
                                         "sigma_a": [0.3, 0.1, 0.05]},
            {"type": "dielectric", "ior": 1.8, "alpha": [0.1, 0.3], "rotation_deg": 20}]},
             CLASSES[4], "extra"),
    ]
    three = [
        Case("three_interfaces_aniso", {"layers": [
            _coat((0.05, 0.02), 20.0), {"type": "medium", "thickness": 0.3,
                                        "sigma_a": [0.1, 0.3, 0.6]},
            {"type": "dielectric", "ior": 1.8, "alpha": [0.2, 0.08], "rotation_deg": -35},
            {"type": "medium", "thickness": 0.2, "sigma_a": [0.4, 0.2, 0.1]},
            _gold((0.35, 0.1), 60.0)]},
             CLASSES[5], "extra"),
        Case("three_interfaces_smooth", {"layers": [
            _coat((0.02, 0.02), ior=1.4),
            {"type": "dielectric", "ior": 1.6, "alpha": [0.1, 0.1]},
            {"type": "conductor", "ior": "Ag", "alpha": [0.15, 0.15]}]},
             CLASSES[5], "extra"),
    ]
    if which == "one":
        return [media[0], dielectric[0], three[0]]
    return media + dielectric + three


def material_matrix(size: str = "full") -> list:
    """The cases of a benchmark size ("full", "quick" or "test"), deduplicated by name."""
    s = SIZES[size]
    cases = coat_base_cases(s["coat"], s["base"]) + rotation_cases(s["rotations"]) + \
        extra_cases(s["extras"])
    if size == "test":
        cases.append(extra_cases("one")[0])
    seen, out = set(), []
    for c in cases:
        if c.name not in seen:
            seen.add(c.name)
            out.append(c)
    return out
