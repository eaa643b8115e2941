"""kernels/lut_quadrature.h against its twin brdfgen/reference/lut_quadrature.py, and the
geometry the breakpoints claim (each root is where its kink is)."""

import numpy as np
import pytest

from brdfgen.cl.device_call import call_device
from brdfgen.reference import lut_quadrature as Q
from brdfgen.reference.frame import refract

KINDS = [Q.LUT_KIND_ALBEDO, Q.LUT_KIND_DFG, Q.LUT_KIND_FGD, Q.LUT_KIND_DIELECTRIC,
         Q.LUT_KIND_TIR]
HDR = ["lut_quadrature.h"]


def _tol(precision):
    return 1e-12 if precision == "float64" else 3e-5


def _cells(rng, n, mu_min=0.0, alpha_min=0.0):
    """μ, α, η, κ, a (= sinθi cos φ), sin φ with the corners included."""
    mu = np.concatenate([[0.0, 1.0, 1e-4, 0.5], rng.random(n - 4) ** 2])
    alpha = np.concatenate([[0.3, 0.2, 1e-3, 1.0], 10 ** rng.uniform(-3, 0, n - 4)])
    mu, alpha = np.maximum(mu, mu_min), np.maximum(alpha, alpha_min)
    eta = np.where(rng.random(n) < 0.6, rng.uniform(0.2, 1.0, n), rng.uniform(1.0, 3.0, n))
    kappa = np.where(rng.random(n) < 0.7, 0.0, rng.uniform(0.0, 5.0, n))
    phi = rng.uniform(0.0, np.pi, n)
    a = np.sqrt(1 - mu * mu) * np.cos(phi)
    return mu, alpha, eta, kappa, a, np.sin(phi)


def test01_scalar_functions(runtime, precision, rng):
    mu, alpha, eta, kappa, a, sphi = _cells(rng, 3000)
    num, den = rng.random(3000) * 3, rng.random(3000) * 2
    den[:10] = 0.0
    z = mu * rng.uniform(1, 30, 3000)
    ins = dict(mu=mu, al=alpha, eta=eta, a=a, sp=sphi, num=num, den=den, z=z, p=rng.random(3000))
    body = """
        cc = lut_critical_cos(eta);
        hat = lut_half_angle_tan(num, den, al);
        az = lut_azimuth_tan(p);
        tr = lut_reflection_horizon_t(mu, a, al);
        tf = lut_facing_t(mu, a, al);
        tg = lut_grazing_layer_t(mu, a, al, z);
        lut_tir_t(mu, a, al, lut_critical_cos(eta), &t1, &t2);
        lut_refraction_horizon_t(mu, a, sp, al, eta, &r1, &r2);
        wi = lut_incident(mu);
    """
    outs = {k: "real" for k in ("cc", "hat", "az", "tr", "tf", "tg", "t1", "t2", "r1", "r2")}
    outs["wi"] = "real3"
    got = call_device(runtime, HDR, body, ins, outs, precision)
    t1, t2 = Q.lut_tir_t(mu, a, alpha, Q.lut_critical_cos(eta))
    r1, r2 = Q.lut_refraction_horizon_t(mu, a, sphi, alpha, eta)
    want = dict(cc=Q.lut_critical_cos(eta), hat=Q.lut_half_angle_tan(num, den, alpha),
                az=Q.lut_azimuth_tan(ins["p"]), tr=Q.lut_reflection_horizon_t(mu, a, alpha),
                tf=Q.lut_facing_t(mu, a, alpha), tg=Q.lut_grazing_layer_t(mu, a, alpha, z),
                t1=t1, t2=t2, r1=r1, r2=r2, wi=Q.lut_incident(mu))
    for k, v in want.items():
        # root positions are ill-conditioned where two roots merge: compare in t
        np.testing.assert_allclose(got[k], v, rtol=0, atol=_tol(precision) * 30, err_msg=k)


def test01b_root_and_sort_match_twin(runtime, precision, rng):
    """lut_root_t (a root as t where it is >= 0) and lut_sort (in place, ascending)."""
    n = 3000
    num, den = rng.normal(size=n), rng.normal(size=n)
    num[:5], den[5:10] = 0.0, 0.0
    alpha = 10 ** rng.uniform(-3, 0, n)
    vals = rng.random((n, 6))
    body = ("t = lut_root_t(num, den, al); real b[6]; "
            "for (int j = 0; j < 6; ++j) b[j] = v[j]; lut_sort(b, 6); "
            "for (int j = 0; j < 6; ++j) s[j] = b[j];")
    got = call_device(runtime, HDR, body, dict(num=num, den=den, al=alpha),
                      {"t": "real", "s": "real[6]"}, precision, rows={"v": vals})
    np.testing.assert_allclose(got["t"], Q.lut_root_t(num, den, alpha), rtol=0,
                               atol=_tol(precision))
    np.testing.assert_array_equal(got["s"], Q.lut_sort(vals.astype(precision)))


