"""The refracted-lobe model: every function of kernels/refracted.h against its float64 twin
in brdfgen/reference/refracted.py (on random stacks, the per-material tables computed once
by brdfgen.refracted), and the whole model through brdfgen.evaluate against the twin."""

import numpy as np
import pytest

import brdfgen
from brdfgen.cl.device_call import call_device
from brdfgen.lut import model_luts
from brdfgen.material import MAX_INTERFACES, Material
from brdfgen.options import ModelOptions
from brdfgen.reference import refracted as R
from brdfgen.refracted import refracted_tables
from conftest import random_directions
from layered_stacks import random_stack

#: elements per device call (each sees the whole direction cache as its row)
N = 48
STACKS = {
    "coat_medium_rotated_gold": {"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.3], "rotation_deg": 15},
        {"type": "medium", "thickness": 0.3, "sigma_a": [0.5, 0.2, 0.1], "sigma_s": 0.4,
         "g": 0.8},
        {"type": "dielectric", "ior": 1.8, "alpha": [0.2, 0.05], "rotation_deg": -30},
        {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 50}]},
    "rough_coat_dielectric_base": {"layers": [
        {"type": "dielectric", "ior": 1.4, "alpha": 0.4},
        {"type": "medium", "thickness": 0.2, "sigma_a": [0.1, 0.3, 0.6]},
        {"type": "dielectric", "ior": 2.2, "alpha": [0.05, 0.2], "rotation_deg": 70}]},
}


def _setup(name, options=None):
    m = Material.from_dict(STACKS[name])
    opts = ModelOptions.coerce(options)
    cache, ms = refracted_tables(m, opts, model_luts(opts))
    return m, opts, m.pack(), len(m.layers), np.asarray(cache), np.asarray(ms)


def _rows(a, n=N):
    a = np.asarray(a, np.float64).ravel()
    return np.broadcast_to(a, (n, a.size))


def _n_if(layers):
    return len(R.refracted_interfaces(layers))


@pytest.fixture(params=sorted(STACKS))
def stack(request):
    return _setup(request.param)


def test01_interface_row_and_medium_ior(runtime, stack):
    m, _, layers, nl, _, _ = stack
    k = np.arange(N) % (_n_if(layers) + 1)
    out = call_device(runtime, ["refracted.h"],
                      "row = interface_row(layers, (int)nl, (int)k);"
                      "int kk = (int)k; ior = medium_ior_above(layers, (int)nl, kk < nl - 1 ? kk : (int)nl - 1);",
                      {"k": k.astype(float), "nl": np.full(N, float(nl))},
                      {"row": "int", "ior": "real"}, rows={"layers": _rows(layers)})
    want_row = [R.interface_row(layers, nl, int(j)) for j in k]
    want_ior = [R.medium_ior_above(layers, nl, int(min(j, nl - 1))) for j in k]
    np.testing.assert_array_equal(out["row"], want_row)
    np.testing.assert_allclose(out["ior"], want_ior, rtol=1e-15)


def test02_record_and_weights(runtime, stack, rng):
    _, _, layers, _, cache, ms = stack
    n_if = _n_if(layers)
    mu = rng.uniform(0.0, 1.0, N)
    mu[:3] = [0.0, 1.0, 0.5]
    k = 1 + np.arange(N) % (n_if - 1)
    size = MAX_INTERFACES * R.REFR_RECORD
    out = call_device(runtime, ["refracted.h"],
                      f"real r[{size}]; refracted_record(cache, (int)nn, mu, {n_if}, r);"
                      f"for (int j = 0; j < {n_if * R.REFR_RECORD}; ++j) rec[j] = r[j];"
                      "real3 b0, a0; refracted_ms_weight(ms, mu, (int)k, &b0, &a0);"
                      "b = b0; a = a0;",
                      {"mu": mu, "k": k.astype(float), "nn": np.full(N, float(cache.shape[0]))},
                      {"rec": f"real[{n_if * R.REFR_RECORD}]", "b": "real3", "a": "real3"},
                      rows={"cache": _rows(cache), "ms": _rows(ms)})
    want = R.refracted_record(cache, cache.shape[0], mu, n_if)[:, :n_if]
    np.testing.assert_allclose(out["rec"].reshape(want.shape), want, rtol=1e-13, atol=1e-300)
    for j in range(N):
        b, a = R.refracted_ms_weight(ms, mu[j:j + 1], int(k[j]))
        np.testing.assert_allclose(out["b"][j], b[0], rtol=1e-13, atol=1e-300)
        np.testing.assert_allclose(out["a"][j], a[0], rtol=1e-13, atol=1e-300)


