"""kernels/refracted_rows.h (the refracted lobes over a Rusinkiewicz row, vectorised along
it) against its twin brdfgen/reference/refracted_rows.py, the twin against the per-cell
twin (refracted.refracted_brdf), and the row kernel against the per-cell kernel
(bake_table / material_brdf) over whole tables."""

import math

import numpy as np
import pytest

from brdfgen import Material
from brdfgen.cl.device_call import call_device
from brdfgen.lut import model_luts
from brdfgen.options import ModelOptions
from brdfgen.reference import eval_brdf as EB
from brdfgen.reference import refracted_rows as rr
from brdfgen.reference.refracted_rows import REFR_ROW_BLOCK
from brdfgen.reference import table_rows as tr
from brdfgen.reference.covariance import cov_principal
from brdfgen.reference.energy_cap import energy_cap
from brdfgen.reference.layer_layout import MAX_INTERFACES, layer_eta, layer_k
from brdfgen.reference.microfacet_interface import interface_fresnel_rgb
from brdfgen.reference.refracted import REFR_CAP_DEEP, REFR_CAP_PHI, REFR_MS_SIZE, \
    refracted_brdf, refracted_cap
from brdfgen.reference.table_param import half_diff_cs_to_directions, table_value
from brdfgen.refracted import refracted_cap_binds, refracted_tables, refracted_tile_records
from brdfgen.tables import table_spec
from brdfgen.tables.kernel import TableKernel, table_evaluation

THREE = Material.from_toml("examples/scene.toml", "double_coated_brushed_gold")
COATED = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.08, 0.03], "rotation_deg": -20},
    {"type": "medium", "thickness": 0.4, "sigma_a": [0.3, 0.6, 1.2]},
    {"type": "dielectric", "ior": 1.8, "alpha": 0.15},
    {"type": "conductor", "ior": "Cu", "alpha": [0.4, 0.1], "rotation_deg": 50}]}, "coated")
ISO_COATED = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.45, "alpha": 0.05},
    {"type": "dielectric", "ior": 1.7, "alpha": 0.3}]}, "iso_coated_glass")
NOTRAP = ModelOptions(trapped="none")


def _tables(material, options):
    cache, ms = refracted_tables(material, options, model_luts(options, material))
    return cache, cache.shape[0], ms


def _tile_tables(material, options):
    """(tile records, direction-cache nodes, ms): what the tile functions read."""
    cache, n_nodes, ms = _tables(material, options)
    return refracted_tile_records(cache, ms), n_nodes, ms


def test00_tile_min_max_clamp_are_fmin_fmax(runtime, precision, rng):
    """tile_min / tile_max / tile_clamp01 (selects) give fmin / fmax / clip on ordered
    operands, infinities and signed values included, and the second operand (0 for the
    clamp) where the first is NaN, as fmin / fmax do; the twins agree to the bit."""
    a = np.concatenate([rng.normal(size=5000) * 3, [np.nan, np.inf, -np.inf, 0.0, 1.0, 2.0]])
    b = np.concatenate([rng.normal(size=5000) * 3, [0.5, 1.0, 0.0, 1.0, 1.0, np.inf]])
    out = call_device(runtime, ["refracted_rows.h"],
                      "lo = tile_min(a, b); hi = tile_max(a, b); c = tile_clamp01(a);",
                      dict(a=a, b=b), {"lo": "real", "hi": "real", "c": "real"}, precision)
    a, b = (np.asarray(v, np.dtype(precision)) for v in (a, b))
    np.testing.assert_array_equal(out["lo"], np.fmin(a, b))
    np.testing.assert_array_equal(out["hi"], np.fmax(a, b))
    np.testing.assert_array_equal(out["c"], np.nan_to_num(np.clip(a, 0.0, 1.0), nan=0.0))
    np.testing.assert_array_equal(out["lo"], rr.tile_min(a, b))
    np.testing.assert_array_equal(out["hi"], rr.tile_max(a, b))
    np.testing.assert_array_equal(out["c"], rr.tile_clamp01(a))


def test01_row_atan2_kernel_is_atan2(runtime, precision, rng):
    """The float32 polynomial atan2 within 2.5e-7 rad of atan2 on every quadrant, axes and
    the origin included; float64 is the builtin."""
    x, y = rng.normal(size=(2, 20000))
    x[:8], y[:8] = [0, 0, 1, -1, 0, 0, 1e-30, -1], [0, 1, 0, 0, -1, 1e-30, 0, -1e-30]
    out = call_device(runtime, ["refracted_rows.h"], "a = row_atan2(y, x);", dict(x=x, y=y),
                      {"a": "real"}, precision)
    tol = 2.5e-7 if precision == "float32" else 1e-15
    want = rr.row_atan2(np.asarray(y, np.dtype(precision)), np.asarray(x, np.dtype(precision)))
    assert np.max(np.abs(out["a"] - want)) <= tol * math.pi


