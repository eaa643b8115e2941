"""kernels/statistical_cap.h (the statistical lobes' energy cap) against its twin
brdfgen/reference/statistical_cap.py; the per-material table (brdfgen/statistical_cap.py)
bounds what it claims to; the capped paths (per pair, from the lobe cache, table cells,
table rows) agree in float32 and float64."""

import math

import numpy as np
import pytest

import brdfgen
from brdfgen import Material
from brdfgen.cl.device_call import call_device
from brdfgen.layered import LOBE_CACHE_MIN_PAIRS
from brdfgen.lut import model_luts
from brdfgen.options import PAPER_DEFAULTS, ModelOptions
from brdfgen.reference import statistical_cap as S
from brdfgen.reference.energy_cap import REFR_CAP_PHI, energy_cap_lobes, energy_cap_top
from brdfgen.model import TABLE_LOBE_CACHE_NODES
from brdfgen.reference.frame import to_layer_frame
from brdfgen.reference.layered import layered_brdf, layered_brdf_cached, layered_lobe_records, \
    layered_lobes
from brdfgen.reference.refracted import refracted_cap_directions
from brdfgen.reference.table_param import half_diff_cs_to_directions
from brdfgen.statistical_cap import material_statistical_cap, statistical_albedo
from brdfgen.tables import table_spec
from brdfgen.tables.kernel import TableKernel
from conftest import random_directions

#: issue 13's stack: coat 1.5 α 0.01 over k = 1000 α 0.3 (albedo 1.36 at 89° uncapped)
ISSUE = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": 0.01},
    {"type": "conductor", "ior": [1.0] * 3, "k": [1000.0] * 3, "alpha": 0.3}]}, "issue")
BRUSHED = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.3, 0.02], "rotation_deg": 25},
    {"type": "conductor", "ior": "Au", "alpha": [0.4, 0.05], "rotation_deg": -60}]}, "brushed")
VIEW = ModelOptions(lobes="statistical", energy="fresnel", s_mode="normal", cosine="view")


def _grazing_pairs(rng, n):
    """n pairs, half of them with a direction within 5° of the horizon."""
    wi, wo = random_directions(rng, n), random_directions(rng, n)
    k = n // 2
    z = np.cos(np.radians(rng.uniform(85.0, 89.99, k)))
    wi[:k, :2] *= (np.sqrt(1 - z * z) / np.linalg.norm(wi[:k, :2], axis=1))[:, None]
    wi[:k, 2] = z
    return wi, wo


def _rows(table, n):
    return np.broadcast_to(np.asarray(table, np.float64), (n, table.size))


@pytest.mark.parametrize("material", [ISSUE, BRUSHED], ids=lambda m: m.name)
def test01_pair_cap_matches_twin(runtime, precision, material, rng):
    """statistical_cap, statistical_cap_pair and statistical_cap_rgb on the device against
    the twin: 1 where both cosines reach the threshold, reciprocal, in [0, 1], binding at
    grazing light."""
    cap = material_statistical_cap(material, PAPER_DEFAULTS)
    n = 600
    wi, wo = _grazing_pairs(rng, n)
    body = ("c = statistical_cap(cap, wi, wo);"
            " real r0, g0, b0; statistical_cap_pair(cap, wi.x, wi.y, wi.z, wo.x, wo.y, wo.z,"
            " &r0, &g0, &b0); p = (real3)(r0, g0, b0);"
            " statistical_cap_rgb(cap, wi.x, wi.y, wi.z, &r0, &g0, &b0);"
            " one = (real3)(r0, g0, b0);")
    out = call_device(runtime, ["statistical_cap.h"], body, {"wi": wi, "wo": wo},
                      {"c": "real3", "p": "real3", "one": "real3"}, precision,
                      rows={"cap": _rows(cap, n)})
    want = S.statistical_cap(cap, wi, wo)
    tol = 2e-5 if precision == "float32" else 1e-12
    np.testing.assert_allclose(out["c"], want, rtol=tol, atol=tol)
    np.testing.assert_allclose(out["p"], want, rtol=tol, atol=tol)
    np.testing.assert_allclose(out["one"], np.stack(S.statistical_cap_rgb(cap, *wi.T), -1),
                               rtol=tol, atol=tol)
    np.testing.assert_array_equal(np.stack(S.statistical_cap_pair(cap, *wi.T, *wo.T), -1), want)
    np.testing.assert_array_equal(S.statistical_cap(cap, wo, wi), want)
    assert np.all(want >= 0) and np.all(want <= 1)
    thr = cap[S.STAT_CAP_THRESHOLD]
    assert 0 < thr < 1
    both = (wi[:, 2] >= thr) & (wo[:, 2] >= thr)
    assert both.any() and np.all(want[both] == 1.0)
    assert want[~both].min() < 0.7


