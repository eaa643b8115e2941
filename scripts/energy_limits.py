#!/usr/bin/env python3
"""The numbers of docs/accuracy.md "Energy and limits" (issue 13's hard requirements).

Usage (from the repository root)::

    .venv/bin/python scripts/energy_limits.py counterexample   # the slow draw's stack
    .venv/bin/python scripts/energy_limits.py cap-at           # its cap, A_top and A_deep
    .venv/bin/python scripts/energy_limits.py issue            # every set on the issue's stack
    .venv/bin/python scripts/energy_limits.py near-matched     # coats of IOR 1.001 and 1.01
    .venv/bin/python scripts/energy_limits.py cap-time         # refracted_cap_table per material
    .venv/bin/python scripts/energy_limits.py stat-cap-time    # the statistical cap's table

The albedos are tests/albedo_quadrature.py's at tests/test_energy.py's ALBEDO_N (the same
quadrature the tests judge by); the stacks are the test file's.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
import warnings

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]


def counterexample() -> None:
    """The slow draw's counterexample under the defaults: the albedo at its direction and
    the largest over θ 89° … 89.99°, φ 90° … 96° (the coat's smooth axis)."""
    from test_energy import SLOW_DRAW_STACK, _incident, max_albedos
    from brdfgen.options import ModelOptions
    wi = np.concatenate([[[-0.0557, 0.9984, 0.00716]],
                         _incident(np.repeat([89.0, 89.59, 89.9, 89.99], 4),
                                   np.radians(np.tile([90.0, 91.0, 93.2, 96.0], 4)))])
    wi /= np.linalg.norm(wi, axis=-1, keepdims=True)
    a = max_albedos(SLOW_DRAW_STACK, wi, ModelOptions())
    print(f"albedo at wi {a[0]:.4f}; max over the grid {a.max():.4f} at {wi[np.argmax(a)]}")


COUNTEREXAMPLE_WI = np.array([-0.0557, 0.9984, 0.00716]) / np.linalg.norm(
    [-0.0557, 0.9984, 0.00716])


def cap_at() -> None:
    """At the slow draw's counterexample direction: the cap the tables give, A_top and
    A_deep by refracted_lobe_energies (uncapped weight table) at 16² … 256² visible normals
    and the true ratio (1 − A_top) / A_deep, and A_top across the coat's smooth axis at
    that cosine (128²)."""
    from brdfgen.lut.model import model_luts
    from brdfgen.material import Material
    from brdfgen.options import ModelOptions
    from brdfgen.reference import refracted as R
    from brdfgen.refracted import refracted_tables
    layers = [{"type": "dielectric", "ior": 1.25, "alpha": [0.972, 0.00138]},
              {"type": "dielectric", "ior": 1.195, "alpha": [0.0117, 0.029],
               "rotation_deg": -173.9},
              {"type": "conductor", "ior": [1.80, 0.05, 0.05], "k": [1.0] * 3,
               "alpha": [0.0126, 0.1]}]
    m, o = Material.from_dict({"layers": layers}), ModelOptions()
    wi = COUNTEREXAMPLE_WI
    _, ms_full = refracted_tables(m, o)
    print("cap at wi (tables):", R.refracted_cap(ms_full, wi[None])[0].round(4))
    luts = model_luts(o)
    fgd, fgt, spread = (np.asarray(luts.get(n, np.zeros(1)), np.float64)
                        for n in ("fgd", "fgt", "spread"))
    p, nl, bits = m.pack(), len(m.layers), o.bits()
    cache = R.refracted_cache(p, bits, fgd, fgt, spread)
    ms = R.refracted_ms_table(p, nl, cache, bits, fgd, fgt).ravel()
    for lattice in (16, 32, 64, 128, 256):
        e, _, _ = R.refracted_lobe_energies(p, nl, cache, ms, bits, wi, lattice)
        top, deep = e[0, 1], e[1:, 1].sum()
        print(f"{lattice:3d}²: A_top {top:.4f} A_deep {deep:.4f} ratio {(1 - top) / deep:.4f}")
    mu = wi[2]
    for phi in (90.0, 93.2, 100.0):
        s, c = np.sqrt(1 - mu * mu), np.radians(phi)
        e, _, _ = R.refracted_lobe_energies(p[:1], 1, cache, ms, bits,
                                            np.array([s * np.cos(c), s * np.sin(c), mu]), 128)
        print(f"A_top at cos θ {mu:.4f}, φ {phi:5.1f}°: {e[0, 1]:.4f}")


def issue() -> None:
    """Every option set on the issue's stack (coat 1.5 α 0.01 over n 1, k 1000, α 0.3) at
    89°, 89.9° and 89.99° (φ 0.3)."""
    from test_energy import ISSUE_STACK, OPTION_SETS, _incident, _oid, max_albedos
    from brdfgen.options import PAPER_DEFAULTS
    angles = [89.0, 89.9, 89.99]
    wi = _incident(angles, 0.3)
    stat = []
    for o in OPTION_SETS:
        a = max_albedos(ISSUE_STACK, wi, o)
        stat += [a] if o.lobes == "statistical" else []
        print(f"{_oid(o):45s} " + "  ".join(f"{t}°: {x:.4f}" for t, x in zip(angles, a))
              + ("  PAPER_DEFAULTS" if o == PAPER_DEFAULTS else ""))
    s = np.array(stat)
    print("statistical sets: " + ", ".join(f"{t}° {s[:, i].min():.3f} … {s[:, i].max():.3f}"
                                           for i, t in enumerate(angles)))


def near_matched() -> None:
    """test04's coat at IOR 1.001 and 1.01 against the stack below it: the median and 99th
    percentile of |f − f_below| / f_below over 3000 random pairs, per option set."""
    import brdfgen
    from conftest import random_directions
    from test_energy import BASE, OPTION_SETS, _oid
    from brdfgen.material import Material
    below = [{"type": "dielectric", "ior": 1.6, "alpha": [0.05, 0.2], "rotation_deg": 70},
             BASE]
    rng = np.random.default_rng(1)
    wi, wo = random_directions(rng, 3000), random_directions(rng, 3000)
    print(f"{'option set':45s} " + " ".join(f"{c:>15s}" for c in
                                            ("1.001/base", "1.001/dielec.", "1.01/base",
                                             "1.01/dielec.")) + "   (median, 99 %)")
    for o in OPTION_SETS:
        row = []
        for ior in (1.001, 1.01):
            coat = {"type": "dielectric", "ior": ior, "alpha": [0.2, 0.05],
                    "rotation_deg": -10}
            for stack in ([BASE], below):
                a = brdfgen.evaluate(Material.from_dict({"layers": [coat] + stack}), wi, wo,
                                     backend="numpy", options=o)
                b = brdfgen.evaluate(Material.from_dict({"layers": stack}), wi, wo,
                                     backend="numpy", options=o)
                r = np.abs(a - b) / np.maximum(np.abs(b), 1e-300)
                row.append(f"{np.median(r):6.3f} {np.percentile(r, 99):7.3g}")
        print(f"{_oid(o):45s} " + " ".join(row))


def cap_time() -> None:
    """Seconds (best of 3) of refracted_cap_table for the slow draw's stack, an anisotropic
    rotated stack with a medium and an isotropic coat over gold, under the defaults."""
    from test_energy import SLOW_DRAW_STACK
    from brdfgen.lut.model import model_luts
    from brdfgen.material import Material
    from brdfgen.options import ModelOptions
    from brdfgen.reference import refracted as R
    stacks = {"slow-draw": SLOW_DRAW_STACK,
              "rotated+medium": [
                  {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.3], "rotation_deg": 15},
                  {"type": "medium", "thickness": 0.3, "sigma_a": [0.5, 0.2, 0.1],
                   "sigma_s": 0.4, "g": 0.8},
                  {"type": "dielectric", "ior": 1.8, "alpha": [0.2, 0.05], "rotation_deg": -30},
                  {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 50}],
              "isotropic": [{"type": "dielectric", "ior": 1.5, "alpha": 0.1},
                            {"type": "conductor", "ior": "Au", "alpha": 0.3}]}
    o = ModelOptions()
    luts = model_luts(o)
    fgd, fgt, spread = (np.asarray(luts.get(n, np.zeros(1)), np.float64)
                        for n in ("fgd", "fgt", "spread"))
    for name, layers in stacks.items():
        m = Material.from_dict({"layers": layers})
        p, nl, bits = m.pack(), len(m.layers), o.bits()
        cache = R.refracted_cache(p, bits, fgd, fgt, spread)
        ms = R.refracted_ms_table(p, nl, cache, bits, fgd, fgt)
        best = []
        for _ in range(3):
            t = time.perf_counter()
            R.refracted_cap_table(p, nl, cache, ms, bits)
            best.append(time.perf_counter() - t)
        print(f"{name:16s} {min(best):.3f} s")