def test02b_energy_cap(runtime, stack, rng):
    """refracted_cap and its two bounds: the cap table after the weight table, A_top
    bilinear in (sqrt(cos θ), log-roughness azimuth t), A_deep in (sqrt(cos θ), φ) periodic
    with period π; the cap in (0, 1] and min(1, (1 − A_top) / A_deep)."""
    _, _, _, _, _, ms = stack
    w = random_directions(rng, N)
    w[:4] = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-0.6, 0.0, 0.8]]
    out = call_device(runtime, ["refracted.h"],
                      "c = refracted_cap(ms, w); t = refracted_cap_top(ms, w);"
                      " d = refracted_cap_deep(ms, w);", {"w": w},
                      {"c": "real3", "t": "real3", "d": "real3"}, rows={"ms": _rows(ms)})
    want = R.refracted_cap(ms, w)
    top, deep = R.refracted_cap_top(ms, w), R.refracted_cap_deep(ms, w)
    np.testing.assert_allclose(out["c"], want, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(out["t"], top, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(out["d"], deep, rtol=1e-13, atol=1e-300)
    assert np.all(want > 0) and np.all(want <= 1)
    np.testing.assert_allclose(want, np.where(deep > 1 - top, (1 - top) / deep, 1.0),
                               rtol=1e-13)
    turned = w * np.array([-1.0, -1.0, 1.0])
    np.testing.assert_allclose(R.refracted_cap(ms, turned), want, rtol=1e-12)


def test03_refract_spread_and_lobe(runtime, stack, rng):
    _, _, layers, nl, cache, _ = stack
    n_if = _n_if(layers)
    wi, wo = random_directions(rng, N), random_directions(rng, N)
    wi[0] = [0.0, 0.0, 1.0]
    k = 1 + np.arange(N) % (n_if - 1)
    nk = np.array([R.medium_ior_above(layers, nl, int(j)) for j in k])
    size = MAX_INTERFACES * R.REFR_RECORD
    body = (f"real ri[{size}], ro[{size}];"
            f"refracted_record(cache, (int)nn, wi.z, {n_if}, ri);"
            f"refracted_record(cache, (int)nn, wo.z, {n_if}, ro);"
            "real3 w; ok = refract_into(wi, nk, &w); wk = w;"
            "sc = spread_covariance(ri, layers, (int)nl, (int)k, wi); sh = spread_to_h(sc);"
            "real3 a, b, fr0, cv; real n0;"
            "okt = refracted_lobe_terms(wi, wo, layers, (int)nl, (int)k, ri, ro, &a, &b, &fr0,"
            " &cv, &n0);"
            "wik = a; wok = b; fr = fr0; cov = cv; nko = n0;"
            "dg1 = refracted_lobe_dg(a, b, cv, R(1.0)); dg2 = refracted_lobe_dg(a, b, cv, R(2.0));")
    out = call_device(runtime, ["refracted.h"], body,
                      {"wi": wi, "wo": wo, "nk": nk, "k": k.astype(float),
                       "nl": np.full(N, float(nl)), "nn": np.full(N, float(cache.shape[0]))},
                      {"ok": "int", "wk": "real3", "sc": "real3", "sh": "real3", "okt": "int",
                       "wik": "real3", "wok": "real3", "fr": "real3", "cov": "real3",
                       "nko": "real", "dg1": "real", "dg2": "real"},
                      rows={"cache": _rows(cache), "layers": _rows(layers)})
    rec_i = R.refracted_record(cache, cache.shape[0], wi[:, 2], n_if)
    rec_o = R.refracted_record(cache, cache.shape[0], wo[:, 2], n_if)
    for j in range(N):
        s = slice(j, j + 1)
        ok, w = R.refract_into(wi[s], nk[j])
        assert out["ok"][j] == int(ok[0])
        np.testing.assert_allclose(out["wk"][j], w[0], rtol=1e-14, atol=1e-15)
        sc = R.spread_covariance(rec_i[s], layers, nl, int(k[j]), wi[s])
        np.testing.assert_allclose(out["sc"][j], sc[0], rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(out["sh"][j], R.spread_to_h(sc)[0], rtol=1e-12,
                                   atol=1e-300)
        okt, wik, wok, fr, cov, n0 = R.refracted_lobe_terms(wi[s], wo[s], layers, nl,
                                                            int(k[j]), rec_i[s], rec_o[s])
        assert out["okt"][j] == int(okt[0]) and out["nko"][j] == pytest.approx(n0, rel=1e-15)
        np.testing.assert_allclose(out["wik"][j], wik[0], rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(out["wok"][j], wok[0], rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(out["fr"][j], fr[0], rtol=1e-12)
        np.testing.assert_allclose(out["cov"][j], cov[0], rtol=1e-12, atol=1e-300)
        for name, scale in (("dg1", 1.0), ("dg2", 2.0)):
            want = R.refracted_lobe_dg(wik, wok, cov, scale)[0]
            assert out[name][j] == pytest.approx(want, rel=1e-11, abs=1e-300), (name, j)


@pytest.mark.parametrize("options", [{}, {"trapped": "none", "s_mode": "angular"},
                                     {"energy": "fresnel", "s_mode": "normal"}],
                         ids=["defaults", "notrap-angular", "fresnel-normal"])
def test04_brdf_and_deeper_lobes(runtime, options, rng):
    _, opts, layers, nl, cache, ms = _setup("coat_medium_rotated_gold", options)
    wi, wo = random_directions(rng, N), random_directions(rng, N)
    out = call_device(runtime, ["refracted.h"],
                      "f = refracted_brdf(wi, wo, layers, (int)nl, cache, (int)nn, ms, (int)op);"
                      "d = refracted_deeper_brdf(wi, wo, layers, (int)nl, cache, (int)nn, ms,"
                      " (int)op);",
                      {"wi": wi, "wo": wo, "nl": np.full(N, float(nl)),
                       "nn": np.full(N, float(cache.shape[0])),
                       "op": np.full(N, float(opts.bits()))},
                      {"f": "real3", "d": "real3"},
                      rows={"cache": _rows(cache), "layers": _rows(layers), "ms": _rows(ms)})
    f = R.refracted_brdf(wi, wo, layers, nl, cache, cache.shape[0], ms, opts.bits())
    d = R.refracted_deeper_brdf(wi, wo, layers, nl, cache, cache.shape[0], ms, opts.bits())
    np.testing.assert_allclose(out["f"], f, rtol=1e-11, atol=1e-300)
    np.testing.assert_allclose(out["d"], d, rtol=1e-11, atol=1e-300)
    lit = (wi[:, 2] > 1e-2) & (wo[:, 2] > 1e-2)
    assert np.all(d[lit] > 0) and np.all(d[~lit] >= 0)   # GGX lobes have no zeros above
    # the deeper lobes are the model less its exact top interface
    top = brdfgen.evaluate(Material.from_dict({"layers": STACKS["coat_medium_rotated_gold"]
                                               ["layers"][:1]}), wi, wo, backend="numpy")
    np.testing.assert_allclose(f - d, top, rtol=1e-12, atol=1e-300)


def test05_evaluate_kernel_matches_twin_on_random_stacks(runtime, precision):
    """brdfgen.evaluate (eval_refracted_pairs, the float64 half vector) against the twin;
    float64 measured 3.6e-13 worst, float32 2e-4 (both floored at 1e-2 1/sr)."""
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(6):
        m = random_stack(rng, 4)
        wi, wo = random_directions(rng, 2000), random_directions(rng, 2000)
        ref = brdfgen.evaluate(m, wi, wo, backend="numpy")
        got = brdfgen.evaluate(m, wi, wo, precision=precision).astype(np.float64)
        worst = max(worst, float(np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-2))))
    assert worst < (1e-3 if precision == "float32" else 1e-10)


#: stacks whose deeper lobe looks unlike its GGX lobe in the medium once it leaves: an
#: anisotropic coat over a sharper gold base at grazing light (in the medium long along x,
#: outside long across the plane of incidence), and a rotated anisotropic base
EXIT_LOBES = {
    "coat_aniso_gold_80": ({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.01]},
        {"type": "conductor", "ior": "Au", "alpha": 0.05}]}, 80.0),
    "rotated_base_65": ({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": [0.2, 0.01]},
        {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.05], "rotation_deg": 30}]}, 65.0),
}


