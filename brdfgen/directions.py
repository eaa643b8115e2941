"""Validation of direction arguments at the boundary (docs/design.md §1, §7): unit vectors
(..., 3) in the surface frame, as every public function that takes directions checks them.
"""

from __future__ import annotations

import numpy as np

from .conventions import UNIT_TOLERANCE
from .errors import InputError

__all__ = ["check_directions", "check_direction_pairs", "direction_array"]


def check_direction_pairs(wi, wo) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Validated unit vectors wi, wo broadcast together and flattened to (N, 3) each, and
    the broadcast shape (without the trailing 3) to reshape results to."""
    wi = check_directions(wi, "wi")
    wo = check_directions(wo, "wo")
    try:
        shape = np.broadcast_shapes(wi.shape[:-1], wo.shape[:-1])
    except ValueError:
        raise InputError("wo", f"shape {wo.shape} does not broadcast with wi {wi.shape}") \
            from None
    return (np.broadcast_to(wi, shape + (3,)).reshape(-1, 3),
            np.broadcast_to(wo, shape + (3,)).reshape(-1, 3), shape)


def direction_array(w, name: str) -> np.ndarray:
    """``w`` as an array (..., 3) of float32 or float64 (other numbers become float64), not
    copied when it already is one; only the shape is checked here -- the values where they
    are read (kernels/eval_pairs.cl load_pairs, or :func:`check_directions`)."""
    a = w if isinstance(w, np.ndarray) and w.dtype in (np.float32, np.float64) else None
    if a is None:
        try:
            a = np.asarray(w, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(name, "must be an array of shape (..., 3) of numbers") from None
    if a.ndim == 0 or a.shape[-1] != 3:
        raise InputError(name, f"must have shape (..., 3), got {a.shape}")
    return a


def check_directions(w, name: str) -> np.ndarray:
    """Validate an array (..., 3) of unit vectors; returns it as float64."""
    a = direction_array(w, name).astype(np.float64, copy=False)
    if not np.all(np.isfinite(a)):
        raise InputError(name, "contains NaN or infinity")
    with np.errstate(over="ignore"):      # |w| = inf for huge components: refused below
        norm = np.sqrt(np.sum(a * a, axis=-1))
    bad = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if np.any(bad):
        raise InputError(name, f"must be unit vectors (|w| = 1 ± {UNIT_TOLERANCE}); "
                         f"found |w| = {norm[bad].flat[0]:.6g}")
    return a
