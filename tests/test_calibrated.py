"""The calibrated model (docs/calibrated.md): settings and their errors, determinism and the
on-disk cache, the device path against the twin, reciprocity, energy, the single-interface
limit, tables against brdfgen.evaluate, the lobe list, and held-out accuracy against an
independent Monte Carlo reference."""

import os

import numpy as np
import pytest

import brdfgen
from brdfgen import InputError, Material
from brdfgen.calibrated import BASE_OPTIONS, Calibration, CalibrationSettings, calibrate, \
    calibration_key
from brdfgen.calibrated import build, cache as cache_mod
from brdfgen.calibrated.walks import tally_nodes
from brdfgen.options import PAPER_DEFAULTS, ModelOptions
from conftest import random_directions

ISO = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": 0.1},
    {"type": "medium", "thickness": 0.3, "sigma_a": [0.2, 0.4, 0.8]},
    {"type": "conductor", "ior": "Au", "alpha": 0.3}]}, "iso")
ANISO = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.2, 0.05], "rotation_deg": 30},
    {"type": "conductor", "ior": "Cu", "alpha": [0.3, 0.1], "rotation_deg": -20}]}, "aniso")
#: Cheap settings: the tests check the machinery, not the accuracy of these calibrations.
SMALL = {"samples": 1 << 14, "nodes": [4, 2], "bins": [8, 16]}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty calibration cache (on disk and in memory) for the test."""
    monkeypatch.setattr(cache_mod, "cache_dir", lambda: tmp_path)
    monkeypatch.setattr(build, "_MEMO", {})
    return tmp_path


@pytest.fixture(scope="module")
def small_scale_grid():
    """A coarser energy-scale grid for the anisotropic calibrations of this module (its
    cost grows with its directions; it is tested at full size in test10)."""
    from brdfgen.calibrated import energy
    old = energy.SCALE_THETA, energy.SCALE_PHI
    energy.SCALE_THETA, energy.SCALE_PHI = 8, 2
    yield
    energy.SCALE_THETA, energy.SCALE_PHI = old


@pytest.mark.parametrize("settings, parameter", [
    ({"samples": 4095}, "calibration.samples"),
    ({"samples": 5000}, "calibration.samples"),
    ({"samples": 1.5}, "calibration.samples"),
    ({"nodes": [1, 4]}, "calibration.nodes[0]"),
    ({"nodes": [4, 0]}, "calibration.nodes[1]"),
    ({"nodes": 8}, "calibration.nodes"),
    ({"bins": [8, 300]}, "calibration.bins[1]"),
    ({"seed": -1}, "calibration.seed"),
    ({"sample": 4096}, "calibration.sample"),
])
def test01_settings_out_of_range_name_the_parameter(settings, parameter):
    with pytest.raises(InputError) as e:
        CalibrationSettings.from_dict(settings)
    assert e.value.parameter == parameter
    with pytest.raises(InputError) as e:
        brdfgen.evaluate(ISO, [0, 0, 1], [0, 0, 1], model="calibrated", calibration=settings)
    assert e.value.parameter == parameter


def test02_model_and_calibration_arguments():
    with pytest.raises(InputError) as e:
        brdfgen.evaluate(ISO, [0, 0, 1], [0, 0, 1], model="measured")
    assert e.value.parameter == "model"
    with pytest.raises(InputError) as e:
        brdfgen.evaluate(ISO, [0, 0, 1], [0, 0, 1], calibration=SMALL)
    assert e.value.parameter == "calibration"
    with pytest.raises(InputError) as e:
        brdfgen.lobes(ISO, [0, 0, 1], model="measured")
    assert e.value.parameter == "model"
    with pytest.raises(InputError) as e:
        CalibrationSettings.coerce(42)
    assert e.value.parameter == "calibration"


def test03_walk_tallies_are_identical_across_chunkings(runtime):
    dirs = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.3, 0.5, np.sqrt(0.66)]])
    a = tally_nodes(ANISO, dirs, 3 * 4096, 7, (8, 16), False, 1, chunk=4096)
    b = tally_nodes(ANISO, dirs, 3 * 4096, 7, (8, 16), False, 1, chunk=5 * 4096)
    for x, y in ((a.flux, b.flux), (a.flux2, b.flux2), (a.depth, b.depth)):
        np.testing.assert_array_equal(x, y)
    c = tally_nodes(ANISO, dirs, 3 * 4096, 8, (8, 16), False, 1)
    assert not np.array_equal(a.flux, c.flux)        # the seed matters
    # class 0 (the top's own reflection) is left out of the bins, not out of the energies
    assert np.all(a.flux.sum(axis=1) <= a.depth.sum(axis=1) + 1e-12)
    np.testing.assert_allclose(a.flux.sum(axis=1), a.depth[:, 1:].sum(axis=1), rtol=1e-12)


def test04_cached_on_disk_atomically_and_reread(runtime, cache, monkeypatch):
    a = calibrate(ISO, SMALL, progress=False)
    files = sorted(p.name for p in cache.iterdir())
    assert files == [f"calibration-{a.key}.npz"]
    monkeypatch.setattr(build, "_MEMO", {})

    def no_compute(*args, **kwargs):
        raise AssertionError("the cached calibration was computed again")
    with monkeypatch.context() as mp:
        mp.setattr(build, "_compute", no_compute)
        b = calibrate(ISO, SMALL, progress=False)
    np.testing.assert_array_equal(a.pack(), b.pack())
    np.testing.assert_array_equal(a.lobe_energy, b.lobe_energy)
    # a damaged file is computed again, bit for bit the same
    (cache / files[0]).write_bytes(b"not a calibration")
    monkeypatch.setattr(build, "_MEMO", {})
    c = calibrate(ISO, SMALL, progress=False)
    np.testing.assert_array_equal(a.pack(), c.pack())
    assert sorted(p.name for p in cache.iterdir()) == files


def test05_cache_key_is_the_content():
    s = CalibrationSettings.from_dict(SMALL)
    o = ModelOptions()
    k = calibration_key(ISO, s, o, "dev")
    renamed = Material.from_dict(ISO.to_dict(), "another name")
    assert calibration_key(renamed, s, o, "dev") == k
    assert calibration_key(ANISO, s, o, "dev") != k
    assert calibration_key(ISO, CalibrationSettings.from_dict({**SMALL, "seed": 1}), o,
                           "dev") != k
    assert calibration_key(ISO, s, ModelOptions(s_mode="normal"), "dev") != k
    assert calibration_key(ISO, s, o, "other device") != k


@pytest.mark.parametrize("material", [ISO, ANISO], ids=["iso", "aniso"])
def test06_device_matches_twin_reciprocal_finite(runtime, cache, small_scale_grid, material, rng):
    cal = calibrate(material, SMALL, progress=False)
    wi = random_directions(rng, 3000)
    wo = random_directions(rng, 3000)
    dev = brdfgen.evaluate(material, wi, wo, model="calibrated", calibration=cal)
    twin = brdfgen.evaluate(material, wi, wo, model="calibrated", calibration=cal,
                            backend="numpy")
    scale = np.max(np.abs(twin))
    assert np.max(np.abs(dev - twin)) <= 1e-9 * scale
    assert np.all(np.isfinite(dev)) and np.all(dev >= 0)
    np.testing.assert_allclose(brdfgen.evaluate(material, wo, wi, model="calibrated",
                                                calibration=cal), dev, rtol=1e-9,
                               atol=1e-12 * scale)
    # it is a correction: the calibrated model differs from the analytic one
    ana = brdfgen.evaluate(material, wi, wo)
    assert np.max(np.abs(dev - ana)) > 0.05 * np.median(ana[ana > 0])


def test07_single_interface_is_the_exact_microfacet_brdf(runtime, cache, rng):
    """The walks of a lone interface are its reflection (depth class 0), which the
    calibration leaves to the exact analytic lobe: the residual is 0 and the model the
    analytic one."""
    m = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                        "alpha": [0.2, 0.4], "rotation_deg": 10}]}, "gold")
    cal = calibrate(m, SMALL, progress=False)
    assert np.all(cal.residual == 0.0) and np.all(cal.scale == 1.0)
    assert cal.scale.shape[-1] == 3
    wi, wo = random_directions(rng, 2000), random_directions(rng, 2000)
    np.testing.assert_allclose(brdfgen.evaluate(m, wi, wo, model="calibrated",
                                                calibration=cal),
                               brdfgen.evaluate(m, wi, wo), rtol=1e-12, atol=0)


@pytest.mark.parametrize("material", [ISO, ANISO], ids=["iso", "aniso"])
def test08_tables_match_evaluate(runtime, cache, small_scale_grid, material, tmp_path):
    """A calibrated table (row evaluation and per-cell evaluation) holds
    evaluate(model="calibrated") at its cells; folds by the model's symmetries.  The row
    evaluation needs lobes that depend on θd alone (the paper's statistical lobes), the
    per-cell one runs the defaults."""
    from brdfgen.io import read
    from brdfgen.reference.table_param import table_cell_directions
    from brdfgen.tables import bake_table, table_spec
    res = (8, 12, 8, 16) if not material.is_isotropic else (8, 8, 16)
    for evaluation, options in (("rows", PAPER_DEFAULTS), ("cells", ModelOptions())):
        cal = calibrate(material, SMALL, options=options, progress=False)
        spec = table_spec(material, res, options=options, calibration=cal)
        assert "reciprocity" in spec.folds
        n0, n1, n2, n3 = spec.logical_sizes()
        wi, wo = table_cell_directions(np.arange(spec.n_cells), spec.param_code, n0, n1, n2,
                                       n3, spec.trig())
        ok = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        want = brdfgen.evaluate(material, wi[ok], wo[ok], options=options, model="calibrated",
                                calibration=cal)
        path = tmp_path / f"{evaluation}.npy"
        bake_table(material, spec, path, "npy", options=options, precision="float64",
                   model="calibrated", calibration=cal, evaluation=evaluation, progress=False)
        ds = read(path)
        assert ds.meta["model"] == "calibrated" and ds.meta["calibration"]["key"] == cal.key
        got = ds.data.reshape(-1, 3)
        np.testing.assert_array_equal(got[~ok], -1.0)
        assert np.max(np.abs(got[ok] - want)) <= 1e-9 * np.max(want)
        # the analytic table differs (the correction is applied)
        bake_table(material, spec, tmp_path / "a.npy", "npy", options=options,
                   precision="float64", progress=False)
        assert np.max(np.abs(read(tmp_path / "a.npy").data.reshape(-1, 3)[ok] - want)) > \
            0.05 * np.median(want)


def test08b_the_calibrated_model_corrects_its_base_options(runtime, cache):
    """Without options the calibrated model corrects BASE_OPTIONS (the spread's RMS
    Jacobian), not ModelOptions(): calibrate, evaluate and lobes agree on it, and the
    analytic model keeps ModelOptions()."""
    base = ModelOptions.from_dict(BASE_OPTIONS)
    assert base != ModelOptions()
    settings = {"samples": 1 << 12, "nodes": [3, 1], "bins": [4, 8]}
    cal = calibrate(ISO, settings, progress=False)
    assert cal.key == calibrate(ISO, settings, options=base, progress=False).key
    assert cal.key != calibrate(ISO, settings, options=ModelOptions(), progress=False).key
    rng = np.random.default_rng(3)
    wi, wo = random_directions(rng, 64), random_directions(rng, 64)
    a = brdfgen.evaluate(ISO, wi, wo, model="calibrated", calibration=settings)
    b = brdfgen.evaluate(ISO, wi, wo, model="calibrated", calibration=cal, options=base)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="calibration"):
        brdfgen.evaluate(ISO, wi, wo, model="calibrated", calibration=cal,
                         options=ModelOptions())
    np.testing.assert_array_equal(brdfgen.evaluate(ISO, wi, wo),
                                  brdfgen.evaluate(ISO, wi, wo, options=ModelOptions()))


def test09_calibrated_lobes_carry_the_measured_energies(runtime, cache, small_scale_grid):
    cal = calibrate(ANISO, SMALL, progress=False)
    # the shapes are those of the analytic model the calibration corrects (its base)
    ana = brdfgen.lobes(ANISO, [0, 0, 1], options=BASE_OPTIONS)
    got = brdfgen.lobes(ANISO, [0, 0, 1], model="calibrated", calibration=cal)
    assert [lb.alpha_u for lb in got] == [lb.alpha_u for lb in ana]
    np.testing.assert_array_equal(np.array([lb.energy for lb in got]), cal.lobe_energy[0, 0])
    # between nodes: linear in cos θ between the two neighbouring θ nodes (φ = 0 node)
    t0, t1 = np.radians(cal.theta_nodes_deg[1:3])
    mu = 0.5 * (np.cos(t0) + np.cos(t1))
    w = np.array([np.sqrt(1 - mu * mu), 0.0, mu])
    mid = np.array([lb.energy for lb in brdfgen.lobes(ANISO, w, model="calibrated",
                                                     calibration=cal)])
    np.testing.assert_allclose(mid, 0.5 * (cal.lobe_energy[1, 0] + cal.lobe_energy[2, 0]),
                               rtol=1e-6)


def _albedo(material, w, cal=None, options=None):
    """∫ f(w, wo) cos θo dωo of the analytic (cal None) or calibrated model: the top
    interface's lobe on Gauss–Legendre slope-space points (it matches mc_albedo to 1e-5 up
    to 89.99°), the smooth rest on the accuracy benchmark's bin quadrature (an
    independent quadrature of its own)."""
    from brdfgen.accuracy.quadrature import lobe_quadrature
    from brdfgen.calibrated.quadrature import top_lobe_quadrature
    top = Material([material.layers[0]])
    t = material.interfaces[0]
    qt = top_lobe_quadrature(w, t.alpha_x, t.alpha_y, 1.0, 0.0, 384)
    q = lobe_quadrature(w, 0.05, 32, 64, refine=2.0)
    wb = np.broadcast_to(w, q.directions.shape)
    kw = {"options": options}
    if cal is not None:
        kw.update(model="calibrated", calibration=cal)
    ft = brdfgen.evaluate(top, np.broadcast_to(w, qt.wo.shape), qt.wo)
    rest = brdfgen.evaluate(material, wb, q.directions, **kw) - \
        brdfgen.evaluate(top, wb, q.directions)
    return qt.integral(ft * qt.wo[:, 2:3]) + q.integral(rest * q.directions[:, 2:3])


@pytest.mark.parametrize("base_alpha", [0.1, 0.02])
def test10_energy_matches_the_walks_and_stays_at_most_one(runtime, cache, base_alpha):
    """A coat over a lossless conductor (k = 1000), calibrated for the paper's statistical
    lobes (PAPER_DEFAULTS): with the rougher base their uncapped albedo exceeded 1 at
    grazing light (issue 13; their energy cap, kernels/statistical_cap.h, now bounds it),
    the smoother one reflects 99.5 % at normal incidence.  The calibrated model's albedo equals the walks' at the nodes and
    stays at or below 1 + 1e-3 at every incident angle up to 89.99°, between nodes and
    beyond the last."""
    m = Material.from_dict({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": 0.05},
        {"type": "conductor", "ior": [1, 1, 1], "k": [1000, 1000, 1000],
         "alpha": base_alpha}]}, "white")
    cal = calibrate(m, {"samples": 1 << 15, "nodes": [5, 1], "bins": [8, 16]},
                    options=PAPER_DEFAULTS, progress=False)
    worst, worst_analytic = 0.0, 0.0
    for theta in (0.0, 35.0, 60.0, 80.0, 86.0, 89.0, 89.9, 89.99):
        t = np.radians(theta)
        w = np.array([np.sin(t), 0.0, np.cos(t)])
        a = _albedo(m, w, cal, PAPER_DEFAULTS)
        worst = max(worst, float(np.max(a)))
        worst_analytic = max(worst_analytic, float(np.max(_albedo(m, w, None, PAPER_DEFAULTS))))
        k = np.flatnonzero(np.isclose(cal.theta_nodes_deg, theta))
        if k.size:
            np.testing.assert_allclose(a, cal.albedo[k[0], 0], atol=3e-3)
    assert 0.9 < worst <= 1.0 + 1e-3, worst
    # the analytic base is bounded too (the statistical lobes' energy cap)
    assert worst_analytic <= 1.0 + 1e-3, worst_analytic


def test10b_between_phi_nodes_at_grazing_light(runtime, cache, small_scale_grid):
    """A coat rough along x only (α 0.5 × 0.01) over gold, lit at 86° halfway between two
    incident φ nodes: the albedo matches an independent walk to 1.5 %.  The deeper lobe turns
    with the light; mixing the two nodes' tables with half-vector azimuths measured from x
    (calibration format 1) smeared it over the 45° between the nodes, and the clamp of
    f + R at 0 lost its negative part: 4.4 % here, against 1.1 % in the turned mode
    (kernels/calibration.h CALIB_AZ_TURNED) and 0.9 % at the φ node."""
    from brdfgen.montecarlo import mc_albedo
    from brdfgen.reference.calibration import CALIB_AZ_TURNED
    m = Material.from_dict({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": [0.5, 0.01]},
        {"type": "conductor", "ior": "Au", "alpha": 0.2}]}, "coat_x")
    cal = calibrate(m, {"samples": 1 << 15, "nodes": [6, 4], "bins": [12, 24]},
                    progress=False)
    for phi in (0.0, 22.5):
        t, p = np.radians(86.0), np.radians(phi)
        w = np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])
        got = _albedo(m, w, cal)
        want = mc_albedo(m, w, samples=1 << 18, seed=5)["total"]
        err = np.sum(np.abs(got - want)) / np.sum(want)
        assert err < 0.015, (phi, got, want)
    assert cal.relative == CALIB_AZ_TURNED and cal.pack()[4] == CALIB_AZ_TURNED


@pytest.mark.slow
def test11_held_out_accuracy_beats_the_analytic_model(runtime, cache):
    """Against a Monte Carlo reference of another seed at incident directions between the
    calibration's nodes, the calibrated lobe is at least twice as close as the analytic
    one (lobe rRMSE, noise floor removed)."""
    from brdfgen.accuracy.metrics import lobe_rrmse
    from brdfgen.accuracy.quadrature import lobe_quadrature
    from brdfgen.montecarlo import mc_lobe
    cal = calibrate(ANISO, {"samples": 1 << 17, "nodes": [6, 4], "bins": [12, 24]},
                    progress=False)
    for theta, phi in ((26.0, 20.0), (61.0, 70.0)):
        t, p = np.radians(theta), np.radians(phi)
        w = np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])
        r = mc_lobe(ANISO, w, samples=1 << 19, seed=424242)
        q = lobe_quadrature(w, 0.05, 32, 64, refine=3.0)
        wb = np.broadcast_to(w, q.directions.shape)
        err = {}
        for model in ("analytic", "calibrated"):
            f = brdfgen.evaluate(ANISO, wb, q.directions, model=model,
                                 calibration=cal if model == "calibrated" else None)
            b = q.bin_average(f * q.directions[:, 2:3])
            err[model] = lobe_rrmse(b, r["values"], r["stderr"], q.solid_angle)["corrected"]
        assert err["calibrated"] < 0.5 * err["analytic"], (theta, phi, err)


def test12_saved_calibration_round_trips(runtime, cache, tmp_path):
    a = calibrate(ISO, SMALL, progress=False)
    a.save(tmp_path / "c.npz")
    b = Calibration.load(tmp_path / "c.npz")
    np.testing.assert_array_equal(a.pack(), b.pack())
    assert b.settings == a.settings and b.key == a.key
    with pytest.raises(InputError):
        brdfgen.evaluate(ANISO, [0, 0, 1], [0, 0, 1], model="calibrated", calibration=b)
    (tmp_path / "bad.npz").write_bytes(b"x")
    with pytest.raises(InputError):
        Calibration.load(tmp_path / "bad.npz")
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".brdfgen-tmp-")]


@pytest.mark.parametrize("nsp", [1, 3])
def test13_energy_cap_keeps_every_albedo_below_one(rng, nsp):
    """The cap of the energy fit (brdfgen/calibrated/energy.py) on its own: an operator
    whose unscaled albedo is 1.25 and targets that ask for more than 1 (noise, or free
    directions beyond the last node where the analytic model creates energy) still give
    A ≤ 1 − MARGIN at every node and midpoint; the worst albedo before the cap is
    reported."""
    from brdfgen.calibrated import energy
    ns = 6
    dirs, grid = energy.scale_directions(ns, nsp)
    op = rng.uniform(0.5, 1.5, (len(dirs), ns * nsp, 3))
    a_top = np.full((len(dirs), 3), 0.1)
    op *= (1.15 / op.sum(axis=1))[:, None, :]             # A(s = 1) = 0.1 + 1.15
    target = np.where(grid[:, None] >= 0, 1.3, np.nan) * np.ones((1, 3))
    target[grid == 0] = np.nan                            # one node left free
    scale, worst = energy.fit_energy_scale(op, a_top, dirs, grid, target, ns, nsp)
    s = scale.reshape(ns * nsp, 3)
    idx, wt = energy.scale_grid_weights(dirs, ns, nsp)
    at = np.einsum("rk,rkc->rc", wt, s[idx])
    albedo = a_top + at * np.einsum("rgc,gc->rc", op, s)
    assert np.all(albedo <= 1.0 - energy.MARGIN + 1e-12), albedo.max()
    assert albedo.max() > 0.99 and worst > 1.0


def test16_the_cache_key_follows_the_analytic_bases_host_code():
    """A calibration's residual is measured against the analytic model, so the code that
    computes its host tables (the refracted lobes' and the statistical cap's, brdfgen/
    reference/) is part of the cache key's code digest (before: only this package, the
    Monte Carlo driver and two twins were)."""
    from pathlib import Path
    from unittest import mock
    from brdfgen.calibrated import cache
    import brdfgen
    root = Path(brdfgen.__file__).resolve().parent
    before = cache.code_digest()
    for rel in ("reference/refracted.py", "statistical_cap.py", "refracted.py",
                "reference/statistical_cap.py"):
        target = root / rel
        real = Path.read_bytes

        def patched(self, target=target, real=real):
            data = real(self)
            return data + b"\n# changed" if self.resolve() == target else data
        cache.code_digest.cache_clear()
        with mock.patch.object(Path, "read_bytes", patched):
            assert cache.code_digest() != before, rel
        cache.code_digest.cache_clear()
    assert cache.code_digest() == before
