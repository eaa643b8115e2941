"""The per-pair paths of brdfgen.evaluate (kernels/eval_pairs.cl, eval_brdf.cl's cached
pair kernel and its tiled refracted pair kernels, which read the rows themselves,
brdfgen/cl/launch.py): inputs read in place and validated in the same pass, chunks, the
vectorised kernels against their twins, the NumPy back-end's chunks."""

import functools
import importlib

import numpy as np
import pytest

import brdfgen
from brdfgen.cl.launch import run_pairs_kernel
from brdfgen.errors import InputError
from brdfgen.layered import LOBE_CACHE_MIN_PAIRS
from brdfgen.lut.model import model_luts
from brdfgen.material import MAX_INTERFACES
from brdfgen.model import INTERFACE_PAIR_KERNELS, TABLE_LOBE_CACHE_NODES, top_interface_args
from brdfgen.options import PAPER_DEFAULTS, ModelOptions
from brdfgen.reference import eval_brdf as EB
from brdfgen.reference import layered as L
from brdfgen.reference import microfacet_interface as mi
from brdfgen.reference.frame import half_vector
from brdfgen.reference.lobe_cache import LOBE_RECORD, top_interface_brdf
from brdfgen.statistical_cap import material_statistical_cap
from conftest import random_directions

SCENE = "examples/scene.toml"
CONDUCTOR = {"layers": [{"type": "conductor", "ior": [0.18, 0.42, 1.37],
                         "k": [3.42, 2.35, 1.77], "alpha": [0.3, 0.08], "rotation_deg": 30.0}]}
GREY = {"layers": [{"type": "dielectric", "ior": 1.5, "alpha": [0.2, 0.05],
                    "rotation_deg": -20.0}]}


@pytest.mark.parametrize("spec", [CONDUCTOR, GREY], ids=["conductor", "dielectric"])
def test01_interface_pairs_match_twin(runtime, precision, rng, spec):
    m = brdfgen.Material.from_dict(spec)
    wi, wo = random_directions(rng, 30000), random_directions(rng, 30000)
    got = brdfgen.evaluate(m, wi, wo, precision=precision)
    assert got.dtype == np.dtype(precision) and got.shape == (30000, 3)
    p = m.pack()[0]
    case = mi.fresnel_case(p[1:4], p[4:7])
    h = half_vector(wi, wo)
    want = np.stack(mi.interface_reflection_rgb_xyz(*wi.T, *wo.T, *h.T, p[7], p[8], p[9],
                                                    p[10], *p[1:4], *p[4:7], case), -1)
    np.testing.assert_allclose(want, brdfgen.evaluate(m, wi, wo, backend="numpy"),
                               rtol=1e-12, atol=1e-300)
    rtol = 2e-3 if precision == "float32" else 1e-10
    np.testing.assert_allclose(got, want, rtol=rtol, atol=1e-6 if precision == "float32"
                               else 1e-14)


def test02_rgb_dielectric_case(runtime, rng):
    """k = 0 with an IOR per channel: three dielectric Fresnel factors."""
    m = brdfgen.Material.from_dict({"layers": [{"type": "conductor", "ior": [1.4, 1.5, 1.6],
                                                "k": [0.0, 0.0, 0.0], "alpha": 0.3}]})
    wi, wo = random_directions(rng, 5000), random_directions(rng, 5000)
    np.testing.assert_allclose(brdfgen.evaluate(m, wi, wo),
                               brdfgen.evaluate(m, wi, wo, backend="numpy"), rtol=1e-10,
                               atol=1e-14)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test03_input_dtypes_and_broadcasting(runtime, rng, dtype):
    m = brdfgen.Material.from_dict(CONDUCTOR)
    wi = random_directions(rng, 1000).astype(dtype)
    wi /= np.linalg.norm(wi, axis=1)[:, None]
    wo = random_directions(rng, 1).astype(dtype)[0]
    wo /= np.linalg.norm(wo)
    want = brdfgen.evaluate(m, wi.astype(np.float64), np.tile(wo.astype(np.float64), (1000, 1)),
                            backend="numpy")
    for a, b in ((wi, wo), (wo, wi)):
        got = brdfgen.evaluate(m, a, b)
        ref = want if a is wi else brdfgen.evaluate(m, np.tile(wo, (1000, 1)), wi,
                                                    backend="numpy")
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-14)
    # a strided view and a (10, 100, 3) block give the same as the flat rows
    got = brdfgen.evaluate(m, wi.reshape(10, 100, 3), wo)
    np.testing.assert_allclose(got.reshape(-1, 3), want, rtol=1e-10, atol=1e-14)
    both = np.concatenate([wi, wi], axis=1)[:, 3:]
    np.testing.assert_allclose(brdfgen.evaluate(m, both, wo), want, rtol=1e-10, atol=1e-14)