def test02_row_cap_matches_twin(runtime, precision, rng):
    """row_statistical_cap on rows (θh, φh, θd) of 40 φd samples, rows above the threshold
    (left alone) and below it, against the twin and the per-pair cap at the row's pairs
    (cells below the surface left alone: they hold 0)."""
    cap = material_statistical_cap(BRUSHED, PAPER_DEFAULTS)
    n, m = 60, 40
    th, td = rng.uniform(0, math.pi / 2, n), rng.uniform(0, math.pi / 2, n)
    th[:10], td[:10] = 0.1, 0.2                       # rows above the threshold
    ph = rng.uniform(0, 2 * math.pi, n)
    pd = (np.arange(m) + 0.5) / m * 2 * math.pi
    ang = dict(ct=np.cos(th), st=np.sin(th), cp=np.cos(ph), sp=np.sin(ph), cd=np.cos(td),
               sd=np.sin(td))
    body = (f"for (int j = 0; j < {m}; ++j) {{ fr[j] = R(1.0); fg[j] = R(2.0); fb[j] = R(3.0); }}"
            f" row_statistical_cap(cap, ct, st, cp, sp, cd, sd, cpd, spd, {m}, fr, fg, fb);")
    out = call_device(runtime, ["statistical_cap.h"], body, ang,
                      {"fr": f"real[{m}]", "fg": f"real[{m}]", "fb": f"real[{m}]"}, precision,
                      rows={"cap": _rows(cap, n), "cpd": _rows(np.cos(pd), n),
                            "spd": _rows(np.sin(pd), n)})
    tol = 2e-5 if precision == "float32" else 1e-12
    capped = 0
    for i in range(n):
        f = np.array([[1.0] * m, [2.0] * m, [3.0] * m])
        a = [ang[k][i] for k in ("ct", "st", "cp", "sp", "cd", "sd")]
        want = S.row_statistical_cap(cap, *a, np.cos(pd), np.sin(pd), f)
        got = np.stack([out["fr"][i], out["fg"][i], out["fb"][i]])
        np.testing.assert_allclose(got, want, rtol=tol, atol=tol)
        wi, wo = half_diff_cs_to_directions(*a, np.cos(pd), np.sin(pd))
        above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        np.testing.assert_allclose(want[:, above], (f * S.statistical_cap(cap, wi, wo).T)[:, above],
                                   rtol=1e-13)
        np.testing.assert_array_equal(want[:, ~above], f[:, ~above])
        capped += want.min() < f.min() * 0.99
    assert capped >= 5


@pytest.mark.parametrize("options", [PAPER_DEFAULTS, VIEW], ids=["paper", "view"])
@pytest.mark.parametrize("material", [ISSUE, BRUSHED], ids=lambda m: m.name)
def test03_table_bounds_the_albedos(material, options, rng):
    """The table's A_stat bound lies above a finer quadrature (48² per component) of the
    statistical lobes' albedo at random directions between its nodes; the threshold is
    where the bounds leave room in every direction above it."""
    cap = material_statistical_cap(material, options)
    luts = model_luts(options, material)
    dummy = np.zeros(1)
    w = random_directions(rng, 24, 0)
    w[:8, 2] = rng.uniform(0.0, 0.1, 8) ** 2
    w[:8, :2] *= (np.sqrt(1 - w[:8, 2] ** 2) / np.linalg.norm(w[:8, :2], axis=1))[:, None]
    fine = statistical_albedo(material.pack(), len(material.layers), luts.get("fgd", dummy),
                              luts.get("tir", dummy), options.bits(), w, 48)
    table = cap[:S.STAT_CAP_THRESHOLD]
    turned = to_layer_frame(w, cap[S.STAT_CAP_FRAME], cap[S.STAT_CAP_FRAME + 1])
    assert np.all(energy_cap_lobes(table, turned) >= fine)
    thr = cap[S.STAT_CAP_THRESHOLD]
    above = refracted_cap_directions(np.linspace(thr, 1.0, 9),
                                     np.linspace(0, np.pi, REFR_CAP_PHI + 1))
    assert np.all(energy_cap_top(table, above) + energy_cap_lobes(table, above) <= 1.0)


