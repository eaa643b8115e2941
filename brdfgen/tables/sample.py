"""Looking a baked table up at arbitrary direction pairs.

:func:`sample_table` converts (wi, wo) to the table's parameterisation (Rusinkiewicz
half/difference angles or the two directions' spherical angles, the NumPy twin of
kernels/table_param.h), applies the table's folds (module docstring of
:mod:`brdfgen.tables.spec`) and interpolates multilinearly in the axes' warped
coordinates by :meth:`brdfgen.io.Dataset.sample` with ``skip_negative=True`` (θh's sqrt
warp inverted, periodic axes wrapped, others clamped to the end samples; cells without a
value -- negative, below the horizon -- left out and the others' weights renormalised);
a pair with a direction at or below the horizon gives 0.
"""

from __future__ import annotations

import math

import numpy as np

from ..conventions import direction_to_spherical
from ..directions import check_direction_pairs
from ..errors import InputError
from ..io.dataset import Dataset
from ..reference.table_param import directions_to_half_diff

__all__ = ["sample_table", "table_parameterization", "table_folds", "table_coordinates"]

_RUSINKIEWICZ = {"theta_h", "theta_d", "phi_d"}
_SPHERICAL = {"theta_i", "theta_o", "phi_o"}
#: Direction pairs interpolated per block (bounds the temporaries).
_BLOCK = 1 << 17


def table_parameterization(ds: Dataset) -> str:
    """"rusinkiewicz" or "spherical", from the axis names."""
    names = {a.name for a in ds.axes}
    if _RUSINKIEWICZ <= names and names <= _RUSINKIEWICZ | {"phi_h"}:
        return "rusinkiewicz"
    if _SPHERICAL <= names and names <= _SPHERICAL | {"phi_i"}:
        return "spherical"
    raise InputError("dataset", f"not a BRDF table: axes {[a.name for a in ds.axes]}")


def table_folds(ds: Dataset) -> tuple:
    """The folds of a table: from its metadata, else read off its azimuth axes (a file
    declares every axis's range and periodicity, so this is not a guess)."""
    recorded = ds.meta.get("table", {}).get("folds") if isinstance(ds.meta, dict) else None
    if recorded is not None:
        return tuple(recorded)
    names = {a.name: a for a in ds.axes}
    folds = []
    azimuth = "phi_h" if "theta_h" in names else "phi_i"
    if azimuth not in names:
        folds.append("isotropy")
    elif names[azimuth].range[1] <= math.pi + 1e-9:
        folds.append("half_turn")
    last = names["phi_d"] if "phi_d" in names else names["phi_o"]
    if last.range[1] <= math.pi + 1e-9:
        folds.append("reciprocity" if last.periodic and "phi_d" in names else "mirror")
    return tuple(folds)


def _mirror(phi):
    """Fold an azimuth in [0, 2π) onto [0, π] by φ → 2π − φ (the y → −y mirror)."""
    return np.where(phi > math.pi, 2.0 * math.pi - phi, phi)


def table_coordinates(ds: Dataset, wi, wo) -> dict:
    """Axis name -> coordinate (radians) of each pair, folded into the table's ranges."""
    param = table_parameterization(ds)
    folds = table_folds(ds)
    names = {a.name for a in ds.axes}
    if param == "rusinkiewicz":
        th, ph, td, pd = directions_to_half_diff(wi, wo)
        if "reciprocity" in folds:
            pd = np.mod(pd, math.pi)
        elif "mirror" in folds:
            pd = _mirror(pd)
        coords = {"theta_h": th, "theta_d": td, "phi_d": pd}
        if "phi_h" in names:
            coords["phi_h"] = np.mod(ph, math.pi) if "half_turn" in folds else ph
        return coords
    ti, pi = direction_to_spherical(wi)
    to, po = direction_to_spherical(wo)
    if "phi_i" not in names:
        rel = np.mod(po - pi, 2.0 * math.pi)
        return {"theta_i": ti, "theta_o": to,
                "phi_o": _mirror(rel) if "mirror" in folds else rel}
    if "half_turn" in folds:
        turn = pi >= math.pi
        pi = np.where(turn, pi - math.pi, pi)
        po = np.where(turn, np.mod(po - math.pi, 2.0 * math.pi), po)
    return {"theta_i": ti, "phi_i": pi, "theta_o": to, "phi_o": po}


def sample_table(dataset: Dataset, wi, wo, method: str = "linear") -> np.ndarray:
    """f (..., n_channels) of a baked table at direction pairs wi, wo (unit vectors
    (..., 3) in the surface frame, broadcast together), in the table's units (1/sr).

    method: "linear" (multilinear in the warped coordinates, cells without a value left
    out) or "nearest" (the nearest cell; MERL's reference lookup).  Pairs with a
    direction at or below the horizon give 0.
    """
    if not isinstance(dataset, Dataset):
        raise InputError("dataset", f"expected a brdfgen.io.Dataset, got "
                         f"{type(dataset).__name__}")
    if method not in ("linear", "nearest"):
        raise InputError("method", f"{method!r} is not one of linear, nearest")
    wi, wo, shape = check_direction_pairs(wi, wo)
    out = np.zeros((wi.shape[0], dataset.data.shape[-1]))
    for s in range(0, wi.shape[0], _BLOCK):
        a, b = wi[s:s + _BLOCK], wo[s:s + _BLOCK]
        above = (a[:, 2] > 0.0) & (b[:, 2] > 0.0)
        if not above.any():
            continue
        coords = table_coordinates(dataset, a[above], b[above])
        out[s:s + _BLOCK][above] = dataset.sample(method, skip_negative=True, **coords)
    return out.reshape(shape + (dataset.data.shape[-1],))
