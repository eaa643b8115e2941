"""Lobe cache (layered.h): tabulated lobes over μ0 reproduce the per-pair recursion."""

import numpy as np
import pytest

import brdfgen
from brdfgen.cl.launch import run_pairs_kernel
from brdfgen.conventions import spherical_to_direction
from brdfgen.errors import InputError
from brdfgen.layered import model_luts
from brdfgen.material import MAX_INTERFACES
from brdfgen.model import TABLE_LOBE_CACHE_NODES, material_kernel_args
from brdfgen.options import ModelOptions
from brdfgen.reference import layered as L
from conftest import random_directions


def _cached(m, opts, rt, wi, wo, nodes, precision="float64"):
    args = material_kernel_args(m, opts, rt, precision, lobe_cache_nodes=nodes)
    return run_pairs_kernel("eval_brdf.cl", "eval_material", args, wi, wo, precision)


#: the view-driven model of Yamaguchi / HDRP with exact Fresnel energies
VIEW = ModelOptions(energy="fresnel", s_mode="normal", cosine="view")


@pytest.mark.parametrize("name", ["car_paint", "lacquered_brushed_gold", "red_lacquer_on_ceramic"])
@pytest.mark.parametrize("opts", [ModelOptions(), VIEW,
                                  ModelOptions(energy="fresnel", cosine="half", exact_top=False),
                                  ModelOptions(energy="fresnel", s_mode="angular", cosine="view")],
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
    opts = ModelOptions(energy="fresnel", cosine="half", exact_top=False)
    wi, wo = random_directions(rng, 20000, 0), random_directions(rng, 20000, 0)
    exact = brdfgen.evaluate(m, wi, wo, options=opts)
    errs = [np.sqrt(np.mean((_cached(m, opts, runtime, wi, wo, n) - exact) ** 2))
            for n in (256, 1024)]
    assert errs[1] < errs[0] / 3      # linear interpolation: O(Δμ²) away from kinks


def test04_bad_node_count(runtime):
    m = brdfgen.Material.from_toml("examples/scene.toml", "car_paint")
    with pytest.raises(InputError, match="lobe_cache_nodes"):
        material_kernel_args(m, None, runtime, "float32", lobe_cache_nodes=1)


def _device_records(runtime, m, opts, nodes):
    """The lobe cache layered_lobe_table writes, read back (float64)."""
    import pyopencl as cl
    args = material_kernel_args(m, opts, runtime, "float64", lobe_cache_nodes=nodes)
    rec = np.empty((nodes, MAX_INTERFACES, L.LOBE_RECORD))
    cl.enqueue_copy(runtime.queue, rec, args[-2])
    return rec


@pytest.mark.parametrize("opts", [ModelOptions(), VIEW], ids=["default", "view"])
def test05_records_kernel_matches_twin(runtime, opts):
    """layered_lobe_records on the device (the cache's nodes) against its twin."""
    m = brdfgen.Material.from_toml("examples/scene.toml", "car_paint")
    nodes = 33
    luts = model_luts(opts, m)
    want = L.layered_lobe_records(m.pack(), np.arange(nodes) / (nodes - 1), opts.bits(),
                                  luts.get("fgd"), luts.get("tir"))
    np.testing.assert_allclose(_device_records(runtime, m, opts, nodes), want, rtol=1e-10,
                               atol=1e-13)


@pytest.mark.parametrize("opts", [ModelOptions(), VIEW,
                                  ModelOptions(energy="fresnel", exact_top=False)],
                         ids=["default", "view", "statistical-top"])
def test06_cached_brdf_kernel_matches_twin(runtime, opts, rng):
    """layered_brdf_cached on the device against its twin on the same records."""
    m = brdfgen.Material.from_toml("examples/scene.toml", "lacquered_brushed_gold")
    nodes = 64
    wi, wo = random_directions(rng, 5000, 0), random_directions(rng, 5000, 0)
    rec = _device_records(runtime, m, opts, nodes)
    want = L.layered_brdf_cached(wi, wo, m.pack(), opts.bits(), rec)
    np.testing.assert_allclose(_cached(m, opts, runtime, wi, wo, nodes), want, rtol=1e-9,
                               atol=1e-12)