def _disc_moments_of_f(material, w, n=560):
    """Channel-mean weight, mean (2,) and covariance (2, 2) of f_deeper(w, x) cos θx over
    the exterior projected disc (f cos dω = f dA there), by an n × n midpoint grid."""
    t = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    x, y = (a.ravel() for a in np.meshgrid(t, t, indexing="ij"))
    inside = x * x + y * y < 1.0
    x, y = x[inside], y[inside]
    d = np.stack([x, y, np.sqrt(1.0 - x * x - y * y)], -1)
    opts = ModelOptions()
    cache, ms = refracted_tables(material, opts, model_luts(opts))
    f = R.refracted_deeper_brdf(np.broadcast_to(w, d.shape), d, material.pack(),
                                len(material.layers), cache, cache.shape[0], ms, opts.bits())
    g = f.mean(axis=-1)
    xy = d[:, :2]
    mean = (g[:, None] * xy).sum(0) / g.sum()
    dd = xy - mean
    return g.sum() * (2.0 / n) ** 2, mean, (g[:, None, None] * dd[:, :, None]
                                            * dd[:, None, :]).sum(0) / g.sum()


def _whitened(cov, target):
    inv = np.linalg.inv(np.linalg.cholesky(target))
    return np.max(np.abs(inv @ (cov - target) @ inv.T))