@pytest.mark.parametrize("options", [PAPER_DEFAULTS, VIEW], ids=["paper", "view"])
def test04_cached_and_per_pair_kernels_match_their_twins(options, rng):
    """brdfgen.evaluate from the lobe cache (≥ LOBE_CACHE_MIN_PAIRS pairs,
    eval_layered_cached_pairs: statistical_cap_pair) against the cached twin on the same
    nodes, and per pair (eval_layered_pairs: statistical_cap) against the per-pair twin,
    where the cap binds; float32 against float64 from the cache.  (Cached against per pair
    differ by the cache's interpolation, which in view mode is coarse within 2.4e-4 of
    μ0 = 0: tests/test_lobe_cache.py.)"""
    n = LOBE_CACHE_MIN_PAIRS
    wi, wo = _grazing_pairs(rng, n)
    cap = material_statistical_cap(BRUSHED, options)
    luts = model_luts(options, BRUSHED)
    dummy = np.zeros(1)
    fgd, tir = luts.get("fgd", dummy), luts.get("tir", dummy)
    p = BRUSHED.pack()
    rec = layered_lobe_records(p, np.arange(TABLE_LOBE_CACHE_NODES)
                               / (TABLE_LOBE_CACHE_NODES - 1), options.bits(), fgd, tir)
    cached = brdfgen.evaluate(BRUSHED, wi, wo, options=options)
    np.testing.assert_allclose(cached, layered_brdf_cached(wi, wo, p, options.bits(), rec, cap),
                               rtol=1e-8, atol=1e-12)
    m = 3000
    per_pair = brdfgen.evaluate(BRUSHED, wi[:m], wo[:m], options=options)
    twin = layered_brdf(wi[:m], wo[:m], p, len(BRUSHED.layers), fgd, tir, options.bits(), cap)
    np.testing.assert_allclose(per_pair, twin, rtol=1e-9, atol=1e-12)
    f32 = brdfgen.evaluate(BRUSHED, wi, wo, options=options, precision="float32")
    assert np.max(np.abs(f32 - cached) / np.maximum(cached, 1e-2)) < 1e-3
    uncapped = layered_brdf(wi[:m], wo[:m], p, len(BRUSHED.layers), fgd, tir, options.bits())
    assert np.count_nonzero(twin < 0.9 * uncapped) > 100      # the cap binds
    assert np.all(twin <= uncapped * (1 + 1e-12))


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test05_row_tables_are_the_cell_tables(runtime, precision):
    """A PAPER_DEFAULTS Rusinkiewicz table of the issue's stack baked by rows
    (bake_table_rows: row_statistical_cap) and by cells (bake_table: material_brdf, the
    lobe cache and statistical_cap), grazing cells (where the cap binds) included."""
    import pyopencl as cl
    spec = table_spec(ISSUE, (12, 4, 12), verify=False)
    out = {}
    for evaluation in ("rows", "cells"):
        tk = TableKernel(runtime, ISSUE, spec, PAPER_DEFAULTS, precision,
                         lobe_cache_nodes=4096, evaluation=evaluation)
        dtype = np.dtype(precision)
        n = spec.n_cells
        dev = [cl.Buffer(runtime.context, cl.mem_flags.READ_WRITE,
                         tk.capacity(n) * dtype.itemsize) for _ in range(3)]
        offset = tk.enqueue(0, n, dev)
        host = [np.empty(tk.capacity(n), dtype) for _ in range(3)]
        for h, d in zip(host, dev):
            cl.enqueue_copy(runtime.queue, h, d)
        out[evaluation] = np.stack([h[offset:offset + n] for h in host], -1).astype(float)
    rows, cells = out["rows"], out["cells"]
    np.testing.assert_array_equal(rows < 0, cells < 0)
    ok = cells > 1e-6 * cells.max()
    rel = np.abs(rows - cells)[ok] / cells[ok]
    assert rel.max() < (2e-3 if precision == "float32" else 1e-4)


@pytest.mark.parametrize("material", [ISSUE, BRUSHED], ids=lambda m: m.name)
@pytest.mark.parametrize("options", [PAPER_DEFAULTS, VIEW], ids=["paper", "view"])
def test06_lobes_carry_the_cap(material, options):
    """brdfgen.lobes reports the statistical lobes' energies as evaluate renders them: the
    recursion's energies times the cap's factor at the specular pair (w mirrored about the
    normal, w), i.e. the ratio of the capped to the uncapped statistical part of f there;
    the exact top lobe is not capped.  On the issue's stack at 89° the cap binds (a factor
    below 0.9; before, the energies were the uncapped ones at every angle)."""
    luts = model_luts(options)
    fgd, tir = (luts.get(n, np.zeros(1)) for n in ("fgd", "tir"))
    cap = material_statistical_cap(material, options, luts)
    packed, n = material.pack(), len(material.layers)
    top_only = Material.from_dict({"layers": [material.to_dict()["layers"][0]]})
    factors = []
    for theta in (30.0, 85.0, 89.0):
        t, p = math.radians(theta), 0.3
        w = np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])
        wi = (w * [-1.0, -1.0, 1.0])[None]
        lobes = brdfgen.lobes(material, w, options)
        raw, _ = layered_lobes(packed, w[None, 2], options.bits(), fgd, tir)
        top = brdfgen.evaluate(top_only, wi, w[None], options=options, backend="numpy")
        f_cap = layered_brdf(wi, w[None], packed, n, fgd, tir, options.bits(), cap) - top
        f_raw = layered_brdf(wi, w[None], packed, n, fgd, tir, options.bits(), None) - top
        factor = (f_cap / f_raw)[0]
        np.testing.assert_allclose(lobes[0].energy, raw[0, 0], rtol=1e-12)
        for k in range(1, len(lobes)):
            np.testing.assert_allclose(lobes[k].energy, raw[0, k] * factor, rtol=1e-9)
        factors.append(factor.min())
    assert factors[0] > 0.999, factors
    if material is ISSUE:
        assert factors[2] < 0.9, factors
