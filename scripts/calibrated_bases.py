#!/usr/bin/env python3
"""The calibrated model on two analytic bases, held out (docs/calibrated.md "Accuracy").

Each stack is calibrated twice at the given walks per node (default the default
settings), once on ``ModelOptions()`` and once on the spread's RMS Jacobian
(``s_mode="measured_rms"``), and both calibrations and both analytic models are scored
against the same Monte Carlo lobes of other seeds at the accuracy benchmark's held-out
directions (brdfgen/accuracy/models.py: the benchmark's five angles at azimuth 0 and
21°, 57°, 75°, 86° between two φ nodes), with the benchmark's metrics.

Usage (from the repository root)::

    .venv/bin/python scripts/calibrated_bases.py -o OUT.jsonl [--samples 1048576] \\
        [--cases NAME,NAME,...]      # default: docs/calibrated.md's 14 stacks
    .venv/bin/python scripts/calibrated_bases.py --summary OUT.jsonl

One JSON line per (stack, base, direction); the summary prints, per base, the mean and
worst lobe rRMSE and albedo error of both models, by angle class, and the calibration
times.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT)]

#: docs/calibrated.md's 14 stacks: every class of the benchmark and its hardest members
CASES = ("coat0.01x0.01_gold0.01,coat0.05x0.01_gold0.2,coat0.1x0.01_gold0.3,"
         "coat0.2x0.01_gold0.5,coat0.5x0.01_gold0.01,coat_rot60,base_rot90,"
         "coat_absorbing_gold,coat_thick_absorbing_copper,coat_scattering_aluminium,"
         "coat_on_dielectric2,rough_coat_absorbing_dielectric,three_interfaces_aniso,"
         "three_interfaces_smooth")
BASES = {"defaults": {}, "measured_rms": {"s_mode": "measured_rms"}}


def run(out_path, names, samples) -> None:
    from brdfgen import evaluate
    from brdfgen.accuracy import models as M
    from brdfgen.accuracy.benchmark import AccuracyConfig, _case_seed
    from brdfgen.accuracy.materials import material_matrix
    from brdfgen.calibrated import build
    from brdfgen.material import Material
    from brdfgen.options import ModelOptions
    cases = {c.name: c for c in material_matrix("full")}
    acfg = AccuracyConfig.preset("full")
    cfg = M.ModelsConfig()
    settings = M._settings(cfg, samples)
    refs: dict = {}
    with open(out_path, "w") as out:
        for name in names:
            m = Material.from_dict(cases[name].material, name=name)
            for label, fields in BASES.items():
                opts = ModelOptions.from_dict(fields)
                t0 = time.perf_counter()
                cal = build.compute_calibration(m, settings, opts, None, progress=False)
                seconds = time.perf_counter() - t0
                for theta, phi, where in M.held_out_angles(m, settings, acfg.angles_deg,
                                                           cfg.extra_theta):
                    ref = M._reference(m, theta, phi, acfg, refs, _case_seed)
                    w = M._direction(theta, phi)
                    c = M.score_lobe(m, w, ref, lambda a, b: evaluate(
                        m, a, b, model="calibrated", calibration=cal, options=opts,
                        precision="float32"))
                    a = M.score_lobe(m, w, ref, lambda a, b: evaluate(
                        m, a, b, options=opts, precision="float32"))
                    row = {"case": name, "base": label, "theta": theta, "phi": phi,
                           "where": where, "cal": c["corrected"], "cal_alb": c["albedo_err"],
                           "ana": a["corrected"], "ana_alb": a["albedo_err"],
                           "cal_s": seconds}
                    out.write(json.dumps(row) + "\n")
                    out.flush()
                print(f"{name} on {label}: calibrated in {seconds:.1f} s", flush=True)


def _stats(rows, key) -> str:
    v = 100.0 * np.array([r[key] for r in rows])
    return f"{v.mean():.1f} % / {v.max():.1f} %"


def summary(path) -> None:
    rows = [json.loads(line) for line in open(path) if line.startswith("{")]
    for base in BASES:
        r = [x for x in rows if x["base"] == base]
        if not r:
            continue
        print(f"base {base}: {len(r)} cases, {len({x['case'] for x in r})} stacks "
              "(mean / worst)")
        print(f"  analytic   lobe rRMSE {_stats(r, 'ana')}, albedo error {_stats(r, 'ana_alb')}")
        print(f"  calibrated lobe rRMSE {_stats(r, 'cal')}, albedo error {_stats(r, 'cal_alb')}")
        for label, keep in (("θ ≤ 57°", lambda t: t <= 57.0), ("θ = 65°", lambda t: t == 65.0),
                            ("θ ≥ 75°", lambda t: t >= 75.0)):
            s = [x for x in r if keep(x["theta"])]
            print(f"    {label}: calibrated {_stats(s, 'cal')}, albedo {_stats(s, 'cal_alb')}; "
                  f"analytic {_stats(s, 'ana')}")
        worst = max(r, key=lambda x: x["cal"])
        print(f"  worst calibrated case: {worst['case']} at θ {worst['theta']:g}°, "
              f"φ {worst['phi']:g}°: {100 * worst['cal']:.1f} %")
        t = {x["case"]: x["cal_s"] for x in r}
        print(f"  calibration: {np.mean(list(t.values())):.1f} s mean, {max(t.values()):.1f} s max")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("-o", "--output", help="JSON lines written here")
    p.add_argument("--samples", type=int, default=1 << 20, help="walks per node")
    p.add_argument("--cases", default=CASES, help="stack names, comma separated")
    p.add_argument("--summary", metavar="JSONL", help="summarise a finished run")
    a = p.parse_args()
    if a.summary:
        summary(a.summary)
        return
    if not a.output:
        p.error("give -o OUT.jsonl (or --summary OUT.jsonl)")
    run(a.output, a.cases.split(","), a.samples)
    summary(a.output)


if __name__ == "__main__":
    main()
