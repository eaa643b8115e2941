"""Settings of a calibration (docs/calibrated.md): how many Monte Carlo walks, at which
incident-direction nodes, binned how finely.

In Python they are :class:`CalibrationSettings` or a dict of its fields; in a scene output
``calibration = { samples = 1048576, nodes = [10, 8] }``.  Every value is checked at the
boundary: out of range → :class:`brdfgen.InputError` naming ``calibration.<field>``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
# an integer in [lo, hi], or InputError naming it: the Monte Carlo reference's own check
from ..montecarlo import _check_int as _int

__all__ = ["CalibrationSettings", "DEFAULT_SAMPLES", "DEFAULT_NODES", "DEFAULT_BINS",
           "DEFAULT_SEED", "THETA_MAX_DEG", "WALK_BLOCK", "SECONDS_PER_WALK", "BASE_OPTIONS",
           "base_options", "theta_nodes_deg"]

#: Walks per incident node (the benchmark's pick, docs/calibrated.md "Choosing the
#: settings").
DEFAULT_SAMPLES = 1 << 20
#: (θ nodes, φ nodes over [0, π)); φ nodes only for anisotropic stacks.
DEFAULT_NODES = (10, 8)
#: Half-vector bins (θh on the sqrt-like warp, φh over [0, 2π)).  24 × 48 rather than
#: 16 × 32: on held-out rotated and anisotropic stacks the finer bins' smaller bias
#: outweighs their noise at 2^20 walks (docs/calibrated.md "Choosing the settings").
DEFAULT_BINS = (24, 48)
#: Key of the calibration walks' Philox stream (any 64-bit value; the Philox tag keeps
#: them apart from the reference estimators' streams whatever the seed).
DEFAULT_SEED = 0
#: The last incident θ node: walks start 2° above the horizon, and the residual is held
#: constant (in cos θ) beyond it.
THETA_MAX_DEG = 88.0
#: Walks are reduced in canonical blocks (brdfgen.montecarlo.RECORD_BLOCK), so a node's
#: sample count is a whole number of blocks.
WALK_BLOCK = 4096

#: The analytic model the calibrated model corrects when no options are given: the
#: refracted defaults with the spread's RMS Jacobian (s_mode="measured_rms", docs/accuracy.md
#: "The spread's Jacobian").  Chosen by the held-out comparison of the two bases on the 14
#: stacks of docs/calibrated.md "Accuracy" (same walks, same references; the worst stack,
#: a rough anisotropic coat over a mirror, 18.0 -> 10.3 % lobe rRMSE): the residual
#: corrects energy and the smooth deeper part, not a lobe one bin off.
BASE_OPTIONS = {"s_mode": "measured_rms"}

#: Seconds per Monte Carlo walk of a calibration on the 2-core reference machine (PoCL CPU
#: device), walks, the analytic bins and the energy fit together: 16.8 s for the 1.05e7
#: walks of an isotropic stack, 153.4 s for the 7.65e7 of an anisotropic rotated one
#: (1.6 and 2.0 µs; docs/calibrated.md "Cost", `brdfgen bench calibration`).  A guide for
#: the scene plan's estimate, not a limit.
SECONDS_PER_WALK = 2.0e-6

def base_options(options, model: str = "calibrated"):
    """The ModelOptions ``model`` runs with: ``options`` (ModelOptions or a dict of its
    fields) when given; else the model's own defaults -- :data:`BASE_OPTIONS` for the
    calibrated model, ModelOptions() for the analytic one."""
    from ..options import ModelOptions
    if options is None and model == "calibrated":
        return ModelOptions.from_dict(BASE_OPTIONS)
    return ModelOptions.coerce(options)


_LIMITS = {"samples": (WALK_BLOCK, 1 << 30), "theta_nodes": (2, 64), "phi_nodes": (1, 64),
           "theta_bins": (1, 128), "phi_bins": (1, 256)}
_FIELDS = ("samples", "nodes", "bins", "seed")


#: θ nodes crowd toward grazing light, where the residual changes fastest:
#: θ_k = θ_max (1 − (1 − k/(n − 1))^NODE_WARP).
NODE_WARP = 1.5


def theta_nodes_deg(n: int, warp: float | None = None) -> np.ndarray:
    """The n incident polar angles (degrees, ascending, 0 … THETA_MAX_DEG) of the θ nodes:
    θ_k = θ_max (1 − (1 − k/(n − 1))^warp), warp = NODE_WARP by default (1: uniform)."""
    t = np.linspace(0.0, 1.0, n)
    return THETA_MAX_DEG * (1.0 - (1.0 - t) ** (NODE_WARP if warp is None else warp))




def _pair(value, name, first, second):
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise InputError(name, f"expected a list of 2 integers, got {value!r}")
    return (_int(value[0], f"{name}[0]", *_LIMITS[first]),
            _int(value[1], f"{name}[1]", *_LIMITS[second]))


@dataclass(frozen=True)
class CalibrationSettings:
    """samples: Monte Carlo walks per incident node, a multiple of 4096 in
    [4096, 2^30].  nodes: (θ nodes in [2, 64], φ nodes in [1, 64]) -- θ over 0 … 88°
    crowding toward grazing light (:func:`theta_nodes_deg`), φ uniform over [0, π) (the
    half turn gives [π, 2π)); isotropic stacks use one φ node whatever is asked.  bins: (θh bins in [1, 128], φh bins in [1, 256]) of the
    half vector at each node.  seed: the walks' 64-bit Philox key."""

    samples: int = DEFAULT_SAMPLES
    nodes: tuple = DEFAULT_NODES
    bins: tuple = DEFAULT_BINS
    seed: int = DEFAULT_SEED

    def __post_init__(self):
        s = _int(self.samples, "calibration.samples", *_LIMITS["samples"])
        if s % WALK_BLOCK:
            raise InputError("calibration.samples", f"{s} is not a multiple of {WALK_BLOCK} "
                             "(walks are reduced in blocks of 4096)")
        object.__setattr__(self, "samples", s)
        object.__setattr__(self, "nodes", _pair(self.nodes, "calibration.nodes",
                                                "theta_nodes", "phi_nodes"))
        object.__setattr__(self, "bins", _pair(self.bins, "calibration.bins",
                                               "theta_bins", "phi_bins"))
        object.__setattr__(self, "seed", _int(self.seed, "calibration.seed", 0,
                                              (1 << 64) - 1))

    @classmethod
    def coerce(cls, settings) -> "CalibrationSettings":
        """None (the defaults), a dict of fields, or CalibrationSettings."""
        if settings is None:
            return cls()
        if isinstance(settings, cls):
            return settings
        if isinstance(settings, dict):
            return cls.from_dict(settings)
        raise InputError("calibration", f"expected calibration settings (a table of "
                         f"{', '.join(_FIELDS)}), got {type(settings).__name__}")

    @classmethod
    def from_dict(cls, d) -> "CalibrationSettings":
        d = dict(d or {})
        for k in d:
            if k not in _FIELDS:
                raise InputError(f"calibration.{k}", f"unknown setting; valid: "
                                 f"{', '.join(_FIELDS)}")
        return cls(**d)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["nodes"], d["bins"] = list(self.nodes), list(self.bins)
        return d

    def phi_nodes(self, isotropic: bool) -> int:
        """φ nodes the material uses: 1 for an isotropic stack."""
        return 1 if isotropic else self.nodes[1]

    def walked_nodes(self, isotropic: bool) -> int:
        """Incident directions that get walks: θ = 0 is one direction for every φ."""
        nj = self.phi_nodes(isotropic)
        return 1 + (self.nodes[0] - 1) * nj

    def walks(self, isotropic: bool) -> int:
        """Total Monte Carlo walks of a calibration."""
        return self.samples * self.walked_nodes(isotropic)

    def estimated_seconds(self, isotropic: bool) -> float:
        """About how long a calibration with these settings takes on the reference
        machine (:data:`SECONDS_PER_WALK` per walk)."""
        return self.walks(isotropic) * SECONDS_PER_WALK

    def describe(self) -> str:
        return (f"{self.nodes[0]}×{self.nodes[1]} nodes, {self.bins[0]}×{self.bins[1]} bins, "
                f"2^{math.log2(self.samples):.4g} walks per node")
