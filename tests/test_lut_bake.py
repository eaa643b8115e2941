"""brdfgen.lut.bake_lut: determinism, agreement with the twin, the spec in the metadata,
and what each switch does to the axes and data."""

import json

import numpy as np
import pytest

import brdfgen.lut.bake as bake
from brdfgen.lut import LUTS, bake_lut
from brdfgen.reference import lut_integrands as I
from brdfgen.reference import lut_quadrature as Q

#: a small resolution per LUT (axis order of the catalogue)
SMALL = {"fgd": (5, 4, 6, 4), "tir": (6, 5, 4), "dfg": (6, 5), "dfg_multiscatter": (6, 5),
         "kulla_conty": (5, 6), "kulla_conty_avg": (5,), "kulla_conty_dielectric": (3, 4, 5),
         "kulla_conty_dielectric_avg": (3, 4), "fgt": (5, 4, 5), "spread": (4, 3, 5)}
#: LUTs computed on the host (brdfgen.lut.bake.HOST_KINDS): no device twin to compare
HOST = {n for n in SMALL if LUTS[n].kind in bake.HOST_KINDS}


def test01_catalogue_is_covered():
    assert set(SMALL) == set(LUTS)


@pytest.mark.parametrize("name", sorted(SMALL))
def test02_rebake_is_bit_identical(runtime, name, monkeypatch):
    """Same spec, same device: the same bits -- also when the cells go to the device in
    other chunks (each cell's sum runs in a fixed order in its own work-item)."""
    a = bake_lut(name, resolution=SMALL[name], samples=6)
    monkeypatch.setattr(bake, "_CHUNK", 7)
    b = bake_lut(name, resolution=SMALL[name], samples=6)
    assert a.data.tobytes() == b.data.tobytes()
    assert json.dumps(a.meta, sort_keys=True) == json.dumps(b.meta, sort_keys=True)


def _twin_channels(name, coords, order):
    """The LUT's channels from the twin, assembled as the catalogue defines them."""
    x, w = Q.lut_rule(order)
    spec = LUTS[name]
    mu, alpha = coords.get("cos_theta"), coords["alpha"]
    eta, kappa = coords.get("eta", 1.5), coords.get("kappa", 0.0)
    kind = bake.KIND_CODES[spec.kind]
    if spec.kind.endswith("_avg"):
        mu_j, w_j = bake._avg_rule()
        eta = np.asarray(eta)[..., None]
        v0, v1 = I.lut_cell_integral(kind, mu_j[None, :], alpha[:, None], eta, 0.0, x, w)
        return [np.sum((v0 + v1).reshape(alpha.size, -1) * w_j, axis=-1)]
    if spec.kind == "fgd":
        c_x, c_w = I.lut_fgd_c_rule()
        pairs, inverse = np.unique(np.stack([mu, alpha], -1), axis=0, return_inverse=True)
        omega = I.lut_fgd_weights(I.lut_cell_moments(pairs[:, 0], pairs[:, 1], x, w), c_x, c_w)
        out = I.lut_fgd_from_weights(omega[inverse.ravel()], c_x, eta, kappa)
        direct = Q.lut_uses_tir(kind, eta, kappa) | ~(alpha > 0)
        out[direct] = I.lut_cell_integral(kind, mu[direct], alpha[direct], eta[direct],
                                          kappa[direct], x, w)[0]
        return [out]
    v0, v1 = I.lut_cell_integral(kind, mu, alpha, eta, kappa, x, w)
    if spec.kind == "dielectric_rt":
        return [v0, v1]
    return {"albedo": [v0], "dfg": [v0, v1], "dfg_multiscatter": [v1, v0 + v1],
            "dielectric": [v0 + v1], "tir": [v0]}[spec.kind]


@pytest.mark.parametrize("name", sorted(set(SMALL) - HOST))
def test03_bake_matches_twin(runtime, precision, name):
    ds = bake_lut(name, resolution=SMALL[name], samples=6, precision=precision,
                  dtype="float64")
    grids = np.meshgrid(*[a.values for a in ds.axes], indexing="ij")
    coords = {a.name: g.ravel() for a, g in zip(ds.axes, grids)}
    want = np.stack(_twin_channels(name, coords, 6), -1).reshape(ds.data.shape)
    tol = np.full(ds.data.shape, 1e-12 if precision == "float64" else 3e-5)
    if name == "fgt" and precision == "float64":
        # the μ = 0 node for η < 1 and α > 0 sits at the critical angle, where 1 − F grows
        # as the square root of the distance to it: next to that edge the last-bit
        # differences of the two float64 evaluations of c = wi·h (the device's and
        # NumPy's) reach about 1e-11 of the integral (float32's 3e-5 covers it)
        tol[0][1:, ds.axes[2].values < 1.0] = 1e-9
    np.testing.assert_array_less(np.abs(ds.data - want), tol)


