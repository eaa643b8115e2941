"""Lobe cache: kernels/lobe_cache.h (records, the sum of lobes) against its twin
brdfgen/reference/lobe_cache.py, and layered.h's tabulated lobes over μ0 reproducing the
per-pair recursion."""

import numpy as np
import pytest

import brdfgen
from brdfgen.cl.device_call import call_device
from brdfgen.conventions import spherical_to_direction
from brdfgen.errors import InputError
from brdfgen.lut import model_luts
from brdfgen.material import MAX_INTERFACES
from brdfgen.model import TABLE_LOBE_CACHE_NODES, device_brdf, material_args, \
    tabulate_lobe_cache
from brdfgen.options import PAPER_DEFAULTS, ModelOptions
from brdfgen.reference import layered as L
from brdfgen.reference import lobe_cache as C
from brdfgen.statistical_cap import material_statistical_cap
from conftest import random_directions


def _cache_args(m, opts, rt, nodes, precision):
    return tabulate_lobe_cache(material_args(m, opts, rt, precision), rt, precision, nodes)


def _cached(m, opts, rt, wi, wo, nodes, precision="float64"):
    return device_brdf(m, wi, wo, opts, precision, args=_cache_args(m, opts, rt, nodes,
                                                                    precision))


#: the view-driven model of Yamaguchi / HDRP with exact Fresnel energies
VIEW = ModelOptions(lobes="statistical", energy="fresnel", s_mode="normal", cosine="view")
#: the statistical lobes of the previous defaults (the lobe cache is theirs)
STAT = PAPER_DEFAULTS


@pytest.mark.parametrize("name", ["car_paint", "lacquered_brushed_gold", "red_lacquer_on_ceramic"])
@pytest.mark.parametrize("opts", [STAT, VIEW,
                                  ModelOptions(lobes="statistical", s_mode="angular",
                                               energy="fresnel", cosine="half", exact_top=False),
                                  ModelOptions(lobes="statistical", energy="fresnel",
                                               s_mode="angular", cosine="view")],
                         ids=["default", "view", "half", "angular"])
def test01_default_cache_is_accurate(runtime, name, opts, rng):
    m = brdfgen.Material.from_toml("examples/scene.toml", name)
    wi, wo = random_directions(rng, 50000, 0), random_directions(rng, 50000, 0)
    exact = brdfgen.evaluate(m, wi, wo, options=opts)
    f = _cached(m, opts, runtime, wi, wo, TABLE_LOBE_CACHE_NODES)
    rel = np.abs(f - exact) / np.maximum(exact, 1e-2)
    # measured worst 4.6e-3 (car paint, view mode), rms 1e-9 relative
    assert rel.max() < 1e-2
    assert np.sqrt(np.mean((f - exact) ** 2)) < 1e-6 * np.sqrt(np.mean(exact ** 2)) + 1e-12


def test02_exact_on_the_nodes(runtime):
    """At μ0 = j/(n − 1) the cache holds the recursion's own lobes."""
    m = brdfgen.Material.from_toml("examples/scene.toml", "car_paint")
    n = 65
    mu = np.arange(1, n) / (n - 1)
    wo = spherical_to_direction(np.arccos(mu), 0.4)
    wi = spherical_to_direction(np.full(n - 1, 0.5), 2.0)
    exact = brdfgen.evaluate(m, wi, wo, options=VIEW)   # view mode: μ0 = cos θo
    np.testing.assert_allclose(_cached(m, VIEW, runtime, wi, wo, n), exact,
                               rtol=1e-9, atol=1e-14)


def test03_error_falls_with_nodes(runtime, rng):
    m = brdfgen.Material.from_toml("examples/scene.toml", "car_paint")
    opts = ModelOptions(lobes="statistical", s_mode="angular", energy="fresnel", cosine="half",
                        exact_top=False)
    wi, wo = random_directions(rng, 20000, 0), random_directions(rng, 20000, 0)
    exact = brdfgen.evaluate(m, wi, wo, options=opts)
    errs = [np.sqrt(np.mean((_cached(m, opts, runtime, wi, wo, n) - exact) ** 2))
            for n in (256, 1024)]
    assert errs[1] < errs[0] / 3      # linear interpolation: O(Δμ²) away from kinks


def test04_bad_node_count(runtime):
    m = brdfgen.Material.from_toml("examples/scene.toml", "car_paint")
    with pytest.raises(InputError, match="lobe_cache_nodes"):
        _cache_args(m, None, runtime, 1, "float32")


def _device_records(runtime, m, opts, nodes):
    """The lobe cache layered_lobe_table writes, read back (float64)."""
    import pyopencl as cl
    args = _cache_args(m, opts, runtime, nodes, "float64")
    rec = np.empty((nodes, MAX_INTERFACES, C.LOBE_RECORD))
    cl.enqueue_copy(runtime.queue, rec, args.lobe_cache)
    return rec


@pytest.mark.parametrize("opts", [STAT, VIEW], ids=["default", "view"])
def test05_records_kernel_matches_twin(runtime, opts):
    """layered_lobe_records on the device (the cache's nodes) against its twin."""
    m = brdfgen.Material.from_toml("examples/scene.toml", "car_paint")
    nodes = 33
    luts = model_luts(opts, m)
    want = L.layered_lobe_records(m.pack(), np.arange(nodes) / (nodes - 1), opts.bits(),
                                  luts.get("fgd"), luts.get("tir"))
    np.testing.assert_allclose(_device_records(runtime, m, opts, nodes), want, rtol=1e-10,
                               atol=1e-13)


