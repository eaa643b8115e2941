"""Aggregation of the accuracy benchmark's per-case results: flat rows (one per case ×
option set) and their means per group -- what the benchmark chooses defaults from and the
report (:mod:`.report`) tabulates and plots."""

from __future__ import annotations

import numpy as np

__all__ = ["METRICS", "case_rows", "aggregate"]

METRICS = ("corrected", "rrmse", "floor", "albedo_err", "lobe_energy_err", "width_err",
           "orientation_err")


def case_rows(results, option_sets) -> list:
    """Flat rows (one per case × option set) with every metric."""
    rows = []
    for res in results:
        for s in option_sets:
            st = res["sets"].get(s.key)
            if st is None:
                continue
            md = res["models"][s.model_key]
            rows.append({"case": res["case"], "class": res["class"], "group": res["group"],
                         "theta_deg": res["theta_deg"], "set": s.key, "model": s.model_key,
                         "corrected": st["corrected"], "rrmse": st["rrmse"],
                         "floor": st["floor"], "albedo_err": st["albedo_err"],
                         "lobe_energy_err": md["lobe_energy_err_total"],
                         "width_err": md["width_err"], "orientation_err": md["orientation_err"]})
    return rows


def _nanmean(x):
    x = np.asarray([v for v in x if v is not None], np.float64)
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else float("nan")


def aggregate(rows, keys, by=("class",)) -> dict:
    """Mean of every metric per option set and per value of the ``by`` fields:
    {set: {group_tuple: {metric: mean}}}; group_tuple () for everything."""
    out = {}
    for k in keys:
        sel = [r for r in rows if r["set"] == k]
        groups = {}
        for r in sel:
            groups.setdefault(tuple(r[b] for b in by), []).append(r)
        out[k] = {g: {m: _nanmean([r[m] for r in rs]) for m in METRICS}
                  for g, rs in groups.items()}
    return out
