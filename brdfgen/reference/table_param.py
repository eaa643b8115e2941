"""Twin of ``kernels/table_param.h``: table cell -> direction pair, and the Rusinkiewicz
half/difference angles <-> (wi, wo).

Rusinkiewicz 1998: h = normalize(wi + wo) has angles (θh, φh); d = Ry(−θh) Rz(−φh) wi
has (θd, φd); so wi = Rz(φh) Ry(θh) d and wo = Rz(φh) Ry(θh) (−dx, −dy, dz) (the mirror of
wi about h: swapping wi and wo is φd → φd + π).  Angles in radians; directions (..., 3)
in the surface frame of :mod:`brdfgen.conventions`.  Functions with pointer outputs on the
device return tuples here.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from .frame import half_vector

__all__ = ["TABLE_PARAM_RUSINKIEWICZ", "TABLE_PARAM_SPHERICAL", "TABLE_INVALID",
           "half_frame_to_surface", "half_diff_cs_to_directions", "half_diff_to_directions",
           "azimuth", "directions_to_half_diff", "spherical_cs_to_direction",
           "table_cell_indices", "table_cell_directions", "table_value", "table_trig"]

_H = header_defines("table_param.h")
TABLE_PARAM_RUSINKIEWICZ = _H["TABLE_PARAM_RUSINKIEWICZ"]
TABLE_PARAM_SPHERICAL = _H["TABLE_PARAM_SPHERICAL"]
#: Stored for cells whose pair has wi or wo at or below the horizon (MERL: negative = none).
TABLE_INVALID = _H["TABLE_INVALID"]


def half_frame_to_surface(v, cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h):
    """Rz(φh) Ry(θh) v for vectors v (..., 3) of the half-vector frame."""
    v = np.asarray(v, np.float64)
    ax = cos_theta_h * v[..., 0] + sin_theta_h * v[..., 2]
    az = -sin_theta_h * v[..., 0] + cos_theta_h * v[..., 2]
    return np.stack(np.broadcast_arrays(cos_phi_h * ax - sin_phi_h * v[..., 1],
                                        sin_phi_h * ax + cos_phi_h * v[..., 1], az), -1)


def half_diff_cs_to_directions(cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h, cos_theta_d,
                               sin_theta_d, cos_phi_d, sin_phi_d):
    """(wi, wo) of Rusinkiewicz angles given by their cosines and sines."""
    d = np.stack(np.broadcast_arrays(sin_theta_d * cos_phi_d, sin_theta_d * sin_phi_d,
                                     cos_theta_d), -1).astype(np.float64)
    mirrored = d * np.array([-1.0, -1.0, 1.0])
    cs = (cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h)
    return half_frame_to_surface(d, *cs), half_frame_to_surface(mirrored, *cs)


def half_diff_to_directions(theta_h, phi_h, theta_d, phi_d):
    """(wi, wo), each (..., 3), of Rusinkiewicz angles θh, φh, θd, φd (radians)."""
    th, ph, td, pd = (np.asarray(x, np.float64) for x in (theta_h, phi_h, theta_d, phi_d))
    return half_diff_cs_to_directions(np.cos(th), np.sin(th), np.cos(ph), np.sin(ph),
                                      np.cos(td), np.sin(td), np.cos(pd), np.sin(pd))


def azimuth(y, x):
    """atan2(y, x) wrapped to [0, 2π)."""
    phi = np.arctan2(y, x)
    return np.where(phi < 0.0, phi + 2.0 * np.pi, phi)


def directions_to_half_diff(wi, wo):
    """Rusinkiewicz angles (θh, φh, θd, φd) of direction pairs: θ in [0, π], φ in [0, 2π).

    φh is 0 where h is the normal; every angle is 0 where wi = −wo (no half vector).
    """
    wi = np.asarray(wi, np.float64)
    h = half_vector(wi, wo)
    ok = np.sum(h * h, axis=-1) > 0.0
    cos_th = h[..., 2]
    sin_th = np.sqrt(h[..., 0] ** 2 + h[..., 1] ** 2)
    pole = ~(sin_th > 0.0)
    safe = np.where(pole, 1.0, sin_th)
    cos_ph = np.where(pole, 1.0, h[..., 0] / safe)
    sin_ph = np.where(pole, 0.0, h[..., 1] / safe)
    bx = cos_ph * wi[..., 0] + sin_ph * wi[..., 1]
    by = -sin_ph * wi[..., 0] + cos_ph * wi[..., 1]
    dx = cos_th * bx - sin_th * wi[..., 2]
    dz = sin_th * bx + cos_th * wi[..., 2]
    theta_h = np.arctan2(sin_th, cos_th)
    phi_h = np.where(pole, 0.0, azimuth(h[..., 1], h[..., 0]))
    theta_d = np.arctan2(np.sqrt(dx * dx + by * by), dz)
    phi_d = azimuth(by, dx)
    return tuple(np.where(ok, a, 0.0) for a in (theta_h, phi_h, theta_d, phi_d))


def spherical_cs_to_direction(cos_theta, sin_theta, cos_phi, sin_phi):
    """Unit vectors (..., 3) from cos/sin of θ (from z) and φ (from x toward y)."""
    return np.stack(np.broadcast_arrays(sin_theta * cos_phi, sin_theta * sin_phi, cos_theta),
                    -1).astype(np.float64)


def table_cell_indices(flat, n0, n1, n2, n3):
    """The four sample indices (i0, i1, i2, i3) of C-order cells ``flat``."""
    flat = np.asarray(flat, np.int64)
    i3 = flat % n3
    flat = flat // n3
    i2 = flat % n2
    flat = flat // n2
    return flat // n1, flat % n1, i2, i3


def table_trig(logical_values) -> np.ndarray:
    """The ``trig`` buffer of table_param.h: for each of the 4 logical axes (arrays of
    sample angles, radians), its cosines then its sines."""
    parts = []
    for v in logical_values:
        v = np.asarray(v, np.float64)
        parts += [np.cos(v), np.sin(v)]
    return np.concatenate(parts)


def table_cell_directions(flat, param, n0, n1, n2, n3, trig):
    """(wi, wo) of table cells ``flat`` (layout of table_param.h)."""
    i0, i1, i2, i3 = table_cell_indices(flat, n0, n1, n2, n3)
    trig = np.asarray(trig, np.float64)
    o1, o2, o3 = 2 * n0, 2 * (n0 + n1), 2 * (n0 + n1 + n2)
    c0, s0 = trig[i0], trig[n0 + i0]
    c1, s1 = trig[o1 + i1], trig[o1 + n1 + i1]
    c2, s2 = trig[o2 + i2], trig[o2 + n2 + i2]
    c3, s3 = trig[o3 + i3], trig[o3 + n3 + i3]
    if param == TABLE_PARAM_RUSINKIEWICZ:
        return half_diff_cs_to_directions(c0, s0, c1, s1, c2, s2, c3, s3)
    return spherical_cs_to_direction(c0, s0, c1, s1), spherical_cs_to_direction(c2, s2, c3, s3)


def table_value(f, wi, wo):
    """What a table stores for f (..., 3) at (wi, wo): TABLE_INVALID where wi or wo is at
    or below the horizon, 0 where f is not finite, else f."""
    f = np.asarray(f, np.float64)
    above = (np.asarray(wi)[..., 2] > 0.0) & (np.asarray(wo)[..., 2] > 0.0)
    clean = np.where(np.isfinite(f), f, 0.0)
    return np.where(above[..., None], clean, TABLE_INVALID)
