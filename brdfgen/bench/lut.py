"""``brdfgen bench lut``: accuracy and cost of every default LUT (issue 3, docs/luts.md §4).

For each LUT of the catalogue at its default settings it measures

(a) the quadrature error at grid nodes against an independent float64 reference --
    scipy's adaptive cubature over directions (:mod:`brdfgen.lut.adaptive`),
    which shares nothing with the kernels' rule -- on a seeded sub-sample of the nodes
    with α > 0 (α = 0 nodes are closed forms), always including the smallest μ and α;
(c) the same error for a range of sample counts (the convergence curve);
(b) the interpolation error of Dataset.sample at random points (uniform in the warped
    coordinates, inside the sampled range) against direct evaluation of the integral
    there, for several resolutions (the default scaled by 1/2, 1 and 2 (1.5 for 3D)), and
    at the default on subsets: away from the (μ, α) → 0 corner, and for FGD/TIR the parts
    the layered model queries;
and the bake time at the default settings.  ``-n`` sets the number of random points of
(b) (clamped to [1000, 4000]), ``--repeat`` the bake timing repeats, ``-o DIR`` writes the
numbers as ``DIR/lut_bench.json`` too.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

WORKLOAD = "lut"

#: sub-sampled reference nodes per LUT (E_avg references integrate 24 adaptive E values)
REF_NODES = {"fgd": 32, "tir": 24, "dfg": 24, "dfg_multiscatter": 16, "kulla_conty": 24,
             "kulla_conty_avg": 5, "kulla_conty_dielectric": 24,
             "kulla_conty_dielectric_avg": 4}
#: resolution scale factors of (b): x2 for 1D/2D, x1.5 for 3D, none above the default for 4D
SCALES = {1: (0.5, 1.0, 2.0), 2: (0.5, 1.0, 2.0), 3: (0.5, 1.0, 1.5), 4: (0.5, 1.0)}
#: extra rows of (b) at the default resolution: the parts of the domain the layered model
#: queries (dielectrics sit exactly on the kappa = 0 nodes, conductors have kappa >= 1)
SUBSETS = {"fgd": {"dielectric, kappa = 0, eta >= 1": {"kappa": (0.0, 0.0), "eta": (1.0, 4.0)},
                   "dielectric, kappa = 0, eta < 1 (TIR)": {"kappa": (0.0, 0.0),
                                                            "eta": (0.0, 1.0)},
                   "conductor, kappa in [1, 10]": {"kappa": (1.0, 10.0)}},
           "tir": {"alpha >= 0.05": {"alpha": (0.05, 1.0)}}}
CONVERGENCE = (4, 6, 8, 12, 16)
#: the subset every LUT with both axes gets: away from the (mu -> 0, alpha -> 0) corner,
#: where the integrals are discontinuous (alpha = 0 gives F(0) = 1, any alpha > 0 the
#: average over the grazing visible normals) and no table can interpolate
TYPICAL = "cos_theta >= 0.05, alpha >= 0.01"


def _reference(spec, node: dict) -> np.ndarray:
    """Independent reference of the channels of ``spec`` at one node (float64)."""
    from ..lut import adaptive as ra
    from ..reference.lut_quadrature import (
        LUT_KIND_ALBEDO, LUT_KIND_DFG, LUT_KIND_DIELECTRIC, LUT_KIND_FGD, LUT_KIND_TIR,
    )
    # μ = 0 nodes hold the μ → 0+ limit; the twins return 0 for wi on the horizon
    mu, alpha = max(node.get("cos_theta", 1.0), 1e-9), node["alpha"]
    eta, kappa = node.get("eta", 1.5), node.get("kappa", 0.0)
    kind = spec.kind
    if kind == "albedo":
        return np.array([ra.reference_cell(LUT_KIND_ALBEDO, mu, alpha)[0]])
    if kind in ("dfg", "dfg_multiscatter"):
        s, b = ra.reference_cell(LUT_KIND_DFG, mu, alpha)
        return np.array([s, b]) if kind == "dfg" else np.array([b, s + b])
    if kind == "fgd":
        return np.array([ra.reference_cell(LUT_KIND_FGD, mu, alpha, eta, kappa)[0]])
    if kind == "dielectric":
        return np.array([sum(ra.reference_cell(LUT_KIND_DIELECTRIC, mu, alpha, eta))])
    if kind == "tir":
        return np.array([ra.reference_cell(LUT_KIND_TIR, mu, alpha, eta)[0]])
    if kind == "albedo_avg":
        return np.array([ra.reference_average(LUT_KIND_ALBEDO, alpha, n_mu=24)])
    if kind == "dielectric_avg":
        return np.array([ra.reference_average(LUT_KIND_DIELECTRIC, alpha, eta, n_mu=24)])
    raise ValueError(kind)


def _pick_nodes(ds, count, rng):
    """Flat indices of `count` grid nodes with α > 0: the one with the smallest α and μ
    (the hardest corner), then a seeded random choice."""
    axes = ds.axes
    grids = np.meshgrid(*[a.values for a in axes], indexing="ij")
    names = [a.name for a in axes]
    alpha = grids[names.index("alpha")].ravel()
    ok = np.flatnonzero(alpha > 0.0)
    key = alpha[ok].copy()
    if "cos_theta" in names:
        mu = grids[names.index("cos_theta")].ravel()[ok]
        key = key + np.where(mu > 0.0, mu, 2.0)
    first = ok[np.argmin(key)]
    rest = rng.choice(ok, size=min(count - 1, ok.size), replace=False)
    idx = np.unique(np.concatenate([[first], rest]))
    return idx, {n: g.ravel()[idx] for n, g in zip(names, grids)}


def _quadrature(name, spec, device, rng, log):
    from ..lut import bake_spec, evaluate_spec
    import dataclasses
    spec64 = spec.resolve(dtype="float64")
    t0 = time.perf_counter()
    ds = bake_spec(spec64, device)
    bake_s = time.perf_counter() - t0
    idx, nodes = _pick_nodes(ds, REF_NODES.get(name, 16), rng)
    flat = ds.data.reshape(-1, ds.data.shape[-1])
    ref = []
    t0 = time.perf_counter()
    for j in range(idx.size):
        ref.append(_reference(spec, {k: float(v[j]) for k, v in nodes.items()}))
    ref = np.array(ref)
    ref_s = time.perf_counter() - t0
    err = float(np.max(np.abs(flat[idx] - ref)))
    conv = {}
    for n in CONVERGENCE:
        if n == spec.samples:
            conv[n] = err
            continue
        got = evaluate_spec(dataclasses.replace(spec64, samples=n), device, **nodes)
        conv[n] = float(np.max(np.abs(got - ref)))
    log(f"  {name}: {idx.size} reference nodes in {ref_s:.1f} s")
    return {"nodes": int(idx.size), "max_err": err, "bake_s": bake_s, "convergence": conv}


def _random_coords(ds, points, rng, limits=None):
    """Points uniform in the warped coordinates inside the sampled range of every axis
    (limits: axis name -> physical (lo, hi) to restrict to)."""
    from ..io.dataset import warp_forward, warp_inverse
    coords = {}
    for a in ds.axes:
        lo, hi = sorted((float(a.values[0]), float(a.values[-1])))
        if limits and a.name in limits:
            lo, hi = max(lo, limits[a.name][0]), min(hi, limits[a.name][1])
        u0, u1 = warp_forward(a.warp, lo), warp_forward(a.warp, hi)
        coords[a.name] = warp_inverse(a.warp, rng.uniform(u0, u1, points))
    return coords


def _errors(ds, spec, coords, device):
    from ..lut import evaluate_spec
    e = np.abs(ds.sample(**coords) - evaluate_spec(spec, device, **coords)).max(axis=-1)
    i = int(np.argmax(e))
    return {"max_err": float(e.max()), "rms": float(np.sqrt(np.mean(e * e))),
            "p99": float(np.quantile(e, 0.99)),
            "worst_at": {k: float(v[i]) for k, v in coords.items()}}


def _interpolation(name, spec, device, points, rng, log):
    from ..lut import bake_spec
    rows = []
    for scale in SCALES[len(spec.axes)]:
        res = tuple(max(2, int(round(a.size * scale))) for a in spec.axes)
        s = spec.resolve(resolution=res, dtype="float64")
        t0 = time.perf_counter()
        ds = bake_spec(s, device)
        bake_s = time.perf_counter() - t0
        row = {"resolution": list(res), "cells": int(np.prod(res)), "bake_s": bake_s,
               "subset": "all"}
        row.update(_errors(ds, s, _random_coords(ds, points, rng), device))
        rows.append(row)
        log(f"  {name} {res}: interpolation max {row['max_err']:.2e}")
        if scale == 1.0:
            subsets = dict(SUBSETS.get(name, {}))
            names = {a.name for a in spec.axes}
            if {"alpha", "cos_theta"} <= names:
                subsets = {TYPICAL: {"cos_theta": (0.05, 1.0), "alpha": (0.01, 1.0)}, **subsets}
            for label, limits in subsets.items():
                sub = dict(row, subset=label)
                sub.update(_errors(ds, s, _random_coords(ds, points, rng, limits), device))
                rows.append(sub)
    return rows


def bench_luts(points=2000, device=None, repeat=1, names=None, log=None):
    """Run (a), (b), (c) for the named LUTs (default: all); returns a report dict."""
    from ..cl.runtime import get_runtime
    from ..lut import LUTS, bake_spec
    log = log or (lambda s: None)
    report = {"device": get_runtime(device).name, "points": points, "luts": {}}
    for name in names or list(LUTS):
        spec = LUTS[name].resolve()
        rng = np.random.default_rng(20240611)
        log(f"{name}:")
        q = _quadrature(name, spec, device, rng, log)
        best = q["bake_s"]
        for _ in range(max(0, repeat - 1)):
            t0 = time.perf_counter()
            bake_spec(spec, device)
            best = min(best, time.perf_counter() - t0)
        interp = _interpolation(name, spec, device, points, rng, log)
        report["luts"][name] = {"resolution": list(spec.resolution), "samples": spec.samples,
                                "bake_s": best, "quadrature": q, "interpolation": interp}
    return report


def print_report(rep) -> None:
    luts = rep["luts"]
    print(f"LUT benchmark, device: {rep['device']} (float64 kernels)")
    print("(a) quadrature error at nodes vs scipy adaptive cubature over directions "
          "(float64, rtol 1e-9; seeded sub-sample of the nodes with alpha > 0, incl. the "
          "smallest mu and alpha)")
    print(f"{'LUT':28s} {'resolution':18s} {'samples':>7s} {'nodes':>5s} {'max|err|':>9s} "
          f"{'bake [s]':>8s}")
    for name, r in luts.items():
        res = "x".join(str(n) for n in r["resolution"])
        q = r["quadrature"]
        print(f"{name:28s} {res:18s} {r['samples']:7d} {q['nodes']:5d} {q['max_err']:9.1e} "
              f"{r['bake_s']:8.2f}")
    print("(c) convergence: max|err| at the same nodes by samples (Gauss order per piece)")
    print(f"{'LUT':28s} " + " ".join(f"{n:>8d}" for n in CONVERGENCE))
    for name, r in luts.items():
        c = r["quadrature"]["convergence"]
        print(f"{name:28s} " + " ".join(f"{c[n]:8.1e}" for n in CONVERGENCE))
    print(f"(b) interpolation error (Dataset.sample) at {rep['points']} random points, uniform "
          "in the warped coordinates inside the sampled range, vs direct evaluation")
    print(f"{'LUT':28s} {'resolution':18s} {'cells':>9s} {'max|err|':>9s} {'rms':>9s} "
          f"{'p99':>9s} {'bake [s]':>8s}  worst at")
    for name, r in luts.items():
        for row in r["interpolation"]:
            res = "x".join(str(n) for n in row["resolution"])
            mark = "*" if row["resolution"] == r["resolution"] else " "
            where = ", ".join(f"{k}={v:.3g}" for k, v in row["worst_at"].items())
            label = "" if row["subset"] == "all" else f"   subset {row['subset']}"
            print(f"{name:28s} {res:18s} {row['cells']:9d} {row['max_err']:9.1e} "
                  f"{row['rms']:9.1e} {row['p99']:9.1e} {row['bake_s']:8.2f}{mark} "
                  f"{where}{label}")
    print("(* = default resolution)")


def run(args) -> int:
    import sys
    points = max(1000, min(int(args.n), 4000))
    rep = bench_luts(points, getattr(args, "device", None), max(1, min(args.repeat, 3)),
                     log=lambda s: print(s, file=sys.stderr, flush=True))
    print_report(rep)
    if args.output:
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        (out / "lut_bench.json").write_text(json.dumps(rep, indent=1, default=str))
    return 0
