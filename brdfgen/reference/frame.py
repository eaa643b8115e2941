"""Twin of ``kernels/frame.h``: direction helpers in the local frame (z = normal)."""

from __future__ import annotations

import numpy as np

__all__ = [
    "dot", "cos_theta", "abs_cos_theta", "cos2_theta", "sin2_theta", "to_layer_frame",
    "from_layer_frame", "reflect", "half_vector", "refract", "safe_sqrt",
]


def dot(a, b):
    """Dot product over the last axis."""
    return np.sum(np.asarray(a) * np.asarray(b), axis=-1)


def safe_sqrt(x):
    """sqrt clamped at 0 for tiny negative round-off."""
    return np.sqrt(np.maximum(x, 0.0))


def cos_theta(w):
    return np.asarray(w)[..., 2]


def abs_cos_theta(w):
    return np.abs(np.asarray(w)[..., 2])


def cos2_theta(w):
    return np.asarray(w)[..., 2] ** 2


def sin2_theta(w):
    return np.maximum(0.0, 1.0 - np.asarray(w)[..., 2] ** 2)


def to_layer_frame(w, cos_phi, sin_phi):
    """Express surface-frame directions in a layer frame rotated by φ about z."""
    w = np.asarray(w, dtype=np.float64)
    x = cos_phi * w[..., 0] + sin_phi * w[..., 1]
    y = -sin_phi * w[..., 0] + cos_phi * w[..., 1]
    return np.stack(np.broadcast_arrays(x, y, w[..., 2]), axis=-1)


def from_layer_frame(w, cos_phi, sin_phi):
    """Inverse of :func:`to_layer_frame`."""
    w = np.asarray(w, dtype=np.float64)
    x = cos_phi * w[..., 0] - sin_phi * w[..., 1]
    y = sin_phi * w[..., 0] + cos_phi * w[..., 1]
    return np.stack(np.broadcast_arrays(x, y, w[..., 2]), axis=-1)


def reflect(w, n):
    """Mirror w about n: 2 (w·n) n − w."""
    return 2.0 * dot(w, n)[..., None] * n - w


def half_vector(wi, wo):
    """Unit half vector of wi + wo turned to +z; zero vector where wi = −wo."""
    h = np.asarray(wi, dtype=np.float64) + np.asarray(wo, dtype=np.float64)
    len2 = dot(h, h)
    ok = len2 > 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.where(ok[..., None], h / np.sqrt(np.where(ok, len2, 1.0))[..., None], 0.0)
    return np.where((h[..., 2] < 0.0)[..., None], -h, h)


def refract(w, n, eta):
    """Refract w through a surface of relative IOR eta = η_t/η_i.

    Returns ``(ok, wt)``: ok is False on total internal reflection (wt is then 0).
    """
    w = np.asarray(w, dtype=np.float64)
    cos_i = dot(n, w)
    sin2_i = np.maximum(0.0, 1.0 - cos_i**2)
    sin2_t = sin2_i / eta**2
    ok = sin2_t < 1.0
    cos_t = np.sqrt(np.where(ok, 1.0 - sin2_t, 0.0))
    wt = -w / np.asarray(eta)[..., None] + ((cos_i / eta - cos_t)[..., None]) * n
    return ok, np.where(ok[..., None], wt, 0.0)
