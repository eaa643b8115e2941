"""brdfgen.accuracy.models: the calibrated model and the pointwise Monte Carlo reference on
the benchmark's error-against-time picture, at the test size (same code paths)."""

import numpy as np
import pytest

from brdfgen import Material
from brdfgen.accuracy import AccuracyConfig, material_matrix
from brdfgen.accuracy.benchmark import _case_seed
from brdfgen.accuracy.models import held_out_angles, pareto_points, pointwise_noise, \
    report_lines, run_models, score_lobe, summary
from brdfgen.calibrated import CalibrationSettings, energy
from brdfgen.montecarlo import mc_lobe

ANISO = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.05, 0.01]},
    {"type": "conductor", "ior": "Au", "alpha": 0.2}]}, "aniso")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    old = energy.SCALE_THETA, energy.SCALE_PHI
    energy.SCALE_THETA, energy.SCALE_PHI = 8, 2
    try:
        acfg = AccuracyConfig.preset("test", models="test")
        cases = material_matrix("test")
        klass = {}
        for c in cases:
            klass.setdefault(c.klass, c)
        out = {"models": run_models(cases, klass, acfg, {}, _case_seed,
                                      log=lambda *a: None)}
    finally:
        energy.SCALE_THETA, energy.SCALE_PHI = old
    return acfg, out


def test01_angles_between_nodes_are_labelled():
    s = CalibrationSettings.from_dict({"nodes": [10, 8]})
    angles = held_out_angles(ANISO, s, (0.0, 30.0), (57.0,))
    assert angles[0] == (0.0, 0.0, "node")
    assert angles[1][2] == "between"                     # 30° is no θ node
    assert angles[2] == (57.0, 90.0 / 8, "between")      # halfway between φ nodes
    iso = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au", "alpha": 0.3}]})
    assert held_out_angles(iso, s, (), (57.0,))[0][1] == 0.0


def test02_scoring_is_exact_for_a_single_interface(runtime):
    """The scoring (exact top lobe on slope-space points + the rest on bins) gives the
    analytic single interface against its own Monte Carlo lobe an error at the noise floor,
    also at grazing light, where the benchmark's bin quadrature alone is far off."""
    from brdfgen import evaluate
    m = Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 0.01}]})
    for theta in (30.0, 86.0):
        t = np.radians(theta)
        w = np.array([np.sin(t), 0.0, np.cos(t)])
        r = mc_lobe(m, w, n_theta=16, n_phi=32, samples=1 << 18, seed=4)
        s = score_lobe(m, w, r, lambda a, b: evaluate(m, a, b))
        assert s["corrected"] < 0.02 and s["albedo_err"] < 2e-3, (theta, s)


def test03_pointwise_noise_falls_with_samples(runtime):
    t = np.radians(40.0)
    w = np.array([np.sin(t), 0.0, np.cos(t)])
    r = mc_lobe(ANISO, w, n_theta=16, n_phi=32, samples=1 << 16, seed=9)
    n16, _ = pointwise_noise(ANISO, w, 16, r, (4, 8))
    n1024, sec = pointwise_noise(ANISO, w, 1024, r, (4, 8))
    assert 0 < n1024 < 0.5 * n16 and sec > 0


def test04_run_models_rows_summary_and_report(run, tmp_path):
    acfg, out = run
    m = out["models"]
    cal_rows = [r for r in m["rows"] if r["model"] == "calibrated"]
    ana_rows = [r for r in m["rows"] if r["model"] == "analytic"]
    assert cal_rows and len(ana_rows) == len(cal_rows)
    assert {r["where"] for r in cal_rows} == {"node", "between"}
    assert all(np.isfinite(r["corrected"]) and r["albedo_err"] >= 0 for r in m["rows"])
    for c, t in m["times"].items():
        assert t["analytic"] > 0 and t["calibrated"] > 0
    assert all(x["noise"] > 0 for x in m["mc"])
    s = summary(m)
    assert ("calibrated", acfg_budget(acfg)) in s and ("analytic", 0) in s
    out["choice"] = {"overall": {"errors": {"fgd/angular/half/top/f32": 0.1},
                                 "times": {"fgd/angular/half/top/f32": 1e-6}}}
    pts = pareto_points(out)
    kinds = {p.kind for p in pts["eval"]}
    assert kinds == {"analytic", "calibrated", "mc"}
    assert any(p.kind == "calibrated" for p in pts["table"])
    text = "\n".join(report_lines(out))
    assert "between nodes" in text and "Pointwise Monte Carlo" in text
    from brdfgen.accuracy.models import write_models_report
    (tmp_path / "report.md").write_text("# report\n\n## Availability\n\n- x\n")
    assert write_models_report(out, tmp_path) == ["error_vs_time_models.png", "report.md"]
    assert (tmp_path / "error_vs_time_models.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (tmp_path / "report.md").read_text()
    assert md.index("## The three models") < md.index("## Availability")


def acfg_budget(acfg):
    from brdfgen.accuracy.models import MODELS_PRESETS
    return MODELS_PRESETS[acfg.models]["budgets"][0]
