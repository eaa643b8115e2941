"""Frame helpers: kernel vs twin, and the identities they promise."""

import numpy as np

from brdfgen.cl.device_call import call_device
from brdfgen.reference import frame
from conftest import random_directions


def test01_kernel_matches_twin(runtime, precision, rng):
    n = 20000
    w = random_directions(rng, n, lower=True)
    v = random_directions(rng, n)
    m = random_directions(rng, n, grazing_fraction=0)
    phi = rng.uniform(-np.pi, np.pi, n)
    eta = 10.0 ** rng.uniform(-0.6, 0.6, n)
    x = {k: a.astype(precision).astype(np.float64) for k, a in
         dict(w=w, v=v, m=m, cp=np.cos(phi), sp=np.sin(phi), eta=eta).items()}
    out = call_device(
        runtime, ["frame.h"],
        "tl = to_layer_frame(w, cp, sp); fl = from_layer_frame(tl, cp, sp);"
        "r = reflect(v, m); h = half_vector(w, v); real3 t; ok = refract(v, m, eta, &t); wt = t;",
        x, {"tl": "real3", "fl": "real3", "r": "real3", "h": "real3", "ok": "int",
            "wt": "real3"}, precision)
    atol = 2e-6 if precision == "float32" else 1e-14
    np.testing.assert_allclose(out["tl"], frame.to_layer_frame(x["w"], x["cp"], x["sp"]), atol=atol)
    np.testing.assert_allclose(out["fl"], x["w"], atol=2 * atol)
    np.testing.assert_allclose(out["r"], frame.reflect(x["v"], x["m"]), atol=2 * atol)
    # the half vector of nearly opposite pairs is ill-conditioned; compare the rest
    good = np.linalg.norm(x["w"] + x["v"], axis=1) > 1e-2
    np.testing.assert_allclose(out["h"][good], frame.half_vector(x["w"], x["v"])[good],
                               atol=1e-3 if precision == "float32" else 1e-12)
    ok, wt = frame.refract(x["v"], x["m"], x["eta"])
    same = out["ok"].astype(bool) == ok
    assert same.mean() > 0.999     # disagreements only at the critical angle itself
    sel = same & ok
    np.testing.assert_allclose(out["wt"][sel], wt[sel], atol=1e-3 if precision == "float32"
                               else 1e-10)


def test02_identities(rng):
    w = random_directions(rng, 5000)
    m = random_directions(rng, 5000, grazing_fraction=0)
    r = frame.reflect(w, m)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(frame.half_vector(w, r), np.where(
        (m[:, 2] < 0)[:, None], -m, m), atol=1e-6)
    eta = 1.5
    ok, t = frame.refract(w, m, eta)
    assert ok.all()
    # Snell: η sin θt = sin θi about m
    sin_i = np.sqrt(1 - np.sum(w * m, -1) ** 2)
    sin_t = np.sqrt(1 - np.sum(t * m, -1) ** 2)
    np.testing.assert_allclose(eta * sin_t, sin_i, atol=1e-9)
    assert np.all(np.sum(t * m, -1) < 0)
