"""Monte Carlo device functions and walks against their float64 NumPy twins
(kernels/mc_layered.h vs brdfgen/reference/mc_layered.py), plus the twin's own
consistency: every sampler's weight is f |cos| / pdf of the evaluators next to it."""

import re
import warnings
from functools import lru_cache

import numpy as np
import pyopencl as cl
import pyopencl.array as cla
import pytest

from brdfgen.cl.device_call import call_device
from brdfgen.cl.runtime import kernels_dir
from brdfgen.material import Material
from brdfgen.montecarlo import _eval_blocks, _forward_records
from brdfgen.reference import mc_layered as t
from brdfgen.reference.mc_rng import mc_rng_init
from conftest import random_directions

COATED_GOLD = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.05], "rotation_deg": 20},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0]},
    {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 45}]}
# four interfaces, a scattering medium, a less dense layer under a denser one, a
# dielectric base: every branch of the walks
DEEP = {"layers": [
    {"type": "dielectric", "ior": 1.6, "alpha": [0.2, 0.08], "rotation_deg": -30},
    {"type": "medium", "thickness": 0.4, "sigma_a": [0.1, 0.3, 0.6], "sigma_s": 1.5,
     "g": 0.7},
    {"type": "dielectric", "ior": 1.3, "alpha": 0.3},
    {"type": "medium", "thickness": 0.2, "sigma_a": [0.5, 0.1, 0.0]},
    {"type": "dielectric", "ior": 1.9, "alpha": [0.05, 0.4], "rotation_deg": 70},
    {"type": "dielectric", "ior": 2.4, "alpha": 0.15}]}
# index-matched top and second interface (next-event estimation reaches region 2),
# scattering media, a real dielectric, a conductor
MATCHED = {"layers": [
    {"type": "dielectric", "ior": 1.0, "alpha": 0.3},
    {"type": "medium", "thickness": 1.0, "sigma_a": [0.0, 0.2, 0.4], "sigma_s": 0.8, "g": 0.3},
    {"type": "dielectric", "ior": 1.0, "alpha": 0.1},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.3, 0.0, 0.1], "sigma_s": 0.5, "g": 0.8},
    {"type": "dielectric", "ior": 1.4, "alpha": 0.2},
    {"type": "conductor", "ior": [0.2, 0.5, 1.1], "k": [3.0, 2.5, 2.0], "alpha": [0.2, 0.1]}]}


def test01_layout_matches_header():
    text = (kernels_dir() / "mc_layered.h").read_text()
    defs = dict(re.findall(r"#define (MC_[A-Z_0-9]+) ([-0-9.e]+)\b", text))
    for name in ("MC_AX", "MC_AY", "MC_COS_PHI", "MC_SIN_PHI", "MC_CONDUCTOR", "MC_ETA",
                 "MC_ETA_RGB", "MC_K_RGB", "MC_ETA_BELOW", "MC_THICKNESS", "MC_SIGMA_A",
                 "MC_SIGMA_S", "MC_HG_G", "MC_STRIDE", "MC_REFLECT", "MC_TRANSMIT", "MC_BOTH",
                 "MC_RADIANCE", "MC_IMPORTANCE", "MC_MAX_DEPTH", "MC_RR_DEPTH"):
        assert int(defs[name]) == getattr(t, name), name
    for name in ("MC_MIN_COS", "MC_INDEX_MATCH_TOL"):
        got = re.search(rf"#define {name} R\(([-0-9.e]+)\)", text).group(1)
        assert float(got) == getattr(t, name)


