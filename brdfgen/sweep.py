"""Evaluate a material over a grid of spherical angles (degrees), for ``brdfgen eval``."""

from __future__ import annotations

import itertools

import numpy as np

from .conventions import spherical_to_direction
from .errors import InputError
from .evaluate import evaluate

__all__ = ["evaluate_sweep"]


def _angles(values, name, lo, hi):
    a = np.asarray(values, np.float64)
    if a.size == 0 or not np.all(np.isfinite(a)) or np.any(a < lo) or np.any(a > hi):
        raise InputError(name, f"angles must be finite degrees in [{lo}, {hi}], got {values}")
    return a


def evaluate_sweep(material, theta_i, phi_i, theta_o, phi_o, **kwargs):
    """Rows (θi, φi, θo, φo, f_R, f_G, f_B) for every combination of the given angles
    (degrees; θ in [0, 90], φ in [-360, 360])."""
    ti = _angles(theta_i, "theta_i", 0.0, 90.0)
    pi = _angles(phi_i, "phi_i", -360.0, 360.0)
    to = _angles(theta_o, "theta_o", 0.0, 90.0)
    po = _angles(phi_o, "phi_o", -360.0, 360.0)
    combos = np.array(list(itertools.product(ti, pi, to, po)))
    rad = np.radians(combos)
    wi = spherical_to_direction(rad[:, 0], rad[:, 1])
    wo = spherical_to_direction(rad[:, 2], rad[:, 3])
    f = evaluate(material, wi, wo, **kwargs)
    return np.concatenate([combos, f], axis=1)