def stat_cap_time() -> None:
    """Seconds (best of 2) of the statistical lobes' cap table (brdfgen.statistical_cap
    statistical_cap_table, A_top's table included) under PAPER_DEFAULTS for the issue's
    (isotropic) stack, car_paint, double_coated_brushed_gold and the slow draw's stack."""
    from test_energy import ISSUE_STACK, SLOW_DRAW_STACK
    import brdfgen.statistical_cap as S
    from brdfgen.lut.model import model_luts
    from brdfgen.material import Material
    from brdfgen.options import PAPER_DEFAULTS
    luts = model_luts(PAPER_DEFAULTS)
    fgd, tir = (np.asarray(luts.get(n, np.zeros(1)), np.float64) for n in ("fgd", "tir"))
    scene = str(ROOT / "examples" / "scene.toml")
    for name, m in (("issue", Material.from_dict({"layers": ISSUE_STACK})),
                    ("car_paint", Material.from_toml(scene, "car_paint")),
                    ("double_coated_brushed_gold",
                     Material.from_toml(scene, "double_coated_brushed_gold")),
                    ("slow-draw", Material.from_dict({"layers": SLOW_DRAW_STACK}))):
        best = []
        for _ in range(2):
            S._top_table.cache_clear()
            t = time.perf_counter()
            S.statistical_cap_table(m.pack(), len(m.layers), fgd, tir, PAPER_DEFAULTS.bits())
            best.append(time.perf_counter() - t)
        print(f"{name:28s} {min(best):.2f} s")


COMMANDS = {"counterexample": counterexample, "cap-at": cap_at, "issue": issue, "near-matched": near_matched,
            "cap-time": cap_time, "stat-cap-time": stat_cap_time}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("what", choices=sorted(COMMANDS))
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    COMMANDS[args.what]()


if __name__ == "__main__":
    main()
