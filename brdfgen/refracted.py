"""The refracted-lobe model's per-material tables (kernels/refracted.h): the direction
cache and the weight table with the energy cap after it, computed by the float64 twin (brdfgen.reference.refracted) on
the host and read by the kernels and the twin alike.

Computing them takes a fraction of a second in NumPy (REFR_NODES walks of the stack and
REFR_MS_NODES × 2 lattices of REFR_MS_LATTICE² visible normals per deeper interface), so
the tables of the materials evaluated last are kept (REFRACTED_TABLES_KEPT).  Because both
back-ends read the same float64 tables, the kernels agree with the twin to their
arithmetic's rounding.
"""

from __future__ import annotations

import numpy as np

from .host_tables import HOST_TABLES_KEPT, cached_host_tables
from .lut.model import model_luts
from .material import Material
from .options import ModelOptions

__all__ = ["refracted_tables", "refracted_tile_records", "refracted_cap_binds",
           "REFRACTED_TABLES_KEPT"]

#: Materials (with their options and LUTs) whose tables are kept in memory (they are
#: also cached on disk: brdfgen.host_tables).
REFRACTED_TABLES_KEPT = HOST_TABLES_KEPT


def refracted_tables(material: Material, options: ModelOptions, luts: dict | None = None):
    """(direction cache (REFR_NODES, MAX_INTERFACES, REFR_RECORD), flat weight table
    (REFR_MS_NODES, MAX_INTERFACES, REFR_MS_RECORD) followed by the energy cap table
    (REFR_CAP_SIZE: the bounds on the top and deeper lobes' albedos)) of ``material`` under the refracted
    ``options``; luts: name -> packed model LUT (None: the model's own)."""
    from .reference.refracted import refracted_cache, refracted_cap_table, refracted_ms_table
    if luts is None:
        luts = model_luts(options)
    dummy = np.zeros(1)
    # the packed model LUTs are read-only float64 already: asarray keeps the object (the
    # host-table key hashes each read-only array once per process)
    fgd, fgt, spread = (np.asarray(luts.get(n, dummy), np.float64)
                        for n in ("fgd", "fgt", "spread"))
    packed = material.pack()

    def compute():
        cache = refracted_cache(packed, options.bits(), fgd, fgt, spread)
        weights = refracted_ms_table(packed, len(material.layers), cache, options.bits(),
                                     fgd, fgt)
        cap = refracted_cap_table(packed, len(material.layers), cache, weights,
                                  options.bits())
        return cache, np.concatenate([weights.ravel(), cap.ravel()])

    tables = cached_host_tables("refracted", (packed, options.bits(), fgd, fgt, spread),
                                ("cache", "ms"), compute, __file__)
    return tables


def refracted_tile_records(cache, weights) -> np.ndarray:
    """The tile records (kernels/refracted_rows.h "The tile records") of a direction cache
    ``cache`` (n_nodes, MAX_INTERFACES, REFR_RECORD) and a weight table ``weights`` (the
    first REFR_MS_SIZE reals of refracted_tables' second array; what follows, the cap
    table, is not read): per interval j of each table and slot k, REFR_TILE_FIELDS pairs
    (value at node j, value at node j + 1 minus it), slot-major (a slot's intervals
    contiguous), the weight table's part first; flat float64.  The same values as the two tables' linear interpolation, rounding
    apart (the difference is formed in float64 before the upload's rounding).  NumPy on
    ~20 kB: microseconds, so built with the device arguments rather than cached."""
    from .reference.layer_layout import MAX_INTERFACES
    from .reference.refracted import REFR_ISO, REFR_KPAR, REFR_KPERP, REFR_MS_NODES, \
        REFR_MS_RECORD, REFR_MS_SIZE, REFR_P, REFR_Q, REFR_RECORD, REFR_T
    from .reference.refracted_rows import REFR_TILE_FIELDS, REFR_TILE_ISO, REFR_TILE_KPAR, \
        REFR_TILE_KPERP, REFR_TILE_P, REFR_TILE_Q, REFR_TILE_T
    cache = np.asarray(cache, np.float64).reshape(-1, MAX_INTERFACES, REFR_RECORD)
    ms = np.asarray(weights, np.float64).ravel()[:REFR_MS_SIZE].reshape(
        REFR_MS_NODES, MAX_INTERFACES, REFR_MS_RECORD)
    rec = np.zeros(cache.shape[:2] + (REFR_TILE_FIELDS,))
    rec[:, :, REFR_TILE_T:REFR_TILE_T + 3] = cache[:, :, REFR_T:REFR_T + 3]
    rec[:, :, REFR_TILE_P] = cache[:, :, REFR_P]
    rec[:, :, REFR_TILE_ISO] = cache[:, :, REFR_ISO]
    # slot k holds the crossing above it (slot k - 1); slot 0 has none
    for tile_field, field in ((REFR_TILE_Q, REFR_Q), (REFR_TILE_KPAR, REFR_KPAR),
                              (REFR_TILE_KPERP, REFR_KPERP)):
        rec[:, 1:, tile_field] = cache[:, :-1, field]
    w = np.zeros(ms.shape[:2] + (REFR_TILE_FIELDS,))
    w[:, :, :REFR_MS_RECORD] = ms

    def pairs(t):
        # (node, slot, field) -> (slot, interval, field, (value, difference))
        return np.stack([t[:-1], t[1:] - t[:-1]], -1).transpose(1, 0, 2, 3).ravel()
    return np.concatenate([pairs(w), pairs(rec)])


#: Slack below which refracted_cap_binds reports the cap as binding: far above the
#: rounding of the kernels' bilinear look-ups (float32: ~1e-7), so where it reports 0 the
#: kernels' cap is exactly 1.
CAP_FREE_MARGIN = 1e-4


def refracted_cap_binds(ms) -> bool:
    """Whether the energy cap of the tables ``ms`` (refracted_tables' second array) can be
    below 1 at some direction.  The cap (kernels/refracted.h refracted_cap) is
    min(1, max(0, 1 − A_top) / A_deep) of two bilinear look-ups in u = sqrt(cos θ) that
    share their u cell, so on a cell it is 1 wherever the largest A_deep of the cell's two
    u rows is below 1 minus their largest A_top; False when that holds, by
    CAP_FREE_MARGIN, on every cell and channel (the pair kernel then skips the cap:
    refracted_rows.h refracted_tile_deeper)."""
    from .reference.refracted import REFR_CAP_DEEP, REFR_CAP_MU, REFR_CAP_PHI, \
        REFR_CAP_SIZE, REFR_CAP_T, REFR_CAP_TOP, REFR_MS_SIZE
    ms = np.asarray(ms, np.float64).ravel()
    if ms.size == REFR_MS_SIZE:
        return False                    # no cap table: the cap is 1
    cap = ms[REFR_MS_SIZE:REFR_MS_SIZE + REFR_CAP_SIZE]
    top = cap[REFR_CAP_TOP:REFR_CAP_DEEP].reshape(REFR_CAP_MU, REFR_CAP_T, 3).max(axis=1)
    deep = cap[REFR_CAP_DEEP:].reshape(REFR_CAP_MU, REFR_CAP_PHI, 3).max(axis=1)
    top_cell = np.maximum(top[:-1], top[1:])
    deep_cell = np.maximum(deep[:-1], deep[1:])
    return not bool(np.all(deep_cell < 1.0 - top_cell - CAP_FREE_MARGIN))