def test01b_vexp_vlog_are_exp_and_log(runtime, precision, rng):
    """brdfgen_real.h's vexp / vlog (Cephes' expf / logf in float32, the builtins in float64)
    within 3e-7 relative of exp and log over the arguments the row kernel gives them:
    logs of normal numbers in (0, 1], exps of (−87.3, 0]; in float32 vexp is 0 below −87.34
    (where expf is subnormal)."""
    x = np.concatenate([10.0 ** rng.uniform(-37, 0, 20000), [1.0, 0.5, 0.70710677]])
    t = np.concatenate([rng.uniform(-87.3, 0, 20000), [0.0, -1e-8, -100.0]])
    out = call_device(runtime, ["refracted_rows.h"], "l = vlog(x); e = vexp(t);",
                      dict(x=x, t=t), {"l": "real", "e": "real"}, precision)
    dt = np.dtype(precision)
    x, t = x.astype(dt).astype(np.float64), t.astype(dt).astype(np.float64)
    tol = 3e-7 if precision == "float32" else 1e-15
    want_l = np.log(x)
    assert np.all(np.abs(out["l"] - want_l) <= tol * np.maximum(np.abs(want_l), 1.0))
    want_e = np.exp(t)
    if precision == "float32":
        assert out["e"][-1] == 0.0
    assert np.all(np.abs(out["e"] - want_e)[:-1] <= tol * want_e[:-1])


def test01b2_pows_are_powers(runtime, precision, rng):
    """pow055_v and pow_inv11_v (float32: the exponent's 2^(p e) and y^p on [1, 2] by
    polynomials, pow2_exponent_v) within 3e-7 relative of x^0.55 and x^(1/1.1) over the
    normal numbers in (0, 1] they are given (powers of two, 1 and the float32 normal
    minimum included); pow2_exponent_v's 2^(p e) y^p is x^p.  float64 (exp and log):
    1e-13."""
    x = np.concatenate([10.0 ** rng.uniform(-37.9, 0, 20000), rng.uniform(0.5, 1.0, 5000),
                        2.0 ** -np.arange(126.0), [1.0, 0.99999994, 1.1754944e-38]])
    out = call_device(runtime, ["refracted_rows.h"],
                      "a = pow055_v(x); b = pow_inv11_v(x);"
                      " s = pow2_exponent_v(x, R(0.5500030517578125), R(-3.0517578125e-6), &y);",
                      dict(x=x), {k: "real" for k in ("a", "b", "s", "y")}, precision)
    x = x.astype(np.dtype(precision)).astype(np.float64)
    tol = 3e-7 if precision == "float32" else 1e-13
    for got, want in ((out["a"], rr.pow055_v(x)), (out["b"], rr.pow_inv11_v(x))):
        assert np.all(np.abs(got / want - 1.0) <= tol), np.max(np.abs(got / want - 1.0))
    s, y = rr.pow2_exponent_v(x, 0.5500030517578125, -3.0517578125e-6)
    np.testing.assert_array_equal(out["y"], y)
    assert np.all(np.abs(out["s"] / s - 1.0) <= tol)
    np.testing.assert_allclose(s * y ** 0.55, x ** 0.55, rtol=1e-14)


def test01c_roughness2_to_variance_is_h_of_the_root(runtime, precision, rng):
    """roughness2_to_variance_v(λ) (λ^0.55 by vexp/vlog, no square root) is h(√λ) of
    covariance.h's roughness_to_variance within float32 rounding, 0 at λ ≤ 0 and clamped
    at α = H_ALPHA_MAX above it."""
    lam = np.concatenate([10.0 ** rng.uniform(-12, 0, 5000), [0.0, -1e-3, 0.9998, 1.5]])
    out = call_device(runtime, ["refracted_rows.h"],
                      "v = roughness2_to_variance_v(l); w = roughness_to_variance(sqrt(l));",
                      dict(l=np.maximum(lam, 0.0)), {"v": "real", "w": "real"}, precision)
    lam_dt = np.maximum(lam, 0.0).astype(np.dtype(precision)).astype(np.float64)
    want = rr.roughness2_to_variance_v(lam_dt)
    tol = 2e-6 if precision == "float32" else 1e-13
    # h grows like 1 / (1 − α^1.1) near α = 1: relative to h·(1 + h) (the condition number)
    scale = want * (1.0 + want)
    assert np.all(np.abs(out["v"] - want) <= tol * np.maximum(scale, 1e-30)), \
        np.max(np.abs(out["v"] - want) / np.maximum(scale, 1e-30))
    assert np.all(np.abs(out["v"] - out["w"]) <= 2 * tol * np.maximum(scale, 1e-30))
    assert out["v"][-4] == 0.0 and out["v"][-3] == 0.0