@pytest.mark.parametrize("name", sorted(EXIT_LOBES))
def test06_reported_lobe_is_the_rendered_lobe_outside(name):
    """brdfgen.lobes reports each deeper refracted lobe as f renders it seen from outside
    (the space the Monte Carlo reference measures it in): its disc covariance is that of
    f_deeper cos θ over the exterior disc, and its (α_u, α_v, orientation) is the outside
    GGX lobe lit from w with that covariance -- not the lobe's roughness in the medium."""
    from brdfgen.lobe_roughness import single_lobe_moments
    d, theta = EXIT_LOBES[name]
    m = Material.from_dict(d)
    w = np.array([np.sin(np.radians(theta)), 0.0, np.cos(np.radians(theta))])
    lb = brdfgen.lobes(m, w)[1]
    albedo, _, cov = _disc_moments_of_f(m, w)
    assert albedo == pytest.approx(float(np.mean(lb.energy)), rel=2e-2)
    assert _whitened(lb.disc_covariance, cov) < 4e-2    # a 64² lattice against a grid
    _, _, cov_lobe = single_lobe_moments(w, lb.alpha_u, lb.alpha_v, lb.orientation_deg)
    assert _whitened(cov_lobe, cov) < 5e-2, (lb.alpha_u, lb.alpha_v, lb.orientation_deg)


@pytest.mark.parametrize("s_mode", [
    "measured_rms",
    pytest.param("measured", marks=pytest.mark.xfail(
        strict=True, reason="the anisotropic Jacobian diag(κ∥, κ⊥) in the plane of incidence "
        "tilts the arc by 2.3–4.8° toward it"))])
@pytest.mark.parametrize("theta,phi", [(57, 11.25), (75, 11.25), (60, 30), (60, 60)])
def test07_a_stack_smooth_along_y_keeps_its_exit_lobe_on_x(s_mode, theta, phi):
    """A rough-along-x coat over a mirror, both smooth along y: every facet normal has
    m_y = 0, so each crossing and reflection keeps the direction's y momentum (Snell) and
    the exit lobe is the line wo_y = −wi_y of the projected disc, its long axis along x
    whatever the incident azimuth (docs/accuracy.md "The spread's Jacobian").  The
    reported outside lobe (the disc covariance of f_deeper·cos, test06) lies on x
    within 1°."""
    m = Material.from_dict({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": [0.5, 0.001]},
        {"type": "conductor", "ior": "Au", "alpha": [0.001, 0.001]}]}, name="smooth_y")
    t, p = np.radians(theta), np.radians(phi)
    w = np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])
    lobe = brdfgen.lobes(m, w, options=ModelOptions(s_mode=s_mode))[1]
    axis = (lobe.orientation_deg + 90.0) % 180.0 - 90.0
    assert lobe.alpha_u > 10 * lobe.alpha_v
    assert abs(axis) < 1.0, (axis, lobe.disc_covariance)
