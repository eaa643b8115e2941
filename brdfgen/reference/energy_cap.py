"""Twin of ``kernels/energy_cap.h``: an energy cap table's two bounds -- of an exact top
lobe's directional albedo A_top and of the albedo A_lobes of the lobes below it -- and the
cap c(w) = min(1, max(0, 1 − A_top(w)) / A_lobes(w)) they give (docs/accuracy.md "Energy
and limits").  ``cap`` is the table (REFR_CAP_SIZE reals, layout in the header), read by
the refracted lobes' cap (refracted.py) and the statistical lobes' (statistical_cap.py).
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from .frame import to_layer_frame

__all__ = ["REFR_CAP_MU", "REFR_CAP_T", "REFR_CAP_PHI", "REFR_CAP_FRAME", "REFR_CAP_TOP",
           "REFR_CAP_DEEP", "REFR_CAP_SIZE", "energy_cap_top", "energy_cap_lobes",
           "energy_cap"]

_H = header_defines("energy_cap.h")
REFR_CAP_MU, REFR_CAP_T, REFR_CAP_PHI = _H["REFR_CAP_MU"], _H["REFR_CAP_T"], _H["REFR_CAP_PHI"]
REFR_CAP_FRAME = _H["REFR_CAP_FRAME"]
#: offsets of the two bound tables in the cap table, and its size (kernels/energy_cap.h)
REFR_CAP_TOP = REFR_CAP_FRAME
REFR_CAP_DEEP = REFR_CAP_FRAME + REFR_CAP_MU * REFR_CAP_T * 3
REFR_CAP_SIZE = REFR_CAP_DEEP + REFR_CAP_MU * REFR_CAP_PHI * 3


def _cap_u(w):
    """Fractional node (...) of sqrt(cos θ) on the cap table's REFR_CAP_MU nodes, its cell."""
    u = np.sqrt(np.clip(w[..., 2], 0.0, 1.0)) * (REFR_CAP_MU - 1)
    i = np.minimum(u.astype(np.int64), REFR_CAP_MU - 2)
    return i, (u - i)[..., None]


def energy_cap_top(cap, w):
    """The bound on the top lobe's directional albedo A_top (N, 3) at directions w (N, 3)
    from the cap table: bilinear in u = sqrt(cos θ) and the log-roughness coordinate
    t = (ln α(φ') − ln α_y) / (ln α_x − ln α_y) of w's azimuth φ' in the top interface's
    frame, α(φ')² = α_x² cos² φ' + α_y² sin² φ' (0 if isotropic)."""
    cap = np.asarray(cap, np.float64).ravel()
    w = np.asarray(w, np.float64)
    i, wu = _cap_u(w)
    wl = to_layer_frame(w, cap[0], cap[1])
    r2 = wl[..., 0] ** 2 + wl[..., 1] ** 2
    c2 = np.where(r2 > 0.0, wl[..., 0] ** 2 / np.where(r2 > 0.0, r2, 1.0), 1.0)
    a2 = cap[2] * c2 + cap[3] * (1.0 - c2)
    t = np.clip((0.5 * np.log(a2) - cap[4]) * cap[5], 0.0, 1.0) * (REFR_CAP_T - 1)
    j = np.minimum(t.astype(np.int64), REFR_CAP_T - 2)
    wt = (t - j)[..., None]
    top = cap[REFR_CAP_TOP:REFR_CAP_DEEP].reshape(REFR_CAP_MU, REFR_CAP_T, 3)
    lo = top[i, j] + (top[i, j + 1] - top[i, j]) * wt
    hi = top[i + 1, j] + (top[i + 1, j + 1] - top[i + 1, j]) * wt
    return lo + (hi - lo) * wu


def energy_cap_lobes(cap, w):
    """The bound on the lower lobes' directional albedo A_lobes (N, 3) at directions w
    (N, 3) from the cap table: bilinear in u = sqrt(cos θ) and φ ∈ [0, π), periodic in
    φ."""
    cap = np.asarray(cap, np.float64).ravel()
    w = np.asarray(w, np.float64)
    i, wu = _cap_u(w)
    deep = cap[REFR_CAP_DEEP:REFR_CAP_SIZE].reshape(REFR_CAP_MU, REFR_CAP_PHI, 3)
    phi = np.arctan2(w[..., 1], w[..., 0])
    t = np.where(phi < 0.0, phi + np.pi, phi) * (1.0 / np.pi) * REFR_CAP_PHI
    j = np.minimum(t.astype(np.int64), REFR_CAP_PHI - 1)
    wp = (t - j)[..., None]
    j1 = (j + 1) % REFR_CAP_PHI
    lo = deep[i, j] + (deep[i, j1] - deep[i, j]) * wp
    hi = deep[i + 1, j] + (deep[i + 1, j1] - deep[i + 1, j]) * wp
    return lo + (hi - lo) * wu


def energy_cap(cap, w):
    """The energy cap c(w) (N, 3) at directions w (N, 3): min(1, max(0, 1 − A_top) /
    A_lobes) from the bounds energy_cap_top and energy_cap_lobes."""
    room = np.maximum(1.0 - energy_cap_top(cap, w), 0.0)
    deep = energy_cap_lobes(cap, w)
    # divided only where the lower lobes exceed the room (deep > room >= 0 there): a
    # denormal deep elsewhere would overflow the quotient it does not use
    return np.divide(room, deep, out=np.ones_like(deep), where=deep > room)