def test01d_trapped_roughness_from_the_lobes(runtime, precision, rng):
    """roughness_ratio_root (float32: a degree-7 polynomial) within 2e-7 relative of
    y^(1/1.1) on [1, 2], ends included; variance_to_roughness_twice_v's α(v) and α(2v)
    (the second from the first and that ratio) within rounding (3e-7 |log x| relative, x =
    v / (1 + v): what exp(log x / 1.1) carries) of variance_to_roughness of v and 2v, from
    1e-12 to 1e3 and at 0."""
    y = np.concatenate([rng.uniform(1.0, 2.0, 20000), [1.0, 2.0, 1.5]])
    v = np.concatenate([10.0 ** rng.uniform(-12, 3, 20000), [0.0, 1e-30, 1.0]])
    out = call_device(runtime, ["refracted_rows.h"],
                      "r = roughness_ratio_root(y);"
                      " variance_to_roughness_twice_v(v, &a, &a2);"
                      " w = variance_to_roughness(v); w2 = variance_to_roughness(2 * v);",
                      dict(y=y, v=v), {k: "real" for k in ("r", "a", "a2", "w", "w2")},
                      precision)
    dt = np.dtype(precision)
    y, v = y.astype(dt).astype(np.float64), v.astype(dt).astype(np.float64)
    tol = 2e-7 if precision == "float32" else 1e-15
    assert np.all(np.abs(out["r"] / rr.roughness_ratio_root(y) - 1.0) <= tol)
    want, want2 = rr.variance_to_roughness_twice_v(v)
    # exp(log(x) / 1.1) carries log x's rounding: relative error ~ ε |log x| (both kernels)
    cond = np.maximum(1.0, np.abs(np.log(np.maximum(v / (1.0 + v), 1e-300))))
    tol = 3e-7 if precision == "float32" else 1e-15
    for got, w, dev in ((out["a"], want, out["w"]), (out["a2"], want2, out["w2"])):
        assert np.all(np.abs(got - w) <= tol * cond * w)
        assert np.all(np.abs(got - dev) <= 2 * tol * cond * w)
    assert out["a"][-3] == 0.0 and out["a2"][-3] == 0.0


def test01e_merged_divisions_dg_is_microfacet_dg(runtime, precision, rng):
    """refracted_ggx_dg_xyz (D G2 / (4 cos cos) over two divisions) against the twin
    (microfacet_reflection_dg_xyz in float64): float64 to 1e-12, float32 no further from it
    than microfacet_interface.h's microfacet_reflection_dg_xyz in float32; α from
    REFR_ALPHA_MIN to REFR_ALPHA_MAX, anisotropic and turned, directions down to grazing
    and below the horizon (0 there)."""
    n = 20000
    w = rng.normal(size=(2, n, 3))
    w[:, :, 2] = np.abs(w[:, :, 2])
    w[:, :200, 2] *= 1e-3
    w[0, -50:, 2] *= -1.0
    w /= np.linalg.norm(w, axis=-1, keepdims=True)
    h = w[0] + w[1]
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    au, av = 10.0 ** rng.uniform(np.log10(rr.REFR_ALPHA_MIN), 0, (2, n))
    psi = rng.uniform(0, 2 * math.pi, n)
    args = dict(xi=w[0, :, 0], yi=w[0, :, 1], zi=w[0, :, 2], xo=w[1, :, 0], yo=w[1, :, 1],
                zo=w[1, :, 2], hx=h[:, 0], hy=h[:, 1], hz=h[:, 2], au=au, av=av,
                c=np.cos(psi), s=np.sin(psi))
    call = "(xi, yi, zi, xo, yo, zo, hx, hy, hz, au, av, c, s)"
    body = f"d = refracted_ggx_dg_xyz{call}; m = microfacet_reflection_dg_xyz{call};"
    out = call_device(runtime, ["refracted_rows.h"], body, args, {"d": "real", "m": "real"},
                      precision)
    assert np.all(out["d"][-50:] == 0.0) and np.all(out["d"][:-50] > 0.0)
    dt = np.dtype(precision)
    want = rr.refracted_ggx_dg_xyz(*(np.asarray(v, dt).astype(np.float64)
                                     for v in args.values()))
    if precision == "float64":
        np.testing.assert_allclose(out["d"], want, rtol=1e-12, atol=0.0)
        return
    # float32: no further from the float64 value than microfacet_reflection_dg_xyz is (its
    # error at α ~ 1e-4 is the inputs' rounding amplified by h/α, up to 7e-5), within 2×
    err_d, err_m = np.abs(out["d"] - want), np.abs(out["m"] - want)
    assert np.all(err_d <= 2.0 * err_m + 1e-6 * want)