@pytest.mark.parametrize("opts", [STAT, VIEW,
                                  ModelOptions(lobes="statistical", s_mode="angular",
                                               energy="fresnel", exact_top=False)],
                         ids=["default", "view", "statistical-top"])
def test06_cached_brdf_kernel_matches_twin(runtime, opts, rng):
    """layered_brdf_cached on the device against its twin on the same records."""
    m = brdfgen.Material.from_toml("examples/scene.toml", "lacquered_brushed_gold")
    nodes = 64
    wi, wo = random_directions(rng, 5000, 0), random_directions(rng, 5000, 0)
    rec = _device_records(runtime, m, opts, nodes)
    want = L.layered_brdf_cached(wi, wo, m.pack(), opts.bits(), rec,
                                 material_statistical_cap(m, opts))
    np.testing.assert_allclose(_cached(m, opts, runtime, wi, wo, nodes), want, rtol=1e-9,
                               atol=1e-12)


def _random_records(rng, n, k):
    """n nodes of MAX_INTERFACES records with k lobes: random energies (some lobes dark),
    roughness, unit orientations; record 0 carries k."""
    node = np.zeros((n, MAX_INTERFACES, C.LOBE_RECORD))
    e = rng.uniform(0.0, 0.6, (n, k, 3)) * (rng.random((n, k, 1)) > 0.2)
    psi = rng.uniform(-np.pi, np.pi, (n, k))
    node[:, :k, C.LOBE_ENERGY:C.LOBE_ENERGY + 3] = e
    node[:, :k, C.LOBE_ALPHA_U] = 10.0 ** rng.uniform(-2, 0, (n, k))
    node[:, :k, C.LOBE_ALPHA_V] = 10.0 ** rng.uniform(-2, 0, (n, k))
    node[:, :k, C.LOBE_COS_PSI], node[:, :k, C.LOBE_SIN_PSI] = np.cos(psi), np.sin(psi)
    node[:, 0, C.LOBE_COUNT] = k
    return node


def test07_record_functions_match_twin(runtime, precision, rng):
    """lobe_read, lobe_mix, lobe_write, lobe_has_energy (lobe_cache.h) against the twin."""
    n = 4000
    a, b = _random_records(rng, n, 1)[:, 0], _random_records(rng, n, 1)[:, 0]
    w = rng.random(n)
    body = ("ggx_lobe g = lobe_mix(lobe_read(ra), lobe_read(rb), w); "
            "lobe_write(g, R(5.0), out); lit = lobe_has_energy(g.energy);")
    got = call_device(runtime, ["lobe_cache.h"], body, {"w": w},
                      {"out": f"real[{C.LOBE_RECORD}]", "lit": "int"}, precision,
                      rows={"ra": a, "rb": b})
    want = np.empty((n, C.LOBE_RECORD))
    g = C.lobe_mix(C.lobe_read(a), C.lobe_read(b), w)
    C.lobe_write(g, 5.0, want)
    tol = 1e-6 if precision == "float32" else 1e-14
    np.testing.assert_allclose(got["out"], want, rtol=tol, atol=tol)
    np.testing.assert_array_equal(got["lit"].astype(bool), C.lobe_has_energy(g.energy))
    u = C.unused_lobe()
    assert not C.lobe_has_energy(u.energy) and (u.cos_psi, u.sin_psi) == (1.0, 0.0)


@pytest.mark.parametrize("exact_top", [True, False])
def test08_sum_lobes_matches_twin(runtime, precision, rng, exact_top):
    """sum_lobes (the exact top lobe + the statistical lobes that carry energy, times a
    cap: random, 0 or 1 per pair) on the device against its twin, for the same lobes."""
    m = brdfgen.Material.from_toml("examples/scene.toml", "double_coated_brushed_gold")
    n, k = 5000, 3
    node = _random_records(rng, n, k)
    wi, wo = random_directions(rng, n, 0), random_directions(rng, n, 0)
    bits = ModelOptions(lobes="statistical", s_mode="angular", exact_top=exact_top).bits()
    body = ("ggx_lobe g[MAX_INTERFACES]; int cnt = lobe_count(node); "
            "for (int j = 0; j < cnt; ++j) g[j] = lobe_read(node + j * LOBE_RECORD); "
            "f = sum_lobes(wi, wo, layers, (int)opt, g, cnt, cap);")
    cap = rng.uniform(0.0, 1.0, (n, 3)) * (rng.random((n, 1)) > 0.3) + (rng.random((n, 1)) < 0.3)
    got = call_device(runtime, ["lobe_cache.h"], body, {"wi": wi, "wo": wo, "cap": cap,
                                                         "opt": np.full(n, bits)},
                      {"f": "real3"}, precision,
                      rows={"node": node.reshape(n, -1), "layers": np.tile(m.pack()[0], (n, 1))})
    lobes = [C.lobe_read(node[:, j]) for j in range(k)]
    want = C.sum_lobes(wi, wo, m.pack(), bits, lobes, C.lobe_count(node[0]), cap)
    rtol = 2e-3 if precision == "float32" else 1e-10
    np.testing.assert_allclose(got["f"], want, rtol=rtol, atol=rtol * want.max())
    assert C.first_statistical_lobe(bits) == int(exact_top)
