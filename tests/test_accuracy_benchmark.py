"""The accuracy benchmark end to end (brdfgen.accuracy): metrics of the analytic single
interface against the MC single interface are within the MC error, the small report is
written, and the bench workload is wired to it."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest

from brdfgen.accuracy import PRESETS, AccuracyConfig, Case, run_accuracy
from brdfgen.accuracy.benchmark import evaluate_material
from brdfgen.accuracy.optionsets import all_option_sets
from brdfgen.accuracy.report import PLOTS
from brdfgen.accuracy.roughness import tabulate_disc_variance

pytestmark = pytest.mark.usefixtures("runtime")


def single_gold(alpha):
    return Case("single_gold", {"layers": [{"type": "conductor", "ior": "Au",
                                            "alpha": list(alpha), "rotation_deg": 25.0}]},
                "single interface", "extra")


@pytest.fixture(scope="module")
def single_interface_results():
    cfg = AccuracyConfig.preset("test", samples=1 << 18, angles_deg=(0.0, 50.0))
    sets = all_option_sets(("fresnel",), ("float32",))
    table = tabulate_disc_variance(cfg.angles_deg)
    cache = {}
    exact = evaluate_material(single_gold((0.2, 0.1)), cfg, sets, table, cache)
    return sets, exact, cfg, cache


def test_exact_single_interface_matches_mc_within_its_error(single_interface_results):
    """With exact_top the analytic model of one interface is the microfacet BRDF the walk
    samples: its binned lobe differs from mc_lobe's by the MC noise alone (rRMSE ≈ noise
    floor), its albedo by < 3 standard errors + the quadrature's 0.5 %, its lobe energy
    likewise, and the inverted MC roughness equals the interface's."""
    sets, exact, _, _ = single_interface_results
    for res in exact:
        for s in sets:
            if not s.options.exact_top:
                continue
            st = res["sets"][s.key]
            assert 0.8 < st["rrmse"] / st["floor"] < 1.25, (res["theta_deg"], st)
            mc_alb = np.array(res["mc"]["albedo"])
            tol = 3 * np.array(res["mc"]["albedo_se"]) + 5e-3 * mc_alb
            assert np.all(np.abs(np.array(st["albedo"]) - mc_alb) < tol)
            md = res["models"][s.model_key]
            assert np.all(np.abs(np.array(md["energy"][0]) - mc_alb) < tol)
        rough = res["mc"]["roughness"][0]
        assert rough["alpha_u"] == pytest.approx(0.2, rel=0.04)
        assert rough["alpha_v"] == pytest.approx(0.1, rel=0.04)


def test_a_wrong_model_is_detected(single_interface_results):
    """The same comparison fails for a 10 % rougher analytic interface against the same
    MC lobes: the metric sees errors of that size through the reference noise."""
    from brdfgen import Material, evaluate
    from brdfgen.accuracy.metrics import lobe_rrmse
    from brdfgen.accuracy.quadrature import lobe_quadrature
    from brdfgen.accuracy.roughness import incident_direction
    _, _, cfg, cache = single_interface_results
    wrong = Material.from_dict(single_gold((0.22, 0.11)).material)
    for (_, theta, *_), r in cache.items():
        w = incident_direction(theta)
        q = lobe_quadrature(w, 0.1, cfg.n_theta, cfg.n_phi)
        b = q.bin_average(evaluate(wrong, q.directions, w, backend="numpy")
                          * q.directions[:, 2:3])
        st = lobe_rrmse(b, r["values"], r["stderr"], q.solid_angle)
        assert st["rrmse"] / st["floor"] > 1.5, (theta, st)


def test_metrics_vanish_for_the_reference_against_itself(single_interface_results):
    from brdfgen.accuracy.metrics import lobe_energy_errors, lobe_rrmse, relative_l1
    _, _, cfg, cache = single_interface_results
    r = next(iter(cache.values()))
    assert lobe_rrmse(r["values"], r["values"], r["stderr"], r["solid_angle"])["rrmse"] == 0.0
    assert relative_l1(r["albedo"], r["albedo"]) == 0.0
    assert lobe_energy_errors(r["energy"], r["energy"])[1] == 0.0


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("accuracy")
    cfg = AccuracyConfig.preset("test", precisions=("float32",))
    return run_accuracy(cfg, out, log=lambda *a: None), out


def test_report_files_are_written(small_report):
    res, out = small_report
    expected = {"report.md", "results.json", "error_vs_time.png", "error_vs_angle.png",
                "roughness.png", "table_resolution.png"}
    assert expected <= {p.name for p in out.iterdir()}
    assert expected - {"report.md", "results.json"} <= set(PLOTS)
    for name in expected:
        assert (out / name).stat().st_size > 1000, name
    from matplotlib.image import imread
    for name in expected - {"report.md", "results.json"}:
        img = imread(out / name)
        assert img.shape[0] > 200 and img.shape[1] > 200
        assert img[..., :3].std() > 0.04        # not a blank canvas
    text = (out / "report.md").read_text()
    assert "## Headline" in text and "best option set" in text
    for c in res["classes"]:
        assert c in text
    data = json.loads((out / "results.json").read_text())
    assert data["choice"]["overall"]["set"] in [s["key"] for s in data["option_sets"]]


def test_report_choice_is_a_candidate_within_the_margins(small_report):
    res, _ = small_report
    ch = res["choice"]["overall"]
    assert ch["set"] in ch["candidates"]
    keys = [s["key"] for s in res["option_sets"]]
    from brdfgen.accuracy.optionsets import REFRACTED_SETS
    ran = [e for e, why in res["availability"].items() if why is None]
    # float32 only: the statistical s × cosine × exact top per energy, the refracted sets
    assert len(keys) == 8 * len(ran) + sum(e in ran for e, _, _ in REFRACTED_SETS)
    errs = np.array([ch["errors"][k] for k in keys])
    times = np.array([ch["times"][k] for k in keys])
    assert ch["error"] <= np.nanmin(errs) * 1.05 + 1e-12
    accurate = errs <= np.nanmin(errs) * 1.05 + 1e-12
    assert ch["seconds_per_eval"] <= 1.15 * np.min(times[accurate]) + 1e-15
    for c in res["classes"]:
        assert res["choice"][c]["set"] in res["choice"][c]["candidates"]


def test_unavailable_energy_modes_are_reported_not_benchmarked(small_report):
    res, _ = small_report
    av = res["availability"]
    assert av["fresnel"] is None
    ran = {s["energy"] for s in res["option_sets"]}
    for e, why in av.items():
        assert (e in ran) == (why is None)


def test_bench_workload_runs_the_benchmark():
    from brdfgen.bench import WORKLOADS
    from brdfgen.bench.accuracy import BENCH_DEFAULT_N, config_from_args
    assert "accuracy" in list(WORKLOADS)
    args = types.SimpleNamespace(n=BENCH_DEFAULT_N, repeat=5, output=None, device=None)
    cfg = config_from_args(args)
    assert cfg.size == "full" and cfg.samples == PRESETS["full"]["samples"] and cfg.repeat == 5
    quick = config_from_args(types.SimpleNamespace(n=BENCH_DEFAULT_N, repeat=2, output=None,
                                                   device=None, quick=True))
    assert quick.size == "quick" and quick.samples == PRESETS["quick"]["samples"]
    assert config_from_args(types.SimpleNamespace(n=4096, repeat=1, device=None)).samples == 4096
