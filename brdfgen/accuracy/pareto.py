"""Pareto front of (run time, error) and the trade-off rule that picks the defaults."""

from __future__ import annotations

import numpy as np

__all__ = ["pareto_front", "pick_tradeoff", "tradeoff_candidates", "ERROR_TOLERANCE",
           "TIME_TOLERANCE"]

#: Option sets within this relative margin of the smallest error count as equally
#: accurate (the errors carry their reference's noise and the quadrature's 0.5 %) ...
ERROR_TOLERANCE = 0.05
#: ... and within this margin of the fastest of those as equally fast (repeated timings
#: of one option set on the shared 2-core machine spread by about ±10 %).
TIME_TOLERANCE = 0.15


def pareto_front(time, error) -> np.ndarray:
    """Boolean mask (N,) of the points no other point dominates (minimising both): q
    dominates p when q is no worse in both and strictly better in one.  NaN points are
    never on the front."""
    t, e = np.asarray(time, np.float64), np.asarray(error, np.float64)
    ok = np.isfinite(t) & np.isfinite(e)
    front = ok.copy()
    for i in np.flatnonzero(ok):
        better_eq = ok & (t <= t[i]) & (e <= e[i])
        strictly = (t < t[i]) | (e < e[i])
        if np.any(better_eq & strictly):
            front[i] = False
    return front


def tradeoff_candidates(time, error, error_tolerance: float = ERROR_TOLERANCE,
                        time_tolerance: float = TIME_TOLERANCE) -> np.ndarray:
    """Indices of the points that are as accurate and as fast as the best within the
    measurement margins: error within ``error_tolerance`` (relative) of the smallest, and
    time within ``time_tolerance`` of the fastest of those."""
    t, e = np.asarray(time, np.float64), np.asarray(error, np.float64)
    ok = np.isfinite(t) & np.isfinite(e)
    if not np.any(ok):
        raise ValueError("no finite (time, error) point")
    e_min = np.min(e[ok])
    cand = np.flatnonzero(ok & (e <= e_min * (1.0 + error_tolerance) + 1e-15))
    t_min = np.min(t[cand])
    return np.array([i for i in cand if t[i] <= t_min * (1.0 + time_tolerance)])


def pick_tradeoff(time, error, preference=None, error_tolerance: float = ERROR_TOLERANCE,
                  time_tolerance: float = TIME_TOLERANCE) -> int:
    """Index of the best measured trade-off among :func:`tradeoff_candidates` (as
    accurate and as fast as the best within the measurement margins): the smallest
    ``preference`` rank if given (a stated preference between points the measurement
    cannot separate, e.g. float32 over float64, whose errors agree to 1e-4), then the
    smallest error, then the fastest.  Differences below both margins are not measured,
    so the rule never trades accuracy for a speed-up that is timing noise, nor the
    reverse.  Without ``preference`` the pick is on the Pareto front (a point dominating
    it would be a candidate at least as fast and as accurate and win the tie-break); with
    it, on the front up to the two margins."""
    t, e = np.asarray(time, np.float64), np.asarray(error, np.float64)
    cand = tradeoff_candidates(t, e, error_tolerance, time_tolerance)
    pref = np.zeros(e.shape) if preference is None else np.asarray(preference, np.float64)
    return int(min(cand, key=lambda i: (pref[i], e[i], t[i])))
