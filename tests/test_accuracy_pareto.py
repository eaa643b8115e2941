"""Pareto front and the trade-off rule of the accuracy benchmark (brdfgen.accuracy.pareto)."""

from __future__ import annotations

import numpy as np
import pytest

from brdfgen.accuracy.pareto import ERROR_TOLERANCE, TIME_TOLERANCE, pareto_front, \
    pick_tradeoff


def brute_force_front(t, e):
    """Reference: p is on the front iff no q is ≤ in both and < in one."""
    n = len(t)
    out = []
    for i in range(n):
        if not (np.isfinite(t[i]) and np.isfinite(e[i])):
            out.append(False)
            continue
        dom = any(np.isfinite(t[j]) and np.isfinite(e[j]) and t[j] <= t[i] and e[j] <= e[i]
                  and (t[j] < t[i] or e[j] < e[i]) for j in range(n) if j != i)
        out.append(not dom)
    return np.array(out)


def test_front_of_a_known_set():
    t = np.array([1.0, 2.0, 3.0, 4.0, 2.5, 5.0, np.nan])
    e = np.array([5.0, 3.0, 1.0, 0.5, 3.5, 0.5, 0.1])
    # (2.5, 3.5) is dominated by (2, 3); (5, 0.5) by (4, 0.5); NaN is never on the front
    assert pareto_front(t, e).tolist() == [True, True, True, True, False, False, False]


def test_identical_points_are_both_on_the_front():
    assert pareto_front([1.0, 1.0, 2.0], [0.2, 0.2, 0.3]).tolist() == [True, True, False]


@pytest.mark.parametrize("seed", range(5))
def test_front_matches_brute_force_and_pick_is_on_it(seed):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.5, 2.0, 40)
    e = rng.uniform(0.01, 0.5, 40)
    t[:3] = t[3]                      # ties in time
    e[5:8] = e[8]                     # ties in error
    front = pareto_front(t, e)
    assert np.array_equal(front, brute_force_front(t, e))
    i = pick_tradeoff(t, e)
    assert front[i]
    assert e[i] <= np.min(e) * (1 + ERROR_TOLERANCE) + 1e-15


def test_pick_trades_only_beyond_the_noise_margins():
    # all within 5 % of the best error; 1.0 and 1.1 are "equally fast" (15 %), so the more
    # accurate of those two wins, not the fastest and not the most accurate overall
    t = np.array([1.0, 1.1, 2.0])
    e = np.array([0.104, 0.100, 0.0999])
    assert pick_tradeoff(t, e) == 1
    # a real speed-up (2×) at equal-within-noise error is taken
    assert pick_tradeoff([1.0, 2.0], [0.1040, 0.1000]) == 0
    # a real accuracy gain (20 %) is not traded for speed
    assert pick_tradeoff([1.0, 1.05], [0.12, 0.10]) == 1
    assert TIME_TOLERANCE > 0 and ERROR_TOLERANCE > 0


def test_preference_decides_only_between_candidates():
    # f32 / f64 twins: equal errors, the f64 measured faster by timing noise -> f32 wins;
    # but a preferred point outside the margins is never picked
    t = np.array([1.10, 1.00, 3.0])
    e = np.array([0.1000, 0.0999, 0.1000])
    assert pick_tradeoff(t, e) == 1
    assert pick_tradeoff(t, e, preference=[0, 1, 0]) == 0
    assert pick_tradeoff([1.0, 2.0], [0.1, 0.1], preference=[1, 0]) == 0


def test_pick_rejects_no_finite_points():
    with pytest.raises(ValueError):
        pick_tradeoff([np.nan], [1.0])
