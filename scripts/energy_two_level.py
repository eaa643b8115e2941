#!/usr/bin/env python3
"""The validation draw behind tests/test_energy.py's two-level albedo rule (the slow draw,
test03): the cheap quadrature's error against the full one, the full one's against n = 128
and float32 evaluations' against float64.

Usage (from the repository root)::

    .venv/bin/python scripts/energy_two_level.py validate --out rows.jsonl [--stacks 16]
    .venv/bin/python scripts/energy_two_level.py summary rows.jsonl
    .venv/bin/python scripts/energy_two_level.py counterexamples
    .venv/bin/python scripts/energy_two_level.py profile [--n 64] [--precision float64]
    .venv/bin/python scripts/energy_two_level.py convergence

``validate`` integrates, for the hard stacks (SLOW_DRAW_STACK, ISSUE_STACK and two
anisotropic coats over anisotropic bases, whose normal incidence needs n = 64) and
``--stacks`` stacks of the test's own strategy (a hypothesis draw of its own,
derandomized), at nine incident angles from 0° to 89.99° (four more around the slow
draw's counterexample for its stack), under the option sets VALIDATION_SETS, the
largest-channel directional albedo by

- ``c16``, ``c24``: the cheap level (tests/albedo_quadrature.py ``directional_albedos`` at
  n = 16 / 24 without the per-direction lobe components, float32 evaluations);
- ``c16l``, ``c24l``: the cheap lattices with the lobe components (float32);
- ``f64``, ``f32``: the full level (n = 64, every component; float64 / float32);
- ``r128``: n = 128, float64 (the hard stacks only with ``--r128-hard-only``);

one JSON line per (stack, set, direction).  ``summary`` prints, for every column, the
largest under-estimate of the albedo against ``f64`` (f64 − column: the error that could
let a violating case pass) and the largest over-estimate, overall and on the hard stacks
and grazing directions (θ ≥ 89°).  ``counterexamples`` prints the albedo of the slow
draw's counterexamples (SLOW_COUNTEREXAMPLES: stack, incident direction, the option sets
that exceed the bound there) at n = 64, 128, 192 and 256 (float64).  ``profile`` times
one quadrature of PROFILE_STACK (three interfaces, anisotropic, rotated) at 64 incident
directions under the defaults and splits it into the lattices, the mixture pdf,
brdfgen.lobes and the device evaluations.  ``convergence`` prints the validation draw's
hardest case (ANISO_STACKS[0] at 0° and 89.9° under a statistical set) at n = 24 … 256,
with and without the per-direction lobe components.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
import warnings

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

#: two anisotropic coats over anisotropic bases: the hardest draws at normal incidence
#: (narrow lobes crossing at an angle: the coat's, the base's seen through it)
ANISO_STACKS = [
    [{"type": "dielectric", "ior": 1.5, "alpha": [0.002, 0.3], "rotation_deg": 25},
     {"type": "conductor", "ior": [0.2, 0.4, 1.2], "k": [3.5, 2.6, 1.9],
      "alpha": [0.4, 0.003], "rotation_deg": -50}],
    [{"type": "dielectric", "ior": 2.2, "alpha": [0.01, 0.5], "rotation_deg": -70},
     {"type": "medium", "thickness": 0.05, "sigma_a": [0.0] * 3},
     {"type": "dielectric", "ior": 1.3, "alpha": [0.6, 0.004], "rotation_deg": 10},
     {"type": "conductor", "ior": [1.0] * 3, "k": [1000.0] * 3, "alpha": [0.001, 0.2],
      "rotation_deg": 80}],
]
#: the counterexamples of the slow draw of 2026-12-17 (BRDFGEN_ENERGY_SLOW_STACKS=64; the
#: stack, the incident direction, the option sets whose albedo there exceeds 1 + 1e-3 --
#: each set's first; rotations below 1e-23° of the drawn stacks written as 0): every one
#: has an interface of α ≈ 0.7 … 1 along one axis and ≈ 2e-3 along the other
SLOW_COUNTEREXAMPLES = [
    ([{"type": "dielectric", "ior": 1.725760969458832,
       "alpha": [0.005901381576998355, 0.08135399842301853]},
      {"type": "medium", "thickness": 1.0, "sigma_a": [0.3, 0.3, 0.3]},
      {"type": "dielectric", "ior": 1.50652472263174, "alpha": [1.0, 0.01201365130007961],
       "rotation_deg": 0.5},
      {"type": "conductor", "ior": [0.6295565926319272, 0.99999, 1.921834432659922],
       "k": [193.84711777841997, 0.5932332379177068, 151.04890729450062],
       "alpha": [1.0, 0.0016453644532733278]}],
     [-0.999815532891415, 0.018792558477002425, 0.00396735868611772],
     ["statistical-fresnel-normal-view-top", "statistical-fresnel-normal-view-stat",
      "statistical-fresnel-normal-half-top", "statistical-fresnel-normal-half-stat",
      "statistical-fresnel-angular-view-top", "statistical-fresnel-angular-half-top",
      "statistical-fresnel-angular-half-stat"]),
    ([{"type": "dielectric", "ior": 2.30293778929196,
       "alpha": [0.0017464373585091557, 0.0017464373585091557]},
      {"type": "dielectric", "ior": 1.0, "alpha": [0.0017464373585091557, 0.6849806733314262]}],
     [-0.0309606761487119, 0.99943067372976, 0.01340764485257249],
     ["statistical-fresnel-angular-view-stat", "statistical-fgd-normal-view-top",
      "statistical-fgd-normal-view-stat", "statistical-fgd-normal-half-top",
      "statistical-fgd-normal-half-stat", "statistical-fgd-angular-half-top",
      "statistical-fgd-angular-view-top", "statistical-fgd-angular-view-stat",
      "statistical-fgd-angular-half-stat", "statistical-fgd_tir-normal-view-top",
      "statistical-fgd_tir-normal-half-top", "statistical-fgd_tir-angular-view-top",
      "statistical-fgd_tir-angular-half-top"]),
    ([{"type": "dielectric", "ior": 1.7981655966771524,
       "alpha": [0.0015950620607111676, 0.9733766636932254]},
      {"type": "conductor", "ior": [0.07142802947595028, 2.7481588889486166, 0.6456945915360136],
       "k": [1.0, 39.74411690769149, 5.791508564680911], "alpha": [0.0052386565130233004, 1.0]}],
     [0.20499167584870995, -0.966611815714239, 0.15375308307269653],
     ["refracted-fresnel-measured-recycled"]),
]
#: profile's stack: three anisotropic, rotated interfaces and an absorbing medium
PROFILE_STACK = [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.05, 0.3], "rotation_deg": 20},
    {"type": "medium", "thickness": 0.1, "sigma_a": [0.3] * 3},
    {"type": "dielectric", "ior": 1.8, "alpha": [0.2, 0.02], "rotation_deg": -40},
    {"type": "conductor", "ior": [1.0, 0.5, 0.3], "k": [3.0, 2.0, 5.0], "alpha": [0.1, 0.4],
     "rotation_deg": 70}]
THETAS = (0.0, 0.0, 30.0, 60.0, 80.0, 89.0, 89.5, 89.9, 89.99)


def validation_sets():
    """The defaults, PAPER_DEFAULTS, the statistical set that created the most energy, a
    statistical set without the exact top lobe and a second refracted set."""
    from test_energy import WORST_STATISTICAL
    from brdfgen.options import PAPER_DEFAULTS, ModelOptions
    return [ModelOptions(), PAPER_DEFAULTS, WORST_STATISTICAL,
            ModelOptions(lobes="statistical", energy="fgd", s_mode="angular", cosine="half",
                         exact_top=False),
            ModelOptions(energy="fresnel")]


def drawn_stacks(count):
    """``count`` stacks of test_energy.stacks() (derandomized; its own sequence)."""
    from hypothesis import HealthCheck, given, settings
    from test_energy import stacks
    out = []

    @settings(max_examples=count, database=None, derandomize=True, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(layers=stacks())
    def validation_draw(layers):
        out.append(layers)

    validation_draw()
    return out[:count]


def validate(out_path, count, r128_hard_only=False):
    from albedo_quadrature import directional_albedos, lobe_sets as lobes_of
    from test_energy import ISSUE_STACK, SLOW_DRAW_STACK, _incident, _oid
    from brdfgen.material import Material
    hard = [("slow_draw", SLOW_DRAW_STACK), ("issue", ISSUE_STACK)] + \
        [(f"aniso{i}", s) for i, s in enumerate(ANISO_STACKS)]
    cases = hard + [(f"drawn{i}", s) for i, s in enumerate(drawn_stacks(count))]
    rng = np.random.default_rng(2026)
    with open(out_path, "a") as out:
        for name, layers in cases:
            theta = np.array(THETAS)
            phi = rng.uniform(0, 2 * np.pi, theta.size)
            if name == "slow_draw":
                theta = np.concatenate([theta, [89.0, 89.59, 89.99, 89.59]])
                phi = np.concatenate([phi, np.radians([90.0, 93.2, 96.0, 91.0])])
            wi = _incident(theta, phi)
            m = Material.from_dict({"layers": layers}, name="energy")
            for options in validation_sets():
                t0 = time.perf_counter()
                lobes = lobes_of(m, wi, options)
                col = {}
                for key, n, prec, follow in (("c16", 16, "float32", False),
                                            ("c24", 24, "float32", False),
                                            ("c16l", 16, "float32", True),
                                            ("c24l", 24, "float32", True),
                                            ("f32", 64, "float32", True),
                                            ("f64", 64, "float64", True)):
                    col[key] = directional_albedos(m, wi, options, n, prec, lobes,
                                                   follow_lobes=follow).max(-1)
                if name in dict(hard) or not r128_hard_only:
                    col["r128"] = directional_albedos(m, wi, options, 128, "float64",
                                                      lobes).max(-1)
                for j in range(wi.shape[0]):
                    out.write(json.dumps({"stack": name, "set": _oid(options),
                                          "theta": float(theta[j]), "phi": float(phi[j]),
                                          **{k: float(v[j]) for k, v in col.items()}}) + "\n")
                out.flush()
                print(f"{name} {_oid(options)} {time.perf_counter() - t0:.1f}s "
                      f"f64 max {col['f64'].max():.4f}", flush=True)


def summary(path):
    rows = [json.loads(line) for line in open(path)]
    print(f"{len(rows)} rows, {len({(r['stack']) for r in rows})} stacks, "
          f"largest f64 albedo {max(r['f64'] for r in rows):.5f}")
    groups = {"all": rows, "hard": [r for r in rows if not r["stack"].startswith("drawn")],
              "theta>=89": [r for r in rows if r["theta"] >= 89.0],
              "theta<1": [r for r in rows if r["theta"] < 1.0]}
    for key in ("c16", "c24", "c16l", "c24l", "f32", "r128"):
        for g, rs in groups.items():
            rs = [r for r in rs if key in r]
            if not rs:
                continue
            d = np.array([r["f64"] - r[key] for r in rs])
            i = int(np.argmax(d))
            print(f"{key:5s} {g:10s} n={len(rs):4d}  under-estimate max {d.max():+.2e} "
                  f"({rs[i]['stack']} {rs[i]['set']} θ {rs[i]['theta']:.2f})  "
                  f"over-estimate max {-d.min():.2e}  median |d| {np.median(np.abs(d)):.1e}")


def counterexamples():
    from albedo_quadrature import directional_albedos
    from test_energy import OPTION_SETS, _oid
    from brdfgen.material import Material
    sets = {_oid(o): o for o in OPTION_SETS}
    for layers, wi, names in SLOW_COUNTEREXAMPLES:
        m = Material.from_dict({"layers": layers}, name="energy")
        wi = np.array([wi])
        theta, phi = np.degrees(np.arccos(wi[0, 2])), np.degrees(np.arctan2(wi[0, 1], wi[0, 0]))
        print(f"{len(m.interfaces)} interfaces, θ {theta:.3f}°, φ {phi:.2f}°")
        for name in names:
            a = [directional_albedos(m, wi, sets[name], n, "float64")[0] for n in (64, 128, 192, 256)]
            print(f"  {name:40s} " + "  ".join(f"n={n}: {x.max():.4f} (channel {int(np.argmax(x))})"
                                            for n, x in zip((64, 128, 192, 256), a)))


def profile(n, precision):
    import albedo_quadrature as aq
    from test_energy import _incident
    import brdfgen
    from brdfgen.material import Material
    spent = {"lattices": 0.0, "mixture pdf": 0.0, "brdfgen.lobes": 0.0, "evaluate": 0.0}

    def timed(key, f):
        def g(*args, **kwargs):
            t = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                spent[key] += time.perf_counter() - t
        return g

    rng = np.random.default_rng(1)
    theta = np.concatenate([rng.uniform(0, 89, 48), 89.99 - rng.uniform(0, 0.99, 16)])
    wi = _incident(theta, rng.uniform(0, 2 * np.pi, 64))
    m = Material.from_dict({"layers": PROFILE_STACK})
    aq.directional_albedos(m, wi[:2], None, 8, precision)      # tables, kernels: once
    originals = (aq._GGX.__init__, aq._GGX.pdf, aq._Cosine.pdf, brdfgen.lobes, brdfgen.evaluate)
    aq._GGX.__init__ = timed("lattices", aq._GGX.__init__)
    aq._GGX.pdf = timed("mixture pdf", aq._GGX.pdf)
    aq._Cosine.pdf = timed("mixture pdf", aq._Cosine.pdf)
    aq.brdfgen.lobes = timed("brdfgen.lobes", brdfgen.lobes)
    aq.brdfgen.evaluate = timed("evaluate", brdfgen.evaluate)
    try:
        t = time.perf_counter()
        aq.directional_albedos(m, wi, None, n, precision)
        total = time.perf_counter() - t
    finally:
        (aq._GGX.__init__, aq._GGX.pdf, aq._Cosine.pdf, aq.brdfgen.lobes,
         aq.brdfgen.evaluate) = originals
    print(f"64 directions, n = {n}, {precision}: {total:.1f} s; " + ", ".join(
        f"{k} {v:.1f} s ({100 * v / total:.0f} %)" for k, v in spent.items()))


def convergence():
    from albedo_quadrature import directional_albedos
    from test_energy import _incident
    from brdfgen.material import Material
    from brdfgen.options import ModelOptions
    options = ModelOptions(lobes="statistical", energy="fgd", s_mode="angular", cosine="half",
                           exact_top=False)
    m = Material.from_dict({"layers": ANISO_STACKS[0]}, name="energy")
    wi = _incident([0.0, 89.9], [1.746092267707333, 2.2944986441391118])
    for follow in (False, True):
        print(f"statistical-fgd-angular-half-stat, lobe components: {follow}")
        for n in (24, 64, 128, 192, 256):
            a = directional_albedos(m, wi, options, n, "float64", follow_lobes=follow)
            print(f"  n = {n:3d}: θ 0° {a[0].max():.5f}, θ 89.9° {a[1].max():.5f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    v = sub.add_parser("validate")
    v.add_argument("--out", required=True)
    v.add_argument("--stacks", type=int, default=16)
    v.add_argument("--r128-hard-only", action="store_true")
    s = sub.add_parser("summary")
    s.add_argument("path")
    sub.add_parser("counterexamples")
    pr = sub.add_parser("profile")
    pr.add_argument("--n", type=int, default=64)
    pr.add_argument("--precision", default="float64")
    sub.add_parser("convergence")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    if args.what == "validate":
        validate(args.out, args.stacks, args.r128_hard_only)
    elif args.what == "summary":
        summary(args.path)
    elif args.what == "convergence":
        convergence()
    elif args.what == "profile":
        profile(args.n, args.precision)
    else:
        counterexamples()


if __name__ == "__main__":
    main()