def test02_stack_rows():
    s = t.mc_stack(Material.from_dict(COATED_GOLD).pack())
    assert s.shape == (2, t.MC_STRIDE)
    assert s[0, t.MC_ETA] == 1.5 and s[0, t.MC_ETA_BELOW] == 1.5 and s[0, t.MC_CONDUCTOR] == 0
    np.testing.assert_allclose(s[0, t.MC_SIGMA_A:t.MC_SIGMA_A + 3], [0.2, 0.5, 1.0])
    assert s[0, t.MC_THICKNESS] == 0.5 and s[1, t.MC_THICKNESS] == 0.0
    assert s[1, t.MC_CONDUCTOR] == 1
    au = Material.from_dict(COATED_GOLD).interfaces[1]
    np.testing.assert_allclose(s[1, t.MC_ETA_RGB:t.MC_ETA_RGB + 3], np.array(au.eta) / 1.5)
    np.testing.assert_allclose(s[1, t.MC_K_RGB:t.MC_K_RGB + 3], np.array(au.k) / 1.5)
    np.testing.assert_allclose(s[1, [t.MC_COS_PHI, t.MC_SIN_PHI]],
                               [np.cos(np.pi / 4), np.sin(np.pi / 4)])
    d = t.mc_stack(Material.from_dict(DEEP).pack())
    np.testing.assert_allclose(d[:, t.MC_ETA], [1.6, 1.3 / 1.6, 1.9 / 1.3, 2.4 / 1.9])
    assert d[0, t.MC_SIGMA_S] == 1.5 and d[0, t.MC_HG_G] == 0.7 and d[2, t.MC_THICKNESS] == 0


