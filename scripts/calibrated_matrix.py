#!/usr/bin/env python3
"""The accuracy benchmark's three-model part alone, on its full matrix (docs/calibrated.md
"Accuracy").

Runs ``brdfgen.accuracy.models.run_models`` exactly as ``brdfgen bench accuracy`` (full
size) does after its analytic part: every one of the 51 stacks calibrated at the default
settings (2^20 walks per node), the class representatives also at 2^16 and 2^18, each
scored held out at the benchmark's 9 directions against Monte Carlo lobes of other seeds
(the same references as the full benchmark: the same seeds), the analytic model
(``ModelOptions()``) scored on the same cases, plus the per-evaluation and per-table times
and the pointwise reference's noise.  It leaves out the analytic part's 60 option sets
(half an hour here), which do not depend on the calibrated tier.

Usage (from the repository root)::

    .venv/bin/python scripts/calibrated_matrix.py -o OUT.json [--cases NAME,NAME,...]
    .venv/bin/python scripts/calibrated_matrix.py --summary OUT.json [--before RESULTS.json]

``--summary`` prints the tables of docs/calibrated.md: mean / worst lobe rRMSE (noise
removed) and albedo error of both models, at θ ≥ 75°, per class and per incident angle,
the worst cases and the calibration times; ``--before`` (a run's OUT.json, or a full
benchmark's results.json) adds the case-by-case comparison on the same references.
"""

from __future__ import annotations

import argparse
import collections
import json
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT)]

DEFAULT_BUDGET = 1 << 20


def run(out_path, names) -> None:
    from brdfgen.accuracy import models as M
    from brdfgen.accuracy.benchmark import AccuracyConfig, _case_seed, _jsonable
    from brdfgen.accuracy.materials import CLASSES, material_matrix
    cases = material_matrix("full")
    if names:
        cases = [c for c in cases if c.name in names]
    acfg = AccuracyConfig.preset("full", models="full")
    classes = [c for c in CLASSES if any(cs.klass == c for cs in cases)]
    representative = {c: next(cs for cs in cases if cs.klass == c) for c in classes}
    t0 = time.perf_counter()
    out = M.run_models(cases, representative, acfg, {}, _case_seed,
                       log=lambda s: print(s, flush=True))
    out["wall_seconds"] = time.perf_counter() - t0
    pathlib.Path(out_path).write_text(json.dumps(_jsonable(out), indent=1))
    print(f"written {out_path} ({out['wall_seconds']:.0f} s)")


def _models(path):
    doc = json.loads(pathlib.Path(path).read_text())
    return doc.get("models", doc)


def _rows(m, model, budget=None):
    return [x for x in m["rows"] if x["model"] == model
            and (budget is None or x["samples"] == budget)]


def _stats(values) -> str:
    v = 100.0 * np.asarray(values, np.float64)
    return f"{v.mean():.2f} % / {v.max():.2f} %" if v.size else "—"


def _key(x):
    return x["case"], x["theta_deg"], x["phi_deg"]


def summary(path, before=None) -> None:
    m = _models(path)
    cal, ana = _rows(m, "calibrated", DEFAULT_BUDGET), _rows(m, "analytic")
    print(f"{len(cal)} cases, {len({x['case'] for x in cal})} stacks (mean / worst)")
    for name, r in (("analytic", ana), ("calibrated", cal)):
        g = [x for x in r if x["theta_deg"] >= 75.0]
        print(f"  {name:10s} lobe rRMSE {_stats([x['corrected'] for x in r])}, albedo "
              f"{_stats([x['albedo_err'] for x in r])}; θ ≥ 75°: lobe "
              f"{_stats([x['corrected'] for x in g])}, albedo "
              f"{_stats([x['albedo_err'] for x in g])}")
    by_class = collections.defaultdict(list)
    for x in cal:
        by_class[x["class"]].append(x)
    for c, r in by_class.items():
        print(f"    {c}: lobe {_stats([x['corrected'] for x in r])}, albedo "
              f"{_stats([x['albedo_err'] for x in r])}")
    by_angle = collections.defaultdict(list)
    for x in cal:
        by_angle[(x["theta_deg"], x["phi_deg"])].append(x)
    print("    albedo by incident (θ, φ): " + "; ".join(
        f"({t:g}°, {p:g}°) {_stats([x['albedo_err'] for x in r])}"
        for (t, p), r in sorted(by_angle.items())))
    for key, label in (("albedo_err", "albedo"), ("corrected", "lobe")):
        worst = sorted(cal, key=lambda x: -x[key])[:4]
        print(f"    worst {label}: " + ", ".join(
            f"{x['case']} at ({x['theta_deg']:g}°, {x['phi_deg']:g}°) {100 * x[key]:.2f} %"
            for x in worst))
    secs = [x["seconds"] for x in m["calibration_seconds"] if x["samples"] == DEFAULT_BUDGET]
    print(f"    calibration: {np.mean(secs):.1f} s mean, {np.max(secs):.1f} s max")
    if before:
        b = _models(before)
        old = {_key(x): x for x in _rows(b, "calibrated", DEFAULT_BUDGET)}
        pairs = [(x, old[_key(x)]) for x in cal if _key(x) in old]
        old_ana = {_key(x): x["corrected"] for x in _rows(b, "analytic")}
        d = [abs(x["corrected"] - old_ana[_key(x)]) for x in ana if _key(x) in old_ana]
        print(f"  against {before}: {len(pairs)} common cases; the analytic model's lobe "
              f"rRMSE differs by at most {100 * max(d, default=0.0):.3f} points (same "
              "references)")
        for key, label in (("corrected", "lobe rRMSE"), ("albedo_err", "albedo error")):
            a = np.array([p[0][key] for p in pairs])
            o = np.array([p[1][key] for p in pairs])
            print(f"    calibrated {label}: {100 * o.mean():.2f} → {100 * a.mean():.2f} % "
                  f"mean, {100 * o.max():.2f} → {100 * a.max():.2f} % worst; lower in "
                  f"{np.mean(a < o):.0%} of the cases")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("-o", "--output", help="results written here (JSON)")
    p.add_argument("--cases", help="only these stacks of the full matrix, comma separated")
    p.add_argument("--summary", metavar="JSON", help="summarise a finished run")
    p.add_argument("--before", metavar="JSON", help="with --summary: an earlier run to "
                   "compare case by case")
    a = p.parse_args()
    if a.summary:
        summary(a.summary, a.before)
        return
    if not a.output:
        p.error("give -o OUT.json (or --summary OUT.json)")
    run(a.output, a.cases.split(",") if a.cases else None)
    summary(a.output)


if __name__ == "__main__":
    main()