@pytest.mark.parametrize("material", [THREE, COATED], ids=lambda m: m.name)
def test01f_tile_records_are_the_tables_interpolated(runtime, precision, material, rng):
    """The tile records (brdfgen.refracted.refracted_tile_records) read through
    refracted_tile_record_entry / refracted_tile_ms_entry, on the device and in the twin,
    give every entry the tile code reads as the direction cache and the weight table
    interpolate it (refracted.refracted_record, refracted_ms_weight): slot k's t, p, iso,
    slot k − 1's q, κ∥, κ⊥, slot k's weights b, a; at random cosines, the nodes, the ends
    and beyond them (clamped).  float64 to 1e-14, float32 to float32 rounding (4e-7 of the
    field's largest value); slot 0 has no crossing above it (0)."""
    from brdfgen.reference.refracted import REFR_ISO, REFR_KPAR, REFR_KPERP, REFR_P, REFR_Q, \
        REFR_T, refracted_ms_weight, refracted_record
    options = ModelOptions()
    cache, n_nodes, ms = _tables(material, options)
    tile = refracted_tile_records(cache, ms)
    mu = np.concatenate([rng.uniform(0, 1, 200), np.arange(n_nodes) / (n_nodes - 1),
                         np.arange(17) / 16, [0.0, 1.0, -0.5, 1.5]])
    n_slots = len(material.interfaces)
    rec = refracted_record(cache, n_nodes, mu, n_slots)
    want = np.zeros((mu.size, MAX_INTERFACES, rr.REFR_TILE_FIELDS))
    want[:, :, rr.REFR_TILE_T:rr.REFR_TILE_T + 3] = rec[:, :, REFR_T:REFR_T + 3]
    want[:, :, rr.REFR_TILE_P] = rec[:, :, REFR_P]
    want[:, :, rr.REFR_TILE_ISO] = rec[:, :, REFR_ISO]
    for tf, f in ((rr.REFR_TILE_Q, REFR_Q), (rr.REFR_TILE_KPAR, REFR_KPAR),
                  (rr.REFR_TILE_KPERP, REFR_KPERP)):
        want[:, 1:, tf] = rec[:, :-1, f]
    want_w = np.stack([np.concatenate(refracted_ms_weight(ms, mu, k), -1)
                       for k in range(MAX_INTERFACES)], 1)
    body = (f"for (int k = 0; k < {MAX_INTERFACES}; ++k) {{ for (int f = 0; f < {rr.REFR_TILE_FIELDS}; ++f) "
            f"r[k * {rr.REFR_TILE_FIELDS} + f] = refracted_tile_record_entry(tile, {n_nodes}, "
            "mu, k, f); for (int f = 0; f < 6; ++f) w[k * 6 + f] = "
            "refracted_tile_ms_entry(tile, mu, k, f); }")
    out = call_device(runtime, ["refracted_rows.h"], body, dict(mu=mu),
                      {"r": f"real[{MAX_INTERFACES * rr.REFR_TILE_FIELDS}]",
                       "w": f"real[{MAX_INTERFACES * 6}]"}, precision,
                      rows=dict(tile=np.broadcast_to(tile, (mu.size, tile.size))))
    got = out["r"].reshape(want.shape)
    got_w = out["w"].reshape(want_w.shape)
    twin = np.stack([np.stack([rr.refracted_tile_record_entry(tile, n_nodes, mu, k, f)
                               for f in range(rr.REFR_TILE_FIELDS)], -1)
                     for k in range(MAX_INTERFACES)], 1)
    twin_w = np.stack([np.stack([rr.refracted_tile_ms_entry(tile, mu, k, f)
                                 for f in range(6)], -1) for k in range(MAX_INTERFACES)], 1)
    np.testing.assert_allclose(twin, want, rtol=1e-14, atol=1e-14 * np.max(np.abs(want)))
    np.testing.assert_allclose(twin_w, want_w, rtol=1e-14,
                               atol=1e-14 * np.max(np.abs(want_w)))
    assert np.all(got[:, 0, rr.REFR_TILE_Q:] == 0.0)
    tol = 1e-14 if precision == "float64" else 4e-7
    # per slot and field: relative to the largest value the tables hold for it
    scale = np.max(np.abs(want), axis=0, keepdims=True)
    assert np.all(np.abs(got - want) <= tol * scale), np.max(np.abs(got - want) / scale)
    # the weights as uploaded (float32: clipped, brdfgen.model.F32_WEIGHT_MAX)
    scale_w = np.max(np.abs(want_w), axis=0, keepdims=True)
    assert np.all(np.abs(got_w - want_w) <= tol * np.maximum(scale_w, 1e-300))