def test02_nodes_and_weights(runtime, precision, rng):
    n = 2000
    mu, alpha, _, _, _, _ = _cells(rng, n)
    u, t = rng.random(n), rng.random(n)
    quarter = (rng.random(n) < 0.5).astype(np.float64)
    body = """
        dphi = lut_azimuth_node(u, (int)quarter, &cphi, &sphi);
        dpsi = lut_radial_node(t, &spsi, &cpsi);
        h = lut_half_vector(al, spsi, cpsi, cphi, sphi);
        geo = lut_geometric_weight(mu, al, spsi, cpsi, cphi);
        tir = lut_uses_tir(kind, eta, kappa);
    """
    kind = rng.integers(0, 5, n).astype(np.float64)
    eta, kappa = rng.uniform(0.3, 2, n), np.where(rng.random(n) < 0.5, 0.0, 1.0)
    outs = {k: "real" for k in ("dphi", "cphi", "sphi", "dpsi", "spsi", "cpsi", "geo")}
    outs.update(h="real3", tir="int")
    body = body.replace("lut_uses_tir(kind,", "lut_uses_tir((int)kind,")
    got = call_device(runtime, HDR, body, dict(u=u, quarter=quarter, t=t, al=alpha, mu=mu,
                                               kind=kind, eta=eta, kappa=kappa), outs, precision)
    cphi, sphi, dphi = Q.lut_azimuth_node(u, quarter)
    spsi, cpsi, dpsi = Q.lut_radial_node(t)
    want = dict(dphi=dphi, cphi=cphi, sphi=sphi, dpsi=dpsi, spsi=spsi, cpsi=cpsi,
                h=Q.lut_half_vector(alpha, spsi, cpsi, cphi, sphi),
                geo=Q.lut_geometric_weight(mu, alpha, spsi, cpsi, cphi),
                tir=np.array([Q.lut_uses_tir(int(k), e, c) for k, e, c in zip(kind, eta, kappa)]))
    for k, v in want.items():
        np.testing.assert_allclose(got[k], v, rtol=0, atol=_tol(precision), err_msg=k)
    # the node really has tan θh = α tan ψ and azimuth φ, and is a unit vector
    h = want["h"]
    np.testing.assert_allclose(np.linalg.norm(h, axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.hypot(h[:, 0], h[:, 1]) * cpsi, alpha * spsi * h[:, 2],
                               atol=1e-14)


@pytest.mark.parametrize("kind", KINDS)
def test03_breakpoint_arrays(runtime, precision, rng, kind):
    mu, alpha, eta, kappa, a, sphi = _cells(rng, 1500)
    if kind != Q.LUT_KIND_FGD:
        kappa = np.zeros_like(kappa)
    n_phi, n_psi = Q.LUT_PHI_BREAKS + 2, Q.LUT_PSI_BREAKS + 2
    body = (f"real e[{n_phi}]; lut_azimuth_breaks({kind}, mu, eta, kappa, e);"
            + "".join(f"u{i} = e[{i}];" for i in range(n_phi))
            + f"real f[{n_psi}]; lut_radial_breaks({kind}, mu, al, eta, kappa, a, sp, f);"
            + "".join(f"t{i} = f[{i}];" for i in range(n_psi)))
    outs = {f"u{i}": "real" for i in range(n_phi)} | {f"t{i}": "real" for i in range(n_psi)}
    got = call_device(runtime, HDR, body, dict(mu=mu, eta=eta, kappa=kappa, al=alpha, a=a,
                                               sp=sphi), outs, precision)
    ue = Q.lut_azimuth_breaks(kind, mu, eta, kappa)
    te = Q.lut_radial_breaks(kind, mu, alpha, eta, kappa, a, sphi)
    gu = np.stack([got[f"u{i}"] for i in range(n_phi)], -1)
    gt = np.stack([got[f"t{i}"] for i in range(n_psi)], -1)
    tol = 1e-9 if precision == "float64" else 1e-3   # merging roots are ill-conditioned
    np.testing.assert_allclose(gu, ue, rtol=0, atol=tol)
    np.testing.assert_allclose(gt, te, rtol=0, atol=tol)
    for e in (ue, te, gu, gt):
        assert np.all(np.diff(e, axis=-1) >= 0.0) and np.all(e >= 0.0) and np.all(e <= 1.0)


def _h_at(mu, alpha, a, sphi, t):
    """Normal at tan(ψ/2) = t on the ray with sinθi cos φ = a."""
    s = np.sqrt(1 - mu * mu)
    # at μ = 1 the ray's azimuth is not in a: take the one of sin φ
    cphi = np.where(s > 0, a / np.where(s > 0, s, 1.0), np.sqrt(1.0 - sphi * sphi))
    sp, cp, _ = Q.lut_radial_node(t)
    return Q.lut_half_vector(alpha, sp, cp, cphi, sphi)


def test04_roots_are_where_the_kinks_are(rng):
    """Reflection horizon: wr.z = 0; grazing layer: wr.z = z; TIR roots: wi·h = cos θc;
    refraction-horizon roots: wt.z = 0, or a spurious root (the horizontal w with
    h ∝ wi + η w lies on the facet's own side, so it is no refraction: only an extra piece)."""
    mu, alpha, eta, _, a, sphi = _cells(rng, 4000, 1e-3, 1e-3)
    wi = Q.lut_incident(mu)

    def reflected(t):
        h = _h_at(mu, alpha, a, sphi, t)
        c = np.sum(wi * h, -1)
        return h, c, 2 * c[:, None] * h - wi

    t = Q.lut_reflection_horizon_t(mu, a, alpha)
    ok = t < 1.0 - 1e-6
    assert np.max(np.abs(reflected(t)[2][ok, 2])) < 1e-9
    z = mu * 5.0
    t = Q.lut_grazing_layer_t(mu, a, alpha, z)
    ok = (t > 0.0) & (t < 1.0 - 1e-6)
    np.testing.assert_allclose(reflected(t)[2][ok, 2], z[ok], atol=1e-9)
    cc = Q.lut_critical_cos(eta)
    for t in Q.lut_tir_t(mu, a, alpha, cc):
        h, c, _ = reflected(t)
        ok = (t > 0.0) & (t < 1.0 - 1e-6) & (eta < 1.0) & (c > 0.0)
        assert ok.sum() > 100
        np.testing.assert_allclose(np.abs(c[ok]), cc[ok], atol=1e-9)
    genuine = 0
    for t in Q.lut_refraction_horizon_t(mu, a, sphi, alpha, eta):
        h, c, _ = reflected(t)
        good, wt = refract(wi, h, eta)
        ok = (t > 0.0) & (t < 0.95) & (c > 0.0)       # (θh near 90° is ill-conditioned here)
        w = (mu / h[:, 2])[:, None] * h - wi          # h scaled to z = μ, minus wi: η w
        real = ok & good & (np.abs(wt[:, 2]) < 1e-8)
        spurious = ok & (np.sum(w * h, -1) > 0.0)
        np.testing.assert_allclose(np.linalg.norm(w[ok], axis=-1), eta[ok], atol=1e-9)
        assert np.all(real | spurious | ~ok)
        genuine += real.sum()
    assert genuine > 100


@pytest.mark.parametrize("kind", [Q.LUT_KIND_FGD, Q.LUT_KIND_DIELECTRIC, Q.LUT_KIND_TIR])
def test04b_every_kink_is_a_break(rng, kind):
    """Scanning rays finely: every sign change of wr.z, wt.z and wi·h − cos θc inside the
    integration range lies at one of the ray's breakpoints."""
    n, m = 300, 4001
    mu, alpha, eta, _, a, sphi = _cells(rng, n, 1e-2, 1e-2)
    eta = np.minimum(eta, 0.95)
    kappa = np.zeros(n)
    edges = Q.lut_radial_breaks(kind, mu, alpha, eta, kappa, a, sphi)
    t = np.linspace(0.0, 1.0, m)[1:-1]
    wi = Q.lut_incident(mu)[:, None, :]
    h = _h_at(mu[:, None], alpha[:, None], a[:, None], sphi[:, None], t[None, :])
    c = np.sum(wi * h, -1)
    good, wt = refract(np.broadcast_to(wi, h.shape), h, eta[:, None])
    wr_z = (2 * c[..., None] * h - wi)[..., 2]
    kinks = [np.sign(c - Q.lut_critical_cos(eta)[:, None])]
    if kind != Q.LUT_KIND_TIR:
        kinks.append(np.sign(wr_z))
    if kind == Q.LUT_KIND_DIELECTRIC:
        kinks.append(np.where(good, np.sign(wt[..., 2]), 0.0))
    step = t[1] - t[0]
    missed = 0
    for sign in kinks:
        change = (sign[:, 1:] * sign[:, :-1] < 0) & (t[None, 1:] < edges[:, -1:]) & (c[:, 1:] > 0)
        for i, j in zip(*np.nonzero(change)):
            if np.min(np.abs(edges[i] - t[j])) > 2 * step:
                missed += 1
    assert missed == 0


def test05_rule_integrates_polynomials():
    """The smoothstep-composed Gauss rule of order n is exact for low degrees."""
    x, w = Q.lut_rule(12)
    assert np.all(w > 0) and np.all((x > 0) & (x < 1))
    for k in range(6):
        assert abs(np.sum(w * x ** k) - 1.0 / (k + 1)) < 1e-14