def _random_rows(rng, n):
    """Random interface rows: dielectrics (denser, less dense, index-matched) and
    conductors, rotated, anisotropic."""
    rows = np.zeros((n, t.MC_STRIDE))
    a = 10.0 ** rng.uniform(-2.5, 0, (n, 2))
    rows[:, t.MC_AX], rows[:, t.MC_AY] = a[:, 0], a[:, 1]
    phi = rng.uniform(-np.pi, np.pi, n)
    rows[:, t.MC_COS_PHI], rows[:, t.MC_SIN_PHI] = np.cos(phi), np.sin(phi)
    eta = 10.0 ** rng.uniform(-0.4, 0.4, n)
    eta[: n // 20] = 1.0
    cond = rng.random(n) < 0.3
    cond[: n // 20] = False
    rows[:, t.MC_CONDUCTOR] = cond
    rows[:, t.MC_ETA] = eta
    rows[:, t.MC_ETA_RGB:t.MC_ETA_RGB + 3] = eta[:, None] * np.where(
        cond[:, None], rng.uniform(0.3, 1.5, (n, 3)), 1.0)
    rows[:, t.MC_K_RGB:t.MC_K_RGB + 3] = np.where(cond[:, None], rng.uniform(0.1, 5, (n, 3)), 0)
    return rows


def _probe_interface(runtime, precision, rows, a, b, flags, mode, u):
    dtype = np.dtype(precision)
    q = runtime.queue
    n = rows.shape[0]
    dev = lambda x, dt=dtype: cla.to_device(q, np.ascontiguousarray(x, dt))  # noqa: E731
    outs = [cla.empty(q, 3 * n, dtype), cla.empty(q, n, dtype), cla.empty(q, 10 * n, dtype),
            cla.empty(q, n, np.int32)]
    k = runtime.kernel("mc_probe.cl", "mc_probe_interface", precision)
    args = [dev(rows.ravel())] + [dev(a[:, j]) for j in range(3)] + \
        [dev(b[:, j]) for j in range(3)] + [dev(flags, np.int32), dev(mode, np.int32)] + \
        [dev(u[:, j]) for j in range(3)]
    k(q, (n,), None, *[x.data for x in args], *[o.data for o in outs], np.uint32(n))
    cl.enqueue_barrier(q)
    f, pdf, smp, matched = (o.get() for o in outs)
    return f.reshape(n, 3).astype(np.float64), pdf.astype(np.float64), \
        smp.reshape(n, 10).astype(np.float64), matched


def _interface_inputs(rng, precision, n=20000):
    rows = _random_rows(rng, n)
    a = random_directions(rng, n, lower=True)
    b = random_directions(rng, n, lower=True)
    # a share of b on the sampled lobes so f and pdf are exercised near their peaks
    flags = rng.choice([t.MC_REFLECT, t.MC_TRANSMIT, t.MC_BOTH], n)
    mode = rng.choice([t.MC_RADIANCE, t.MC_IMPORTANCE], n)
    u = rng.random((n, 3))
    cast = lambda x: x.astype(precision).astype(np.float64)  # noqa: E731
    rows, a, u = cast(rows), cast(a), cast(u)
    s = t.mc_sample_interface(rows, a, flags, mode, u[:, 0], u[:, 1], u[:, 2])
    m = n // 2
    b[:m] = np.where(s.ok[:m, None], s.w[:m], b[:m])
    return rows, a, cast(b), flags, mode, u


def test03_interface_functions_match_twin(runtime, precision, rng):
    rows, a, b, flags, mode, u = _interface_inputs(rng, precision)
    f, pdf, smp, matched = _probe_interface(runtime, precision, rows, a, b, flags, mode, u)
    f32 = precision == "float32"
    np.testing.assert_array_equal(matched.astype(bool), t.mc_index_matched(rows))
    f_ref = t.mc_interface_f(rows, a, b)
    p_ref = t.mc_interface_pdf(rows, a, b, flags)
    s = t.mc_sample_interface(rows, a, flags, mode, u[:, 0], u[:, 1], u[:, 2])
    # sharp lobes amplify the rounding of the direction (|∂ ln D/∂ω| ~ 1/α), so judge the
    # bulk by the median and bound the rest loosely
    for got, ref in ((f, f_ref), (pdf, p_ref)):
        pos = ref > 1e-6
        rel = np.abs(got[pos] / ref[pos] - 1)
        assert np.median(rel) < (1e-5 if f32 else 1e-12)
        assert np.quantile(rel, 0.99) < (2e-2 if f32 else 1e-8)
        assert np.all(np.abs(got[~pos]) <= 1e-4)
    ok = smp[:, 7].astype(bool)
    agree = ok == s.ok
    assert agree.mean() > (0.999 if f32 else 0.99999)   # float32: grazing-limit flips
    both = ok & s.ok
    np.testing.assert_array_equal(smp[both, 8].astype(bool), s.transmitted[both])
    np.testing.assert_array_equal(smp[both, 9].astype(bool), s.delta[both])
    np.testing.assert_allclose(smp[both, :3], s.w[both], atol=2e-4 if f32 else 1e-11)
    wrel = np.abs(smp[both, 3:6] - s.weight[both]) / np.maximum(s.weight[both], 1e-3)
    assert np.quantile(wrel, 0.999) < (1e-3 if f32 else 1e-10)
    pd = s.pdf[both] > 0
    prel = np.abs(smp[both, 6][pd] / s.pdf[both][pd] - 1)
    assert np.median(prel) < (1e-5 if f32 else 1e-12)
    assert np.count_nonzero(s.transmitted & s.ok & ~s.delta) > 2000   # real refractions
    assert np.count_nonzero(s.delta) > 100                            # index-matched rows


def test04_sampler_weight_is_f_cos_over_pdf(rng):
    """The twin's closed-form weights equal f(light, viewer) |cos| / pdf evaluated
    independently (mc_interface_f, mc_interface_pdf), in both transport modes."""
    n = 40000
    rows = _random_rows(rng, n)
    rows = rows[~t.mc_index_matched(rows)]
    n = rows.shape[0]
    a = random_directions(rng, n, grazing_fraction=0.0, lower=True)
    flags = rng.choice([t.MC_REFLECT, t.MC_TRANSMIT, t.MC_BOTH], n)
    mode = rng.choice([t.MC_RADIANCE, t.MC_IMPORTANCE], n)
    u = rng.random((n, 3))
    s = t.mc_sample_interface(rows, a, flags, mode, u[:, 0], u[:, 1], u[:, 2])
    ok = s.ok & (s.pdf > 0)
    light = np.where((mode == t.MC_RADIANCE)[:, None], s.w, a)
    viewer = np.where((mode == t.MC_RADIANCE)[:, None], a, s.w)
    f = t.mc_interface_f(rows, light, viewer)
    pdf = t.mc_interface_pdf(rows, a, s.w, flags)
    assert np.all(pdf[ok] > 0)
    expect = f[ok] * np.abs(s.w[ok, 2:3]) / pdf[ok, None]
    rel = np.abs(s.weight[ok] / expect - 1)
    assert np.median(rel) < 1e-9 and np.quantile(rel, 0.99) < 1e-5
    np.testing.assert_allclose(s.pdf[ok], pdf[ok], rtol=1e-5)
    assert np.all(s.weight[s.ok] >= 0) and np.all(np.isfinite(s.weight))


@lru_cache(maxsize=1)
def _sphere_quadrature(n=300):
    """Gauss-Legendre in cos θ on each hemisphere, midpoint in φ: nodes, weights dω."""
    x, wx = np.polynomial.legendre.leggauss(n)
    phi = (np.arange(n) + 0.5) * 2 * np.pi / n
    mu = np.concatenate([0.5 * (x + 1), -0.5 * (x + 1)])
    wmu = np.concatenate([0.5 * wx, 0.5 * wx])
    m, p = np.meshgrid(mu, phi, indexing="ij")
    s2 = np.sqrt(1 - m * m)
    dirs = np.stack([s2 * np.cos(p), s2 * np.sin(p), m], -1).reshape(-1, 3)
    return dirs, (wmu[:, None] * np.full(n, 2 * np.pi / n)).ravel()


@pytest.mark.parametrize("eta,alpha,side", [(1.5, (0.3, 0.1), 1), (1.5, (0.2, 0.2), -1),
                                            (0.7, (0.5, 0.2), 1)])
def test05_sampler_pdf_is_normalised(eta, alpha, side):
    """∫ pdf dω over the sphere (by quadrature) = P(sample succeeds), for MC_BOTH."""
    row = np.zeros(t.MC_STRIDE)
    row[[t.MC_AX, t.MC_AY]] = alpha
    row[t.MC_COS_PHI] = 1.0
    row[t.MC_ETA] = eta
    row[t.MC_ETA_RGB:t.MC_ETA_RGB + 3] = eta
    v = np.array([0.4, 0.2, side * np.sqrt(1 - 0.2)])
    dirs, w = _sphere_quadrature()
    integral = np.sum(t.mc_interface_pdf(row, np.broadcast_to(v, dirs.shape), dirs,
                                         t.MC_BOTH) * w)
    rng = np.random.default_rng(3)
    u = rng.random((200000, 3))
    s = t.mc_sample_interface(row, np.broadcast_to(v, (200000, 3)), t.MC_BOTH,
                              t.MC_RADIANCE, u[:, 0], u[:, 1], u[:, 2])
    assert abs(integral - s.ok.mean()) < 5e-3
    assert s.ok.mean() > 0.85


def test06_scalar_helpers_match_twin(runtime, precision, rng):
    n = 20000
    w = random_directions(rng, n, lower=True)
    w2 = random_directions(rng, n, lower=True)
    x = dict(w=w, w2=w2, c=rng.uniform(-1, 1, n), g=rng.uniform(0, 0.99, n),
             u1=rng.random(n), u2=rng.random(n), pa=10.0 ** rng.uniform(-3, 3, n),
             pb=10.0 ** rng.uniform(-3, 3, n), d=rng.uniform(0, 2, n),
             sig=rng.uniform(0, 3, n))
    x["g"][:500] = 0.0
    x["pa"][:200] = 0.0
    x["d"][:300] = 0.0
    x = {k: np.asarray(v).astype(precision).astype(np.float64) for k, v in x.items()}
    out = call_device(
        runtime, ["mc_layered.h"],
        "p = hg_phase(c, g); ws = sample_hg(w, g, u1, u2); mc_onb(w, &t1, &t2);"
        "tr = mc_transmittance((real3)(sig, R(2.0) * sig, R(0.0)), d, fabs(w2.z) + R(1e-3));"
        "h = mc_power_heuristic(pa, pb); mz = mc_mirror_z(w);",
        x, {"p": "real", "ws": "real3", "t1": "real3", "t2": "real3", "tr": "real3",
            "h": "real", "mz": "real3"}, precision)
    tol = dict(rtol=2e-4, atol=2e-5) if precision == "float32" else dict(rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(out["p"], t.hg_phase(x["c"], x["g"]), **tol)
    np.testing.assert_allclose(out["ws"], t.sample_hg(x["w"], x["g"], x["u1"], x["u2"]),
                               rtol=0, atol=5e-4 if precision == "float32" else 1e-10)
    t1, t2 = t.mc_onb(x["w"])
    np.testing.assert_allclose(out["t1"], t1, **tol)
    np.testing.assert_allclose(out["t2"], t2, **tol)
    sig3 = np.stack([x["sig"], 2 * x["sig"], 0 * x["sig"]], -1)
    np.testing.assert_allclose(out["tr"], t.mc_transmittance(sig3, x["d"],
                                                             np.abs(x["w2"][:, 2]) + 1e-3),
                               **tol)
    np.testing.assert_allclose(out["h"], t.mc_power_heuristic(x["pa"], x["pb"]), **tol)
    np.testing.assert_array_equal(out["mz"], t.mc_mirror_z(x["w"]))


def test07_henyey_greenstein_sampling(rng):
    """hg_phase integrates to 1, and sample_hg draws from it (mean cosine = g)."""
    c, wc = np.polynomial.legendre.leggauss(200)
    for g in (0.0, 0.5, 0.9):
        assert abs(2 * np.pi * np.sum(wc * t.hg_phase(c, g)) - 1) < 1e-6
        w = random_directions(rng, 100000, grazing_fraction=0.0, lower=True)
        ws = t.sample_hg(w, g, rng.random(100000), rng.random(100000))
        cos = np.sum(w * ws, -1)
        assert abs(cos.mean() - g) < 0.01
        assert abs(np.mean(cos ** 2) - (1 + 2 * g * g) / 3) < 0.01   # <P2> = g², Legendre
    t1, t2 = t.mc_onb(w)
    assert np.allclose(np.sum(t1 * w, -1), 0, atol=1e-12)
    assert np.allclose(np.sum(t2 * w, -1), 0, atol=1e-12)
    assert np.allclose(np.sum(t1 * t2, -1), 0, atol=1e-12)


def test08_russian_roulette_matches_twin(runtime, precision, rng):
    n = 4000
    beta = rng.uniform(0, 0.4, (n, 3)).astype(precision).astype(np.float64)
    scale = rng.choice([1.0, 2.25], n)
    depth = rng.integers(0, 8, n).astype(np.int32)
    q = runtime.queue
    dtype = np.dtype(precision)
    dev = [cla.to_device(q, np.ascontiguousarray(a, dt)) for a, dt in
           ((beta[:, 0], dtype), (beta[:, 1], dtype), (beta[:, 2], dtype), (scale, dtype),
            (depth, np.int32))]
    out = cla.empty(q, 4 * n, dtype)
    events = cla.empty(q, n, np.uint32)
    k = runtime.kernel("mc_probe.cl", "mc_probe_rr", precision)
    k(q, (n,), None, *[d.data for d in dev], np.uint32(11), np.uint32(0), out.data,
      events.data, np.uint32(n))
    cl.enqueue_barrier(q)
    o = out.get().reshape(n, 4).astype(np.float64)
    survive = np.ones(n, bool)
    b_ref = beta.copy()
    ev = np.zeros(n, np.uint32)
    for dep in range(8):
        sel = np.nonzero(depth == dep)[0]
        g = mc_rng_init(sel, np.zeros(sel.size), 0, 11, 0)
        s, b = t.mc_russian_roulette(beta[sel], scale[sel], dep, g, np.arange(sel.size))
        survive[sel], b_ref[sel], ev[sel] = s, b, g.event
    np.testing.assert_array_equal(o[:, 0].astype(bool), survive)
    np.testing.assert_array_equal(events.get(), ev)
    np.testing.assert_allclose(o[survive, 1:], b_ref[survive],
                               rtol=1e-5 if precision == "float32" else 1e-14)
    assert 0 < np.count_nonzero(~survive) < np.count_nonzero(ev)   # some die, some survive


def _pairs(rng, n):
    wi = random_directions(rng, n, grazing_fraction=0.1)
    wo = random_directions(rng, n, grazing_fraction=0.1)
    return wi, wo


@pytest.mark.parametrize("stack", [COATED_GOLD, DEEP, MATCHED], ids=["gold", "deep", "matched"])
def test09_eval_walk_matches_twin_per_sample(runtime, precision, rng, stack):
    """mc_eval_sample on the device and in the twin draw the same numbers: per sample
    they agree to rounding (float32: up to rare branch flips near a threshold)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = Material.from_dict(stack)
    st = t.mc_stack(m.pack())
    wi, wo = _pairs(rng, 6)
    samples = 600
    dev, _ = _eval_blocks(st.astype(precision).astype(np.float64), wi, wo, samples, 99,
                          "opencl", precision, None, block=1, chunk=None)
    ref, _ = _eval_blocks(st.astype(precision).astype(np.float64),
                          wi.astype(precision).astype(np.float64),
                          wo.astype(precision).astype(np.float64), samples, 99, "numpy",
                          "float64", None, block=1, chunk=None)
    dev, ref = dev.reshape(-1, 3), ref.reshape(-1, 3)
    scale = np.maximum(np.abs(ref), 1e-3)
    rel = np.max(np.abs(dev - ref) / scale, axis=-1)
    if precision == "float64":
        assert np.quantile(rel, 0.999) < 1e-9 and np.mean(rel > 1e-6) < 2e-3
    else:
        assert np.median(rel) < 1e-5 and np.mean(rel > 1e-2) < 0.01
    assert np.count_nonzero(np.any(ref > 0, -1)) > samples     # the walks contribute
    # whatever few samples diverge, the estimates agree far inside their errors
    se = ref.reshape(6, samples, 3).std(axis=1) / np.sqrt(samples) + 1e-12
    diff = np.abs(dev.reshape(6, samples, 3).mean(1) - ref.reshape(6, samples, 3).mean(1))
    assert np.all(diff < 0.2 * se + 1e-7)


@pytest.mark.parametrize("stack", [COATED_GOLD, DEEP, MATCHED], ids=["gold", "deep", "matched"])
def test10_forward_walk_matches_twin_per_sample(runtime, precision, rng, stack):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = Material.from_dict(stack)
    st = t.mc_stack(m.pack()).astype(precision).astype(np.float64)
    wi = random_directions(rng, 3, grazing_fraction=0.0).astype(precision).astype(np.float64)
    samples = 3000

    def run(backend, prec):
        recs = list(_forward_records(st, wi, samples, 5, backend, prec, None, chunk=None,
                                     max_depth=t.MC_MAX_DEPTH))
        return [np.concatenate([r[j] for r in recs]) for j in (1, 2, 3)]

    d_dev, w_dev, wt_dev = run("opencl", precision)
    d_ref, w_ref, wt_ref = run("numpy", "float64")
    same = d_dev == d_ref
    assert same.mean() > (0.995 if precision == "float32" else 0.9999)
    err_w = np.max(np.abs(w_dev - w_ref), -1)[same]
    err_wt = np.max(np.abs(wt_dev - wt_ref) / np.maximum(wt_ref, 1e-3), -1)[same]
    if precision == "float64":
        assert np.quantile(err_w, 0.999) < 1e-9 and np.quantile(err_wt, 0.999) < 1e-9
    else:
        assert np.median(err_w) < 1e-5 and np.mean(err_wt > 1e-2) < 0.01
    assert np.count_nonzero(d_ref >= 1) > samples // 10


def test11_connections_match_twin(runtime, precision, rng):
    """mc_exit_connection and mc_light_transmittance (stack-reading helpers of the walk)."""
    m = Material.from_dict(DEEP)
    st = t.mc_stack(m.pack()).astype(precision).astype(np.float64)
    n = 5000
    cast = lambda x: np.asarray(x).astype(precision).astype(np.float64)  # noqa: E731
    wi = cast(random_directions(rng, n, grazing_fraction=0.0))
    # upward directions in region 1, half of them on the top's transmission lobe
    w = random_directions(rng, n, grazing_fraction=0.0)
    s = t.mc_sample_interface(st[0], wi, t.MC_TRANSMIT, t.MC_IMPORTANCE, rng.random(n),
                              rng.random(n), rng.random(n))
    w[: n // 2] = np.where(s.ok[: n // 2, None], -s.w[: n // 2], w[: n // 2])
    w = cast(w)
    pdf = cast(10.0 ** rng.uniform(-2, 2, n))
    delta = (rng.random(n) < 0.1).astype(np.int32)
    r = rng.integers(1, 5, n).astype(np.int32)
    q = runtime.queue
    dtype = np.dtype(precision)
    dev = lambda x, dt=dtype: cla.to_device(q, np.ascontiguousarray(x, dt))  # noqa: E731
    e_out, l_out = cla.empty(q, 3 * n, dtype), cla.empty(q, 3 * n, dtype)
    k = runtime.kernel("mc_probe.cl", "mc_probe_connections", precision)
    k(q, (n,), None, dev(st.ravel()).data, *[dev(wi[:, j]).data for j in range(3)],
      *[dev(w[:, j]).data for j in range(3)], dev(pdf).data, dev(delta, np.int32).data,
      dev(r, np.int32).data, e_out.data, l_out.data, np.uint32(n))
    cl.enqueue_barrier(q)
    e = e_out.get().reshape(n, 3).astype(np.float64)
    light = l_out.get().reshape(n, 3).astype(np.float64)
    e_ref = t.mc_exit_connection(st[0], wi, w, np.array([1.0, 0.5, 0.25]), pdf,
                                 delta.astype(bool), np.array([0.9, 0.5, 0.1]))
    l_ref = t.mc_light_transmittance(st, r, np.abs(w[:, 2]))
    f32 = precision == "float32"
    pos = e_ref > 1e-6
    rel = np.abs(e[pos] / e_ref[pos] - 1)
    assert np.count_nonzero(pos) > n // 4
    assert np.median(rel) < (1e-5 if f32 else 1e-12) and np.quantile(rel, 0.99) < 2e-2
    np.testing.assert_allclose(light, l_ref, rtol=1e-4 if f32 else 1e-12, atol=1e-30)
    assert np.all(light[r == 1] == 1) and np.any(light[r > 1] < 0.5)


def test12_nonzero3_matches_twin(runtime, precision):
    b = np.array([[0, 0, 0], [0, 0, 1e-30], [0, 1, 0], [-1, 0, 0], [0.5, 0.5, 0.5]], float)
    out = call_device(runtime, ["mc_layered.h"], "nz = mc_nonzero3(b);", {"b": b},
                      {"nz": "int"}, precision)
    np.testing.assert_array_equal(out["nz"].astype(bool), t.mc_nonzero3(b))
    assert list(t.mc_nonzero3(b)) == [False, True, True, False, True]


def test_free_flight_and_row_accessors_match_twin(runtime, precision, rng):
    """mc_free_flight (scattering inside the slab or reaching its boundary) and the row
    accessors against the twin."""
    n = 6000
    rows = _random_rows(rng, n)
    rows[:, t.MC_THICKNESS] = np.where(rng.random(n) < 0.1, 0.0, rng.uniform(0.05, 2.0, n))
    rows[:, t.MC_SIGMA_A:t.MC_SIGMA_A + 3] = rng.uniform(0.0, 2.0, (n, 3))
    rows[:, t.MC_SIGMA_S] = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.1, 5.0, n))
    w = random_directions(rng, n, lower=True)
    z = rng.random(n) * rows[:, t.MC_THICKNESS]
    beta = rng.uniform(0.1, 1.0, (n, 3))
    u = rng.random(n)
    cast = lambda x: x.astype(precision).astype(np.float64)  # noqa: E731
    rows, w, z, beta, u = cast(rows), cast(w), cast(z), cast(beta), cast(u)
    body = ("real zz = z; real3 b = beta; sc = mc_free_flight(region, w, u, &zz, &b); "
            "zo = zz; bo = b; eta = mc_eta_rgb(region); k = mc_k_rgb(region); "
            "sa = mc_sigma_a(region); zero = mc_zero3();")
    got = call_device(runtime, ["mc_layered.h"], body, dict(w=w, u=u, z=z, beta=beta),
                      {"sc": "int", "zo": "real", "bo": "real3", "eta": "real3", "k": "real3",
                       "sa": "real3", "zero": "real3"}, precision, rows={"region": rows})
    sc, zo, bo = t.mc_free_flight(rows, w, u, z, beta)
    # a flight ending next to the boundary may land on either side in float32
    agree = got["sc"].astype(bool) == sc
    assert agree.mean() > (0.999 if precision == "float32" else 1.0 - 1e-12)
    tol = 2e-4 if precision == "float32" else 1e-11
    np.testing.assert_allclose(got["zo"][agree], zo[agree], rtol=tol, atol=tol)
    np.testing.assert_allclose(got["bo"][agree], bo[agree], rtol=tol, atol=1e-30)
    for name, want in (("eta", t.mc_eta_rgb(rows)), ("k", t.mc_k_rgb(rows)),
                       ("sa", t.mc_sigma_a(rows)), ("zero", np.broadcast_to(t.mc_zero3(),
                                                                           (n, 3)))):
        np.testing.assert_array_equal(got[name], want.astype(precision), name)
    assert sc.any() and (~sc).any()