def test02_scalar_covariance_helpers_match_twins(runtime, precision, rng):
    """cov_principal_abc, cov_principal_axis_abc and spread_to_h_abc (vsqrt, selects) against
    the twins and against
    refracted.h's spread_to_h in the same precision, from isotropic to elongated
    covariances (roughness² up to 0.5: h(α) grows without bound as α → 1, where float32
    rounding of λ is amplified alike in both kernels)."""
    l1, l2 = rng.uniform(1e-6, 0.5, (2, 5000))
    l2[:100] = l1[:100]
    psi = rng.uniform(0, math.pi, 5000)
    a = np.cos(psi) ** 2 * l1 + np.sin(psi) ** 2 * l2
    b = np.cos(psi) * np.sin(psi) * (l1 - l2)
    c = np.sin(psi) ** 2 * l1 + np.cos(psi) ** 2 * l2
    out = call_device(runtime, ["refracted_rows.h"],
                      "cov_principal_abc(a, b, c, &p, &q, &cs, &sn);"
                      "cov_principal_axis_abc(a, b, c, &p2, &q2, &vx, &vy);"
                      "spread_to_h_abc(a, b, c, &ha, &hb, &hc);"
                      "h = spread_to_h((real3)(a, b, c));",
                      dict(a=a, b=b, c=c),
                      {**{k: "real" for k in ("p", "q", "cs", "sn", "ha", "hb", "hc", "p2",
                                              "q2", "vx", "vy")},
                       "h": "real3"}, precision)
    p, q, cs, sn = cov_principal(np.stack([a, b, c], -1))
    tol = 2e-5 if precision == "float32" else 1e-12
    np.testing.assert_allclose(out["p"], p, rtol=tol, atol=tol * 1e-3)
    np.testing.assert_allclose(out["q"], q, rtol=tol, atol=tol * 1e-3)
    assert np.array_equal(out["p2"], out["p"]) and np.array_equal(out["q2"], out["q"])
    ax = rr.cov_principal_axis_abc(a, b, c)
    np.testing.assert_allclose(out["p2"], ax[0], rtol=tol, atol=tol * 1e-3)
    nv = np.hypot(out["vx"], out["vy"])
    axis = nv > 0.0
    assert axis[100:].all()
    np.testing.assert_allclose(out["vx"][axis] / nv[axis], out["cs"][axis], atol=tol)
    np.testing.assert_allclose(out["vy"][axis] / nv[axis], out["sn"][axis], atol=tol)
    elongated = l1 > 1.01 * l2 + 1e-3
    np.testing.assert_allclose(np.abs(out["cs"] * cs + out["sn"] * sn)[elongated], 1.0,
                               atol=tol * 10)
    want = rr.spread_to_h_abc(a, b, c)
    trace = want[0] + want[2]              # the off-diagonal's error scales with the whole
    for i, (got, w) in enumerate(zip((out["ha"], out["hb"], out["hc"]), want)):
        assert np.all(np.abs(got - w) <= 5 * tol * trace), i
        assert np.all(np.abs(got - out["h"][:, i]) <= tol * trace), i


@pytest.mark.parametrize("options", [ModelOptions(), NOTRAP], ids=["defaults", "notrap"])
@pytest.mark.parametrize("material", [THREE, COATED, ISO_COATED], ids=lambda m: m.name)
def test03_twin_rows_are_the_per_cell_model(material, options, rng):
    """The row restatement (top lobe per row, the deeper lobes per cell on scalars, their
    φh-independent part once for a block of rows of one (θh, θd), cells below the surface
    left out) gives what the per-cell twin refracted_brdf gives at the rows' direction
    pairs, for every row of the block."""
    cache, n_nodes, ms = _tables(material, options)
    tile = refracted_tile_records(cache, ms)
    p = material.pack()
    n, n_rows, stride = 40, 5, 47
    pd = (np.arange(n) + 0.5) / n * 2 * math.pi
    cos_pd, sin_pd = np.cos(pd), np.sin(pd)
    for _ in range(6):
        th, td = rng.uniform(0, math.pi / 2, 2)
        ph = rng.uniform(0, 2 * math.pi, n_rows)
        ct, st, cd, sd = math.cos(th), math.sin(th), math.cos(td), math.sin(td)
        cph, sph = np.cos(ph), np.sin(ph)
        top = interface_fresnel_rgb(cd, layer_eta(p[0]), layer_k(p[0]))
        flat = np.zeros((3, n_rows * stride))
        for r in range(n_rows):
            f = tr.row_add_lobe(top, p[0, 7], p[0, 8], p[0, 9], p[0, 10], ct, st, cph[r],
                                sph[r], cd, sd, cos_pd, sin_pd, tr.row_clear(n))
            flat[:, r * stride:r * stride + n] = f
        flat = np.stack(rr.refracted_rows_add_deeper(p, len(p), tile, n_nodes, ms,
                                                     options.bits(), ct, st, cph, sph, n_rows,
                                                     cd, sd, cos_pd, sin_pd, n, stride, *flat))
        for r in range(n_rows):
            wi, wo = half_diff_cs_to_directions(ct, st, cph[r], sph[r], cd, sd, cos_pd, sin_pd)
            want = table_value(refracted_brdf(wi, wo, p, len(p), cache, n_nodes, ms,
                                              options.bits()), wi, wo).T
            got = tr.row_finish(ct, st, cd, sd, cos_pd, flat[:, r * stride:r * stride + n])
            np.testing.assert_array_equal(got < 0, want < 0)
            np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-13)