def test03b_fgt_mu0_node_is_the_limit(runtime, precision):
    """fgt's μ = 0 node holds the limit μ → 0+ (docs/luts.md, fgt): for η < 1 the smooth
    interface totally reflects at the critical angle (R = 1, T = 0) and the rough one is
    continuous there; for η = 1 nothing reflects (R = 0), the smooth interface transmits
    all (T = 1) and the rough one's T tends to (1 + Λ)/(1 + 2Λ) -> 1/2 at grazing light
    (Λ -> ∞); for η > 1 grazing light is reflected whole at α = 0."""
    from brdfgen.lut.bake import run_cells
    from brdfgen.reference.lut_quadrature import LUT_KIND_DIELECTRIC_RT
    ds = bake_lut("fgt", resolution=(5, 4, 5), samples=12, precision=precision,
                  dtype="float64")
    alpha, eta = ds.axes[1].values, ds.axes[2].values
    node = ds.data[0]                                       # (alpha, eta, channel)
    one, below = np.isclose(eta, 1.0), eta < 1.0
    np.testing.assert_array_equal(node[0, below], [[1.0, 0.0]] * int(below.sum()))
    np.testing.assert_array_equal(node[0, one], [[0.0, 1.0]])
    np.testing.assert_array_equal(node[0, ~(below | one), 0], 1.0)
    np.testing.assert_array_equal(node[1:, one, 0], 0.0)
    np.testing.assert_allclose(node[1:, one, 1], 0.5, atol=1e-12 if precision == "float64"
                               else 1e-5)
    # continuity: the node against cells just above it (μ = 1e-7), rough interfaces
    a, e = (g.ravel() for g in np.meshgrid(alpha[1:], eta, indexing="ij"))
    near = np.stack(run_cells(LUT_KIND_DIELECTRIC_RT, np.full(a.size, 1e-7), a, e,
                              np.zeros(a.size), 12, precision), -1).reshape(node[1:].shape)
    np.testing.assert_allclose(node[1:], near, rtol=0, atol=1e-5)


def test04_spec_travels_in_the_metadata(runtime):
    ds = bake_lut("dfg", resolution=(4, 6), samples=5, nov="sqrt", row_order="top_down")
    lut = ds.meta["lut"]
    assert lut["name"] == "dfg" and "Fc = (1 - wo.h)^5" in lut["integrand"]
    assert [a["name"] for a in lut["axes"]] == ["alpha", "cos_theta"]
    alpha, mu = lut["axes"]
    assert (alpha["size"], alpha["warp"], alpha["sampling"], alpha["order"]) == \
        (4, "sqrt", "centers", "descending")
    assert (mu["size"], mu["warp"], mu["range"]) == (6, "sqrt", [0.0, 1.0])
    assert lut["channels"] == ["scale", "bias"] and lut["dtype"] == "float32"
    assert lut["estimator"]["samples"] == 5 and "Gauss-Legendre" in lut["estimator"]["rule"]
    assert lut["switches"]["nov"] == "sqrt" and lut["switches"]["row_order"] == "top_down"
    assert ds.meta["spec_hash"] and ds.meta["device"] and ds.data.dtype == np.float32
    assert [a.name for a in ds.axes] == ["alpha", "cos_theta"] and ds.channels == ("scale", "bias")
    json.dumps(ds.meta)                      # JSON-able as it is


def test05_switches(runtime):
    base = bake_lut("kulla_conty", resolution=(4, 5), dtype="float64")
    a, m = base.axes
    assert (a.warp, a.sampling, m.warp) == ("sqrt", "centers", "linear")
    np.testing.assert_allclose(m.values, (np.arange(5) + 0.5) / 5)
    np.testing.assert_allclose(np.sqrt(a.values), (np.arange(4) + 0.5) / 4)
    nodes = bake_lut("kulla_conty", resolution=(4, 5), sampling="nodes", nov="sqrt",
                     roughness="alpha", dtype="float64")
    a, m = nodes.axes
    np.testing.assert_allclose(a.values, np.linspace(0, 1, 4))
    np.testing.assert_allclose(np.sqrt(m.values), np.linspace(0, 1, 5))
    flipped = bake_lut("kulla_conty", resolution=(4, 5), row_order="top_down", dtype="float64")
    assert flipped.axes[0].values[0] > flipped.axes[0].values[-1]
    np.testing.assert_array_equal(flipped.data, base.data[::-1])
    exiting = bake_lut("kulla_conty_dielectric", resolution=(3, 2, 2), side="exit")
    assert exiting.axes[0].range == (1 / 3, 1.0) and np.all(exiting.axes[0].values < 1.0)
    half = bake_lut("kulla_conty", resolution=(4, 5), dtype="float16")
    assert half.data.dtype == np.float16
    f32 = bake_lut("kulla_conty", resolution=(4, 5), precision="float32", dtype="float64")
    np.testing.assert_allclose(f32.data, base.data, atol=3e-5)
    assert f32.meta["spec_hash"] != base.meta["spec_hash"]


def test06_model_lut_axes(runtime):
    """The FGD/TIR axes are what the layered model's lookups are written for."""
    fgd = bake_lut("fgd", resolution=(3, 3, 36, 3))
    assert [a.name for a in fgd.axes] == ["cos_theta", "alpha", "eta", "kappa"]
    assert fgd.data.dtype == np.float64 and all(a.sampling == "nodes" for a in fgd.axes)
    assert fgd.axes[2].values[25] == pytest.approx(1.0, abs=1e-14)
    tir = bake_lut("tir", resolution=(3, 3, 4))
    assert [a.name for a in tir.axes] == ["cos_theta", "alpha", "eta"]
    assert tir.axes[2].values[-1] == 1.0