def _spoiled(wi, wo, which, bad, row=2345):
    """(wi, wo, name): row ``row`` of "wi" or "wo" scaled by ``bad`` (or set to (bad, 0, 0)
    where bad is not finite), or for "wi-broadcast" wi made one such direction; name: the
    array an InputError must name."""
    if which == "wi-broadcast":
        wi = wi[0] * (bad if np.isfinite(bad) else 1.0)
        if not np.isfinite(bad):
            wi[1] = bad
        return wi, wo, "wi"
    target = wi if which == "wi" else wo
    target[row] = target[row] * bad if np.isfinite(bad) else (bad, 0.0, 0.0)
    return wi, wo, which


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1.01, 1e200])
@pytest.mark.parametrize("which", ["wi", "wo", "wi-broadcast"])
def test04_invalid_rows_are_refused_in_the_fused_pass(runtime, rng, bad, which):
    m = brdfgen.Material.from_dict(CONDUCTOR)
    wi, wo = random_directions(rng, 3000), random_directions(rng, 3000)
    wi, wo, name = _spoiled(wi, wo, which, bad)
    with pytest.raises(InputError, match=name):
        brdfgen.evaluate(m, wi, wo, precision="float32")
    with pytest.raises(InputError, match=name):
        brdfgen.evaluate(m, wi, wo, backend="numpy")


def test05_tolerance_edge_is_the_documented_rule(runtime):
    """|w| within 1 ± UNIT_TOLERANCE passes, just outside fails, as check_directions."""
    m = brdfgen.Material.from_dict(CONDUCTOR)
    tol = brdfgen.conventions.UNIT_TOLERANCE
    ok = np.array([[0.0, 0.0, 1.0 + 0.9 * tol]])
    brdfgen.evaluate(m, ok, ok)
    with pytest.raises(InputError, match="unit vectors"):
        brdfgen.evaluate(m, np.array([[0.0, 0.0, 1.0 + 1.1 * tol]]), ok)


def test06_chunks_join_seamlessly(runtime, rng):
    m = brdfgen.Material.from_dict(CONDUCTOR)
    wi, wo = random_directions(rng, 2500), random_directions(rng, 2500)
    args, case = top_interface_args(m, "float64")
    name = INTERFACE_PAIR_KERNELS[case]
    one = run_pairs_kernel("eval_pairs.cl", name, args, wi, wo, "float64")
    many = run_pairs_kernel("eval_pairs.cl", name, args, wi, wo, "float64", chunk=700)
    np.testing.assert_array_equal(one, many)


def test07_numpy_backend_in_chunks(monkeypatch, rng):
    m = brdfgen.Material.from_toml(SCENE, "lacquered_brushed_gold")
    wi, wo = random_directions(rng, 700), random_directions(rng, 700)
    whole = brdfgen.evaluate(m, wi, wo, backend="numpy")
    monkeypatch.setattr(importlib.import_module("brdfgen.evaluate"), "NUMPY_CHUNK", 128)
    np.testing.assert_array_equal(brdfgen.evaluate(m, wi, wo, backend="numpy"), whole)


@pytest.mark.parametrize("opts", [PAPER_DEFAULTS,
                                  ModelOptions(lobes="statistical", energy="fresnel",
                                               s_mode="normal", cosine="view"),
                                  ModelOptions(lobes="statistical", s_mode="angular",
                                               energy="fresnel", exact_top=False)],
                         ids=["statistical", "view", "statistical-top"])
def test08_large_layered_batches_use_the_lobe_cache(runtime, rng, opts):
    """From LOBE_CACHE_MIN_PAIRS pairs on, evaluate renders the lobe cache: the values of
    its twin (layered_brdf_cached on the same records), and within the cache's bound
    (tests/test_lobe_cache.py) of the exact recursion."""
    import pyopencl as cl
    from brdfgen.model import material_args, tabulate_lobe_cache
    m = brdfgen.Material.from_toml(SCENE, "double_coated_brushed_gold")
    n = LOBE_CACHE_MIN_PAIRS
    wi, wo = random_directions(rng, n, 0), random_directions(rng, n, 0)
    got = brdfgen.evaluate(m, wi, wo, options=opts)
    args = tabulate_lobe_cache(material_args(m, opts, runtime, "float64"), runtime, "float64",
                               TABLE_LOBE_CACHE_NODES)
    rec = np.empty((TABLE_LOBE_CACHE_NODES, MAX_INTERFACES, LOBE_RECORD))
    cl.enqueue_copy(runtime.queue, rec, args.lobe_cache)
    want = L.layered_brdf_cached(wi, wo, m.pack(), opts.bits(), rec,
                                 material_statistical_cap(m, opts))
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    exact = brdfgen.evaluate(m, wi[:4000], wo[:4000], options=opts)
    assert np.max(np.abs(got[:4000] - exact) / np.maximum(exact, 1e-2)) < 1e-2
    f32 = brdfgen.evaluate(m, wi, wo, options=opts, precision="float32")
    assert np.max(np.abs(f32 - got) / np.maximum(got, 1e-2)) < 1e-3