def _bake(runtime, material, spec, options, precision, evaluation, step=None):
    import pyopencl as cl
    from brdfgen.tables.bake import enqueue_chunk
    tk = TableKernel(runtime, material, spec, options, precision, lobe_cache_nodes=4096,
                     evaluation=evaluation)
    dtype = np.dtype(precision)
    got = np.empty((spec.n_cells, 3))
    if step is None:                                 # chunks that start and end mid-row
        step = 3 * int(spec.logical_sizes()[3]) + 5
    for start in range(0, spec.n_cells, step):
        n = min(step, spec.n_cells - start)
        dev = [cl.Buffer(runtime.context, cl.mem_flags.WRITE_ONLY,
                         tk.capacity(n) * dtype.itemsize) for _ in range(3)]
        host = [np.empty(n, dtype) for _ in range(3)]
        cl.wait_for_events(enqueue_chunk(tk, start, n, dev, host, dtype))
        got[start:start + n] = np.stack(host, -1)
    return tk.evaluation, got


@pytest.mark.parametrize("options", [ModelOptions(), NOTRAP], ids=["defaults", "notrap"])
@pytest.mark.parametrize("material", [THREE, COATED, ISO_COATED], ids=lambda m: m.name)
def test04_row_kernel_is_the_per_cell_kernel(runtime, precision, material, options):
    """bake_table_refracted_rows over whole tables (isotropic and anisotropic, more cells
    per row than one tile, more φh samples than one block of rows, chunks that end mid-row
    and chunks of several blocks) against bake_table's per-cell
    material_brdf: float64 to 1e-11 relative; float32 no further from the float64 per-cell
    table than the float32 per-cell table is, within a factor 2 (measured on the
    three-interface stack: 8e-5 relative at the sharpest specular cells, both paths)."""
    res = (6, 7, 41) if material.is_isotropic else (5, REFR_ROW_BLOCK + 3, 4, 41)
    spec = table_spec(material, res, options=options, verify=False)
    assert table_evaluation(material, spec, options, 4096) == "rows"
    ev, rows = _bake(runtime, material, spec, options, precision, "auto")
    assert ev == "rows"
    # chunks of about 2.5 blocks of rows that start and end mid-row: the same cells
    _, big = _bake(runtime, material, spec, options, precision, "auto",
                   step=int(2.5 * REFR_ROW_BLOCK * np.prod(res[2:])) + 7)
    np.testing.assert_array_equal(big, rows)
    _, cells = _bake(runtime, material, spec, options, precision, "cells")
    np.testing.assert_array_equal(rows < 0, cells < 0)
    ok = cells >= 0
    assert np.any(rows[ok] > 0)
    if precision == "float64":
        np.testing.assert_allclose(rows[ok], cells[ok], rtol=1e-11, atol=1e-13 * cells.max())
        return
    _, ref = _bake(runtime, material, spec, options, "float64", "cells")
    big = ok & (ref > 1e-6 * ref.max())
    err_rows = np.max(np.abs(rows - ref)[big] / ref[big])
    err_cells = np.max(np.abs(cells - ref)[big] / ref[big])
    assert err_rows <= 2 * err_cells + 1e-6, (err_rows, err_cells)


def test05_routing(runtime):
    """The defaults' Rusinkiewicz tables take the refracted row kernel; spherical tables
    and lobe_cache_nodes = 0 keep the per-cell path."""
    o = ModelOptions()
    rus = table_spec(THREE, (4, 4, 4, 8), options=o, verify=False)
    sph = table_spec(THREE, (4, 4, 4, 8), options=o, verify=False, parameterization="spherical")
    assert table_evaluation(THREE, rus, o, 4096) == "rows"
    assert table_evaluation(THREE, rus, o, 0) == "cells"
    assert table_evaluation(THREE, sph, o, 4096) == "cells"
    tk = TableKernel(runtime, THREE, rus, o, "float32", lobe_cache_nodes=4096)
    assert tk.kernel.function_name == "bake_table_refracted_rows"


#: The stack whose cap binds at grazing light (tests/test_energy.py test02b: the first slow
#: draw's counterexample, albedo 1.029 before the cap's two bounds).
CAPPED = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.25, "alpha": [0.972, 0.00138]},
    {"type": "dielectric", "ior": 1.195, "alpha": [0.0117, 0.029], "rotation_deg": -173.9},
    {"type": "conductor", "ior": [1.80, 0.05, 0.05], "k": 1.0, "alpha": [0.0126, 0.1]}]},
    "capped")


def _device_cap(runtime, precision, ms, w):
    """refracted_cap_rgb of the tables ms at directions w (n, 3), as (n, 3)."""
    n = len(w)
    out = call_device(runtime, ["refracted_rows.h"],
                      "refracted_cap_rgb(ms, x, y, z, &r, &g, &b);",
                      dict(x=w[:, 0], y=w[:, 1], z=w[:, 2]),
                      {"r": "real", "g": "real", "b": "real"}, precision,
                      rows={"ms": np.broadcast_to(np.asarray(ms, np.float64).ravel(),
                                                  (n, np.asarray(ms).size))})
    return np.stack([out["r"], out["g"], out["b"]], -1)