def test09_cached_lobe_twin_sums_to_the_cached_brdf(runtime, rng):
    """layered_brdf_cached without a cap = exact top + Σ_k cached_lobe_brdf (the twin of
    the per-lobe step of eval_layered_cached_pairs)."""
    m = brdfgen.Material.from_toml(SCENE, "car_paint")
    opts = PAPER_DEFAULTS
    luts = model_luts(opts, m)
    nodes = 64
    rec = L.layered_lobe_records(m.pack(), np.arange(nodes) / (nodes - 1), opts.bits(),
                                 luts.get("fgd"), luts.get("tir"))
    wi, wo = random_directions(rng, 2000, 0), random_directions(rng, 2000, 0)
    t = np.clip(L.recursion_cosine(wi, wo, opts.bits()), 0, 1) * (nodes - 1)
    j = np.minimum(t.astype(int), nodes - 2)
    f = top_interface_brdf(wi, wo, m.pack())
    for k in range(1, len(m.interfaces)):
        f = f + EB.cached_lobe_brdf(*wi.T, *wo.T, *half_vector(wi, wo).T, rec[j, k],
                                    rec[j + 1, k], t - j)
    np.testing.assert_allclose(f, L.layered_brdf_cached(wi, wo, m.pack(), opts.bits(), rec),
                               rtol=1e-12, atol=1e-14)


THREE = brdfgen.Material.from_toml(SCENE, "double_coated_brushed_gold")


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1.01])
@pytest.mark.parametrize("which", ["wi", "wo", "wi-broadcast"])
@pytest.mark.parametrize("row", [2345, 2999], ids=["whole-tile", "partial-tile"])
def test10_refracted_kernel_refuses_invalid_rows_as_it_reads_them(runtime, rng, bad, which,
                                                                  row):
    """The tiled refracted pair kernels read the caller's rows themselves (no load_pairs):
    a row that is not a unit vector, in a whole tile (stride-3 rows) or in the last, partial
    one, is refused naming the array, for float32 and float64 input."""
    assert ModelOptions().lobes == "refracted"
    for dtype in (np.float64, np.float32):
        wi, wo = (random_directions(rng, 3000).astype(dtype) for _ in range(2))
        wi, wo, name = _spoiled(wi, wo, which, bad, row)
        with pytest.raises(InputError, match=name):
            brdfgen.evaluate(THREE, wi, wo, precision="float32")


def test11_refracted_kernel_rows_chunks_and_broadcasts(runtime, precision, rng,
                                                        monkeypatch):
    """The row-reading tiled kernel: chunks join seamlessly (a chunk that is not a multiple
    of the tile included), one direction broadcast (stride 0) gives the bits of the same
    direction repeated in every row, and float32 rows give the float64 rows' values to
    float32 rounding."""
    from brdfgen.layered import evaluate_layered_pairs
    n = 2500
    wi, wo = random_directions(rng, n), random_directions(rng, n)

    def run(a, b, **kw):
        return evaluate_layered_pairs(THREE, a, b, precision, None, ModelOptions(), **kw)
    whole = run(wi, wo)
    layered = importlib.import_module("brdfgen.layered")
    monkeypatch.setattr(layered, "run_pairs_kernel",
                        functools.partial(run_pairs_kernel, chunk=700))
    np.testing.assert_array_equal(run(wi, wo), whole)
    monkeypatch.undo()
    one = wo[7:8]
    np.testing.assert_array_equal(run(wi, one), run(wi, np.repeat(one, n, axis=0)))
    np.testing.assert_array_equal(run(one, wo), run(np.repeat(one, n, axis=0), wo))
    a, b = wi.astype(np.float32), wo.astype(np.float32)
    tol = 1e-4 if precision == "float32" else 1e-6
    ref = run(a.astype(np.float64), b.astype(np.float64))
    np.testing.assert_allclose(run(a, b), ref, rtol=tol, atol=tol * np.max(np.abs(ref)))