def test06_row_cap_is_refracted_cap(runtime, precision, rng):
    """refracted_cap_rgb (the row kernel's scalar cap, the three channels) against refracted.h's
    refracted_cap twin on a stack where the cap binds (below 0.99 on three of the 48
    directions or more), grazing directions included, in both precisions."""
    options = ModelOptions()
    _, _, ms = _tables(CAPPED, options)
    n = 48
    u = np.concatenate([rng.uniform(0, 1, n // 2), rng.uniform(0, 0.1, n - n // 2)])
    z = u * u
    phi = rng.uniform(0, 2 * math.pi, n)
    s = np.sqrt(1 - z * z)
    w = np.stack([s * np.cos(phi), s * np.sin(phi), z], -1)
    want = refracted_cap(ms, w)
    assert np.count_nonzero(np.min(want, axis=1) < 0.99) >= 3
    got = _device_cap(runtime, precision, ms, w)
    tol = 2e-5 if precision == "float32" else 1e-12
    np.testing.assert_allclose(got, want, rtol=tol, atol=tol)
    twin = np.stack(rr.refracted_cap_rgb(ms, w[:, 0], w[:, 1], w[:, 2]), -1)
    np.testing.assert_allclose(twin, want, rtol=1e-13)


def test06a_energy_cap_rgb_reads_any_cap_table(runtime, precision, rng):
    """energy_cap_rgb, the scalar cap look-up the refracted lobes (refracted_cap_rgb) and
    the statistical lobes (statistical_cap.h statistical_cap_rgb) share, on the cap table
    alone: equal to energy_cap.h energy_cap's twin, its own twin, and bit for bit to
    refracted_cap_rgb on the tables it follows."""
    _, _, ms = _tables(CAPPED, ModelOptions())
    cap = np.asarray(ms, np.float64).ravel()[rr.REFR_MS_SIZE:]
    n = 256
    u = np.concatenate([rng.uniform(0, 1, n // 2), rng.uniform(0, 0.1, n - n // 2)])
    z, phi = u * u, rng.uniform(0, 2 * math.pi, n)
    s = np.sqrt(1 - z * z)
    w = np.stack([s * np.cos(phi), s * np.sin(phi), z], -1)
    out = call_device(runtime, ["refracted_rows.h"],
                      "energy_cap_rgb(cap, x, y, z, &r, &g, &b);",
                      dict(x=w[:, 0], y=w[:, 1], z=w[:, 2]),
                      {"r": "real", "g": "real", "b": "real"}, precision,
                      rows={"cap": np.broadcast_to(cap, (n, cap.size))})
    got = np.stack([out["r"], out["g"], out["b"]], -1)
    want = energy_cap(cap, w)
    assert np.count_nonzero(np.min(want, axis=1) < 0.99) >= 3
    tol = 2e-5 if precision == "float32" else 1e-12
    np.testing.assert_allclose(got, want, rtol=tol, atol=tol)
    np.testing.assert_array_equal(np.stack(rr.energy_cap_rgb(cap, *w.T), -1), want)
    np.testing.assert_array_equal(got, _device_cap(runtime, precision, ms, w))


@pytest.mark.parametrize("material", [THREE, COATED, ISO_COATED, CAPPED], ids=lambda m: m.name)
def test06b_cap_binds_flag(runtime, precision, material, rng):
    """refracted_cap_binds is False only where the cap is 1: refracted_cap_rgb is exactly 1
    at 4000 directions (uniform in u = sqrt(cos θ), grazing ones included) for the stacks
    it clears, and below 1 somewhere for CAPPED (which it flags); a table with its cap's
    A_deep raised to 1 on one entry is flagged."""
    _, _, ms = _tables(material, ModelOptions())
    n = 4000
    u = np.concatenate([rng.uniform(0, 1, n - 4), [0.0, 1e-4, 1.0, 0.5]])
    z, phi = u * u, rng.uniform(0, 2 * math.pi, n)
    s = np.sqrt(1 - z * z)
    w = np.stack([s * np.cos(phi), s * np.sin(phi), z], -1)
    cap = _device_cap(runtime, precision, ms, w)
    binds = refracted_cap_binds(ms)
    assert binds == (material is CAPPED)
    if binds:
        assert np.min(cap) < 0.99
    else:
        assert np.all(cap == 1.0)
        raised = np.array(ms, np.float64)
        raised[REFR_MS_SIZE + REFR_CAP_DEEP + 3 * REFR_CAP_PHI * 7 + 1] = 1.0
        assert refracted_cap_binds(raised)


@pytest.mark.parametrize("material", [THREE, COATED, ISO_COATED, CAPPED], ids=lambda m: m.name)
def test07_tiled_pair_kernel_is_the_per_pair_kernel(runtime, precision, material, rng):
    """eval_refracted_pairs_tiled_f64 (REFR_ROW_TILE pairs per work item, reading the rows
    itself, through refracted_tile_deeper: what brdfgen.evaluate runs for the refracted
    lobes) against the
    per-pair eval_refracted_pairs (refracted.h) on random pairs, below-horizon ones and a
    count that leaves a partial tile included: float64 to 1e-11, float32 to 1e-5 (floored
    at 1e-3 of the largest value); 0 below the horizon.  The cap flag as brdfgen.evaluate
    passes it (refracted_cap_binds: CAPPED's binds, the others' do not), and with the cap
    evaluated regardless the same values to the last bit where it does not bind; and
    against the twins of its two steps."""
    from brdfgen.cl.launch import run_pairs_kernel
    from brdfgen.model import material_args
    options = ModelOptions()
    args = material_args(material, options, runtime, precision, model_luts(options, material))
    n = 32 * 40 + 7
    wi, wo = (rng.normal(size=(n, 3)) for _ in range(2))
    wi[:n - 50, 2], wo[:n - 50, 2] = np.abs(wi[:n - 50, 2]), np.abs(wo[:n - 50, 2])
    wi, wo = (w / np.linalg.norm(w, axis=1, keepdims=True) for w in (wi, wo))
    want = run_pairs_kernel("eval_brdf.cl", "eval_refracted_pairs", args.kernel_args(), wi,
                            wo, precision)
    binds = refracted_cap_binds(_tables(material, options)[2])
    assert binds == (material is CAPPED)

    def tiled(cap_binds):
        return run_pairs_kernel("eval_brdf.cl", "eval_refracted_pairs_tiled",
                                (*args.kernel_args(), args.tile_records, np.int32(cap_binds)),
                                wi, wo, precision,
                                pairs_per_item=rr.REFR_ROW_TILE, reads_rows=True)
    got = tiled(binds)
    if not binds:
        np.testing.assert_array_equal(tiled(True), got)
    below = (wi[:, 2] <= 0) | (wo[:, 2] <= 0)
    assert below.any() and np.all(got[below] == 0)
    tol = 1e-11 if precision == "float64" else 1e-5
    floor = 1e-3 * np.max(np.abs(want))
    np.testing.assert_allclose(got, want, rtol=tol, atol=tol * floor)
    # the twin of the kernel's body (eval_brdf.tile_refracted_pairs: refracted_tile_deeper
    # and tile_top_lobe) over all pairs as one tile, with the flag as passed
    tile, n_nodes, ms = _tile_tables(material, options)
    p = material.pack()
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    h *= np.where(h[:, 2:] < 0, -1.0, 1.0)
    twin = EB.tile_refracted_pairs(p, len(p), tile, n_nodes, ms, options.bits(), binds, n - 3,
                                   n, *wi.T, *wo.T, *h.T)
    assert twin.shape == (n - 3, 3)
    np.testing.assert_allclose(got[:n - 3], twin, rtol=tol, atol=tol * floor)
