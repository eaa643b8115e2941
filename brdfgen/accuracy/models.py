"""The three models on one error-against-time picture (issue 13 §3): the analytic model,
the calibrated model (docs/calibrated.md) at a few calibration budgets and the pointwise
Monte Carlo reference (``mc_evaluate``) at 64 … 4096 samples per pair, per evaluation and
per table.

Accuracy is measured **held out**: the calibrated model is scored against Monte Carlo
lobes of other seeds (the benchmark's own references at azimuth 0, and extra ones at
incident directions between the calibration's θ and φ nodes), never against the walks it
was calibrated with (those use another Philox key and tag, kernels/calibration.h
CALIB_MC_TAG).  Every case is labelled "node" (θ and φ on calibration nodes) or
"between".  The lobes are scored with the top interface's exact lobe on its slope-space
points (brdfgen.calibrated.quadrature.top_lobe_quadrature) and the smooth rest on the
benchmark's bin quadrature, for the analytic and the calibrated model alike: the bin
quadrature alone under-resolves sharp anisotropic top lobes at oblique azimuths and
sharp lobes beyond 85° (measured in docs/calibrated.md).

Costs on this machine: the calibrated kernel and the analytic kernel per pair (arguments
uploaded once, the same pairs, interleaved repeats), the calibration's wall time, the
bake of a table of ``table_resolution``; the pointwise Monte Carlo reference per pair, and
per table as cells × that (extrapolated: nobody bakes 4·10⁶ cells at 1024 samples each).
The pointwise reference is unbiased, so its error is its noise: the relative RMS of
f̂(x, w) cos θx over a grid of bin centres (two seeds: Var = E[(f̂₁ − f̂₂)²]/2), in the
lobe rRMSE's normalisation.

Why one module of ~540 lines: the three models are scored on the same held-out cases,
seeds and timings so that they are comparable on one plot; scoring and timing stay
together for that reason.
"""

from __future__ import annotations

import tempfile
import time
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .metrics import lobe_rrmse, relative_l1

__all__ = ["ModelsConfig", "MODELS_PRESETS", "run_models", "held_out_angles", "score_lobe",
           "pointwise_noise", "write_models_report"]


@dataclass
class ModelsConfig:
    """Sizes of the models' part of the benchmark.

    budgets: calibration walks per incident node; all_budgets: those run on every stack
    (the others on one stack per class, the benchmark's representatives); nodes, bins: the
    calibration's (None: its defaults); extra_theta: incident θ (degrees) of the extra
    held-out references, at an azimuth between two φ nodes for anisotropic stacks;
    extra_samples: their walks; mc_spp: samples per pair of the pointwise reference;
    mc_angles, mc_grid: where its noise is measured (θ, and (θ, φ) bins of the points);
    table_resolution: the table of the per-table costs; timing_pairs, repeat: timing."""

    budgets: tuple = (1 << 17, 1 << 19, 1 << 20)
    all_budgets: tuple = (1 << 17,)
    nodes: tuple | None = None
    bins: tuple | None = None
    extra_theta: tuple = (21.0, 57.0, 75.0, 86.0)
    extra_samples: int = 1 << 19
    mc_spp: tuple = (64, 256, 1024, 4096)
    mc_angles: tuple = (0.0, 50.0, 80.0)
    mc_grid: tuple = (16, 32)
    table_resolution: tuple = (32, 64, 32, 64)
    timing_pairs: int = 1 << 15
    repeat: int = 3
    seed: int = 0

    def to_json(self) -> dict:
        return asdict(self)


MODELS_PRESETS = {
    # every stack at the calibration's default budget (issue 13 §2's targets are for the
    # defaults), the class representatives also at 2^16 and 2^18 walks per node
    "full": dict(budgets=(1 << 16, 1 << 18, 1 << 20), all_budgets=(1 << 20,)),
    "quick": dict(budgets=(1 << 16, 1 << 18), all_budgets=(1 << 16,), extra_theta=(57.0,),
                  extra_samples=1 << 18, mc_spp=(64, 1024), mc_angles=(45.0,),
                  table_resolution=(16, 32, 16, 32), timing_pairs=1 << 14, repeat=2),
    "test": dict(budgets=(1 << 13,), all_budgets=(1 << 13,), nodes=(3, 2), bins=(4, 8),
                 extra_theta=(40.0,), extra_samples=1 << 14, mc_spp=(16,), mc_angles=(30.0,),
                 mc_grid=(4, 8), table_resolution=(4, 8, 4, 8), timing_pairs=1 << 10,
                 repeat=1),
}


def _settings(cfg: ModelsConfig, samples: int):
    from ..calibrated import CalibrationSettings
    d = {"samples": int(samples)}
    if cfg.nodes is not None:
        d["nodes"] = list(cfg.nodes)
    if cfg.bins is not None:
        d["bins"] = list(cfg.bins)
    return CalibrationSettings.from_dict(d)


def _direction(theta_deg: float, phi_deg: float) -> np.ndarray:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


def held_out_angles(material, settings, benchmark_angles, extra_theta) -> list:
    """(θ, φ, where) of the scored incident directions: the benchmark's angles at φ = 0
    and the extra θ at an azimuth halfway between two φ nodes (anisotropic stacks; φ = 0
    for isotropic ones); where = "node" when θ is a calibration θ node and φ a φ node,
    else "between"."""
    from ..calibrated import theta_nodes_deg
    nodes = theta_nodes_deg(settings.nodes[0])
    n_phi = settings.phi_nodes(material.is_isotropic)
    mid = 0.0 if n_phi == 1 else 90.0 / n_phi
    out = []
    for theta, phi in [(t, 0.0) for t in benchmark_angles] + [(t, mid) for t in extra_theta]:
        on_theta = bool(np.any(np.isclose(nodes, theta, atol=1e-6)))
        on_phi = n_phi == 1 or np.isclose((phi * n_phi / 180.0) % 1.0, 0.0)
        out.append((float(theta), float(phi), "node" if on_theta and on_phi else "between"))
    return out


def _extra_seed(material_json: str, theta: float, phi: float, seed: int) -> int:
    return (zlib.crc32(f"{material_json}|{theta:.6g}|{phi:.6g}|held out".encode())
            + 7919 * seed) % (1 << 63)


def _bin_index(wo, n_theta, n_phi):
    th = np.arccos(np.clip(wo[:, 2], -1.0, 1.0))
    ph = np.mod(np.arctan2(wo[:, 1], wo[:, 0]), 2.0 * np.pi)
    it = np.minimum((th / (0.5 * np.pi) * n_theta).astype(np.int64), n_theta - 1)
    ip = np.minimum((ph / (2.0 * np.pi) * n_phi).astype(np.int64), n_phi - 1)
    return it * n_phi + ip


def score_lobe(material, w, reference, evaluate_fn, refine: float = 2.0) -> dict:
    """{corrected, rrmse, floor, albedo_err, albedo} of a model's lobe f(w, x) cos θx
    (``evaluate_fn(wi, wo)`` → f (P, 3)) against an mc_lobe ``reference`` from w, on its
    bins: the top interface's exact lobe binned from its slope-space points, the rest
    (f − f_top, smooth) on the benchmark's bin quadrature."""
    from .. import evaluate
    from ..calibrated.quadrature import top_lobe_quadrature
    from ..material import Material
    from .quadrature import lobe_quadrature
    n_theta, n_phi = reference["values"].shape[:2]
    top = Material([material.layers[0]])
    t0 = material.interfaces[0]
    rot = np.radians(t0.rotation_deg)
    qt = top_lobe_quadrature(w, t0.alpha_x, t0.alpha_y, np.cos(rot), np.sin(rot), 384)
    ft = evaluate(top, np.broadcast_to(w, qt.wo.shape), qt.wo, backend="numpy")
    g_top = ft * qt.wo[:, 2:3] * qt.weight[:, None]
    b_top = _bin_index(qt.wo, n_theta, n_phi)
    solid = reference["solid_angle"]
    top_bins = np.stack([np.bincount(b_top, g_top[:, c], minlength=n_theta * n_phi)
                         for c in range(3)], -1).reshape(n_theta, n_phi, 3) / solid[..., None]
    deep = [min(i.alpha_x, i.alpha_y) for i in material.interfaces[1:]]
    q = lobe_quadrature(w, max(min(deep + [1.0]), 1e-3), n_theta, n_phi, refine=refine)
    wb = np.ascontiguousarray(np.broadcast_to(w, q.directions.shape))
    rest = np.asarray(evaluate_fn(wb, q.directions), np.float64) - \
        evaluate(top, wb, q.directions, backend="numpy")
    b = q.bin_average(rest * q.directions[:, 2:3]) + top_bins
    albedo = np.sum(b * solid[..., None], axis=(0, 1))
    return {**lobe_rrmse(b, reference["values"], reference["stderr"], solid),
            "albedo_err": relative_l1(albedo, reference["albedo"]),
            "albedo": albedo.tolist()}


def _reference(material, theta, phi, acfg, mc_cache, case_seed):
    """The Monte Carlo lobe from (θ, φ): the benchmark's own (azimuth 0, cached by
    run_accuracy, seeded by its ``case_seed``) or a new one with its own seed."""
    from ..montecarlo import mc_lobe
    key = material.canonical_json()
    if phi == 0.0:
        ck = (key, float(theta), acfg.samples, acfg.n_theta, acfg.n_phi)
        if ck not in mc_cache:
            mc_cache[ck] = mc_lobe(material, _direction(theta, 0.0), n_theta=acfg.n_theta,
                                   n_phi=acfg.n_phi, samples=acfg.samples,
                                   seed=case_seed(key, theta, acfg.seed), device=acfg.device)
        return mc_cache[ck]
    ck = (key, float(theta), float(phi), "extra")
    if ck not in mc_cache:
        mc_cache[ck] = mc_lobe(material, _direction(theta, phi), n_theta=acfg.n_theta,
                               n_phi=acfg.n_phi, samples=acfg.samples,
                               seed=_extra_seed(key, theta, phi, acfg.seed),
                               device=acfg.device)
    return mc_cache[ck]


def pointwise_noise(material, w, spp: int, reference, grid, device=None, seed: int = 1):
    """(relative RMS noise, seconds per pair) of mc_evaluate f̂(x, w) at ``spp`` samples
    per pair over the centres x of a grid (θ bins, φ bins), normalised like the lobe
    rRMSE by the reference lobe's norm: sqrt(Σ_b Ω_b Σ_c Var[f̂ cos θx]) / ‖m‖, with
    Var = E[(f̂₁ − f̂₂)²] / 2 from two independent seeds."""
    from ..montecarlo import mc_evaluate
    nt, npo = grid
    te = np.linspace(0.0, 0.5 * np.pi, nt + 1)
    pe = np.linspace(0.0, 2.0 * np.pi, npo + 1)
    tc, pc = 0.5 * (te[:-1] + te[1:]), 0.5 * (pe[:-1] + pe[1:])
    T, P = np.meshgrid(tc, pc, indexing="ij")
    x = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    omega = ((np.cos(te[:-1]) - np.cos(te[1:]))[:, None] * np.diff(pe)[None, :]).ravel()
    wb = np.broadcast_to(w, x.shape)
    t0 = time.perf_counter()
    f1, _ = mc_evaluate(material, x, wb, samples=spp, seed=seed, device=device)
    f2, _ = mc_evaluate(material, x, wb, samples=spp, seed=seed + 1, device=device)
    seconds = (time.perf_counter() - t0) / (2 * x.shape[0])
    var = 0.5 * (f1 - f2) ** 2 * x[:, 2:3] ** 2
    m = reference["values"]
    norm = np.sqrt(np.sum(reference["solid_angle"][..., None] * m * m))
    return float(np.sqrt(np.sum(omega[:, None] * var)) / norm), seconds


def _time_kernels(materials: dict, calibrations: dict, cfg: ModelsConfig, device) -> dict:
    """Seconds per pair of the analytic and the calibrated kernel (float32, default
    options, arguments uploaded once; best of ``repeat`` interleaved rounds):
    {class: {"analytic": s, "calibrated": s}}."""
    from ..cl.launch import run_pairs_kernel
    from ..cl.runtime import get_runtime
    from ..layered import LOBE_CACHE_MIN_PAIRS, _lobe_cache
    from ..lut.model import model_luts
    from ..model import material_args
    from ..options import ModelOptions
    from ..bench import random_hemisphere
    rt = get_runtime(device)
    opts = ModelOptions()
    rng = np.random.default_rng(3)
    wi, wo = random_hemisphere(rng, cfg.timing_pairs), random_hemisphere(rng, cfg.timing_pairs)
    wi, wo = wi.astype(np.float32), wo.astype(np.float32)
    runs = {}
    for c, m in materials.items():
        luts = model_luts(opts, m)
        if opts.runs_recursion(m) and cfg.timing_pairs >= LOBE_CACHE_MIN_PAIRS:
            args = _lobe_cache(m, opts, rt, "float32", luts)
        else:
            args = material_args(m, opts, rt, "float32", luts)
        import pyopencl as cl
        buf = cl.Buffer(rt.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                        hostbuf=calibrations[c].pack().astype(np.float32))
        runs[(c, "analytic")] = (("eval_brdf.cl", "eval_material"), list(args.kernel_args()))
        runs[(c, "calibrated")] = (("calibrated.cl", "eval_calibrated"),
                                   list(args.kernel_args()) + [buf])
    best: dict = {c: {} for c in materials}
    for _ in range(max(1, cfg.repeat) + 1):          # the first round builds and warms
        for (c, name), (kernel, args) in runs.items():
            t0 = time.perf_counter()
            run_pairs_kernel(*kernel, args, wi, wo, "float32", device)
            dt = (time.perf_counter() - t0) / cfg.timing_pairs
            best[c][name] = min(best[c].get(name, np.inf), dt)
    return best


def _bake_seconds(material, calibration, cfg: ModelsConfig, device) -> dict:
    """Wall seconds of baking the table of cfg.table_resolution (npy, float32) with the
    analytic and with the calibrated model (the calibration itself not included)."""
    from ..tables import bake_table, table_spec
    out = {}
    with tempfile.TemporaryDirectory(prefix="brdfgen_models_") as tmp:
        res = cfg.table_resolution if not material.is_isotropic else \
            (cfg.table_resolution[0],) + tuple(cfg.table_resolution[2:])
        for model in ("analytic", "calibrated"):
            cal = calibration if model == "calibrated" else None
            spec = table_spec(material, res, device=device, calibration=cal)
            t0 = time.perf_counter()
            bake_table(material, spec, Path(tmp) / f"{model}.npy", "npy", device=device,
                       progress=False, model=model, calibration=cal)
            out[model] = time.perf_counter() - t0
            out["cells"] = spec.n_cells
    return out


def run_models(cases, representative: dict, acfg, mc_cache: dict, case_seed,
               log=print) -> dict:
    """The models' part of the benchmark (:class:`ModelsConfig` of ``acfg.models``):
    calibrations at every budget (all stacks at cfg.all_budgets, the class
    representatives at the rest), each scored held out at :func:`held_out_angles`; the
    analytic model scored the same way; kernel times; table bake times; the pointwise
    reference's noise and time.  case_seed: the benchmark's seed of a case's reference
    (benchmark._case_seed, passed in so that this module does not import the driver).
    Returns a JSON-able dict."""
    from .. import evaluate
    from ..calibrated import build as cbuild
    from ..material import Material
    cfg = ModelsConfig(**(MODELS_PRESETS[acfg.models] if isinstance(acfg.models, str)
                           else acfg.models))
    rep_names = {cs.name for cs in representative.values()}
    rows, calibrations, seconds, scored = [], {}, {}, set()
    for budget in cfg.budgets:
        settings = _settings(cfg, budget)
        chosen = cases if budget in cfg.all_budgets else \
            [cs for cs in cases if cs.name in rep_names]
        for case in chosen:
            m = Material.from_dict(case.material, name=case.name)
            t0 = time.perf_counter()
            # computed here (not read from a cache) so that its time is measured
            cal = cbuild.compute_calibration(m, settings, None, acfg.device, progress=False)
            dt = time.perf_counter() - t0
            seconds[(case.name, budget)] = dt
            if case.name in rep_names:
                calibrations[(case.name, budget)] = cal
            for theta, phi, where in held_out_angles(m, settings, acfg.angles_deg,
                                                     cfg.extra_theta):
                ref = _reference(m, theta, phi, acfg, mc_cache, case_seed)
                w = _direction(theta, phi)
                s = score_lobe(m, w, ref, lambda a, b, m=m, cal=cal: evaluate(
                    m, a, b, model="calibrated", calibration=cal, precision="float32",
                    device=acfg.device))
                row = {"case": case.name, "class": case.klass, "theta_deg": theta,
                       "phi_deg": phi, "where": where, "model": "calibrated",
                       "samples": budget, **s}
                rows.append(row)
                if (case.name, theta, phi) not in scored:    # the analytic model once per case
                    scored.add((case.name, theta, phi))
                    a = score_lobe(m, w, ref, lambda x, y, m=m: evaluate(
                        m, x, y, precision="float32", device=acfg.device))
                    rows.append({**row, "model": "analytic", "samples": 0, **a})
            log(f"  calibrated {case.name} at 2^{int(np.log2(budget))} walks/node: "
                f"{dt:.1f} s")
    reps = {c: Material.from_dict(cs.material, name=cs.name)
            for c, cs in representative.items()}
    default = max(cfg.budgets)
    times = _time_kernels(reps, {c: calibrations[(reps[c].name, default)] for c in reps},
                          cfg, acfg.device)
    tables = {c: _bake_seconds(reps[c], calibrations[(reps[c].name, default)], cfg,
                               acfg.device) for c in reps}
    mc = []
    for c, m in reps.items():
        for theta in cfg.mc_angles:
            ref = _reference(m, theta, 0.0, acfg, mc_cache, case_seed)
            for spp in cfg.mc_spp:
                noise, sec = pointwise_noise(m, _direction(theta, 0.0), spp, ref, cfg.mc_grid,
                                             acfg.device)
                mc.append({"class": c, "case": m.name, "theta_deg": theta, "spp": spp,
                           "noise": noise, "seconds_per_pair": sec})
        log(f"  pointwise reference noise measured on {m.name}")
    return {"config": cfg.to_json(), "rows": rows,
            "calibration_seconds": [{"case": k[0], "samples": k[1], "seconds": v}
                                    for k, v in seconds.items()],
            "times": times, "tables": tables, "mc": mc,
            "representative": {c: reps[c].name for c in reps}}


def summary(models: dict) -> dict:
    """Means and worsts of the held-out rows: {(model, samples): {"all", "node", "between",
    class, angle class: {rrmse mean/worst, albedo mean/worst, n}}}."""
    out: dict = {}

    def angle_class(t):
        return "θ ≥ 75°" if t >= 75.0 else ("θ = 65°" if t >= 60.0 else "θ ≤ 57°")

    for r in models["rows"]:
        key = (r["model"], r["samples"])
        groups = ("all", r["where"], r["class"], angle_class(r["theta_deg"]))
        for g in groups:
            d = out.setdefault(key, {}).setdefault(g, {"rrmse": [], "albedo": []})
            d["rrmse"].append(r["corrected"])
            d["albedo"].append(r["albedo_err"])
    for key, groups in out.items():
        for g, d in groups.items():
            e, a = np.array(d["rrmse"]), np.array(d["albedo"])
            groups[g] = {"rrmse_mean": float(np.nanmean(e)), "rrmse_worst": float(np.nanmax(e)),
                         "albedo_mean": float(np.nanmean(a)),
                         "albedo_worst": float(np.nanmax(a)), "n": int(e.size)}
    return out


@dataclass
class _Point:
    label: str
    seconds: float
    error: float
    kind: str
    extra: dict = field(default_factory=dict)


def pareto_points(out: dict) -> dict:
    """The points of the two plots, {"eval": [...], "table": [...]}, each (label, seconds,
    mean lobe rRMSE over the representatives' scored angles, kind): the analytic option
    sets (the benchmark's), the calibrated model per budget, the pointwise reference per
    spp.  Per table: analytic bake; calibration + calibrated bake; cells × seconds per
    pair of the reference."""
    models = out["models"]
    reps = models["representative"]
    names = set(reps.values())
    rows = [r for r in models["rows"] if r["case"] in names]
    cells = np.mean([t["cells"] for t in models["tables"].values()])
    pts: dict = {"eval": [], "table": []}
    ch = out["choice"]["overall"]
    bake_analytic = float(np.mean([t["analytic"] for t in models["tables"].values()]))
    for key, err in ch["errors"].items():
        pts["eval"].append(_Point(key, ch["times"][key], err, "analytic"))
    ana = [r["corrected"] for r in rows if r["model"] == "analytic"]
    t_ana = float(np.mean([t["analytic"] for t in models["times"].values()]))
    t_cal = float(np.mean([t["calibrated"] for t in models["times"].values()]))
    pts["table"].append(_Point("analytic (defaults, this scoring)", bake_analytic,
                               float(np.mean(ana)), "analytic"))
    pts["eval"].append(_Point("analytic (defaults, this scoring)", t_ana, float(np.mean(ana)),
                              "analytic"))
    cal_s = {(c["case"], c["samples"]): c["seconds"] for c in models["calibration_seconds"]}
    bake_cal = float(np.mean([t["calibrated"] for t in models["tables"].values()]))
    for budget in models["config"]["budgets"]:
        e = [r["corrected"] for r in rows if r["model"] == "calibrated" and
             r["samples"] == budget]
        calib = float(np.mean([cal_s[(n, budget)] for n in names]))
        label = f"calibrated 2^{int(np.log2(budget))}"
        pts["eval"].append(_Point(label, t_cal, float(np.mean(e)), "calibrated",
                                  {"amortised_over_1e6": t_cal + calib / 1e6}))
        pts["table"].append(_Point(label, calib + bake_cal, float(np.mean(e)), "calibrated"))
    for spp in models["config"]["mc_spp"]:
        r = [x for x in models["mc"] if x["spp"] == spp]
        sec = float(np.mean([x["seconds_per_pair"] for x in r]))
        err = float(np.mean([x["noise"] for x in r]))
        pts["eval"].append(_Point(f"MC {spp} spp", sec, err, "mc"))
        pts["table"].append(_Point(f"MC {spp} spp (extrapolated)", sec * cells, err, "mc"))
    return pts


def plot_models_pareto(out: dict, path) -> bool:
    """error_vs_time_models.png: lobe rRMSE against seconds, per evaluation and per table."""
    if "models" not in out:
        return False
    from .pareto import pareto_front
    from .report import _figure, _save
    pts = pareto_points(out)
    fig = _figure(13, 5)
    axes = fig.subplots(1, 2)
    style = {"analytic": ("tab:blue", "o"), "calibrated": ("tab:red", "D"),
             "mc": ("tab:green", "s")}
    for ax, which, unit in ((axes[0], "eval", "per evaluation"),
                            (axes[1], "table", "per table (calibration + bake)")):
        p = pts[which]
        t = np.array([x.seconds for x in p])
        e = np.array([x.error for x in p]) * 100
        front = pareto_front(t, e)
        for x, ti, ei, on in zip(p, t, e, front):
            colour, marker = style[x.kind]
            ax.scatter([ti], [ei], c=colour, marker=marker, s=50 if on else 18,
                       edgecolors="k" if on else "none", alpha=1.0 if on else 0.5)
            if x.kind != "analytic" or "this scoring" in x.label:
                ax.annotate(x.label, (ti, ei), fontsize=7, xytext=(4, 3),
                            textcoords="offset points")
        order = np.argsort(t[front])
        ax.plot(t[front][order], e[front][order], "k--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"seconds {unit}")
        ax.set_ylabel("mean lobe rRMSE (%)")
        ax.set_title(f"error against run time {unit}")
    _save(fig, Path(path))
    return True


def report_lines(out: dict) -> list:
    """The report's section on the three models (Markdown lines)."""
    if "models" not in out:
        return []
    from .report import _pct, _table
    models = out["models"]
    cfg = models["config"]
    summ = summary(models)
    L = ["## The three models: analytic, calibrated, pointwise Monte Carlo", "",
         "Held out: the calibrated model (docs/calibrated.md) is scored against Monte Carlo "
         "lobes of other seeds than its calibration walks, at the benchmark's angles "
         f"(azimuth 0) and at θ = {', '.join(f'{t:g}°' for t in cfg['extra_theta'])} with "
         "the azimuth halfway between φ nodes; 'node' rows have θ and φ on calibration "
         "nodes, 'between' rows do not.  Scoring: the top lobe exactly (slope-space "
         "points), the rest on the bin quadrature — the analytic rows here are scored the "
         "same way, so they differ from the headline's where its quadrature "
         "under-resolves sharp lobes.  Stacks: every stack at "
         + ", ".join(f"2^{int(np.log2(b))}" for b in cfg["all_budgets"])
         + " walks per node"
         + ("" if set(cfg["budgets"]) <= set(cfg["all_budgets"]) else
            ", one stack per class (the representatives: "
            + ", ".join(models["representative"].values()) + ") at the other budgets")
         + ".", ""]
    head = ["model", "walks / node", "cases", "lobe rRMSE mean", "worst", "albedo err mean",
            "worst", "between nodes: rRMSE mean", "worst"]
    body = []
    for (model, samples), g in sorted(summ.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        a, b = g["all"], g.get("between", {})
        body.append([model, "—" if model == "analytic" else f"2^{int(np.log2(samples))}",
                     a["n"], _pct(a["rrmse_mean"]), _pct(a["rrmse_worst"]),
                     _pct(a["albedo_mean"]), _pct(a["albedo_worst"]),
                     _pct(b.get("rrmse_mean")), _pct(b.get("rrmse_worst"))])
    L += _table(head, body) + [""]
    groups = sorted({g for v in summ.values() for g in v if g not in ("all",)})
    L += ["Per class and angle class (mean / worst):", ""]
    L += _table(["model", "walks / node"] + groups,
                [[m, "—" if m == "analytic" else f"2^{int(np.log2(s))}"]
                 + [f"{_pct(g[k]['rrmse_mean'])} / {_pct(g[k]['rrmse_worst'])}; albedo "
                    f"{_pct(g[k]['albedo_mean'])} / {_pct(g[k]['albedo_worst'])}"
                    if k in g else "" for k in groups]
                 for (m, s), g in sorted(summ.items())]) + [""]
    cs = models["calibration_seconds"]
    L += ["Calibration wall times (s):", ""]
    by_budget: dict = {}
    for c in cs:
        by_budget.setdefault(c["samples"], []).append(c["seconds"])
    L += _table(["walks / node", "stacks", "mean", "max"],
                [[f"2^{int(np.log2(b))}", len(v), f"{np.mean(v):.1f}", f"{np.max(v):.1f}"]
                 for b, v in sorted(by_budget.items())]) + [""]
    L += ["Costs of the class representatives (float32, default options; tables "
          f"{'×'.join(map(str, cfg['table_resolution']))}, isotropic stacks without φh):", ""]
    L += _table(["class", "analytic / eval", "calibrated / eval", "analytic table bake",
                 "calibrated table bake"],
                [[c, f"{models['times'][c]['analytic'] * 1e6:.2f} µs",
                  f"{models['times'][c]['calibrated'] * 1e6:.2f} µs",
                  f"{models['tables'][c]['analytic']:.1f} s",
                  f"{models['tables'][c]['calibrated']:.1f} s"] for c in models["times"]]) \
        + [""]
    L += ["Pointwise Monte Carlo (`mc_evaluate`): relative RMS noise over the lobe and time "
          "per pair:", ""]
    L += _table(["samples / pair", "noise (mean over classes and angles)", "worst",
                 "time / pair"],
                [[spp, _pct(np.mean([x["noise"] for x in models["mc"] if x["spp"] == spp])),
                  _pct(np.max([x["noise"] for x in models["mc"] if x["spp"] == spp])),
                  f"{np.mean([x['seconds_per_pair'] for x in models['mc'] if x['spp'] == spp]) * 1e6:.0f} µs"]
                 for spp in cfg["mc_spp"]]) + [""]
    pts = pareto_points(out)
    for which, title in (("eval", "per evaluation"), ("table", "per table")):
        L += [f"Error against time {title} (`error_vs_time_models.png`):", ""]
        L += _table(["point", "seconds", "lobe rRMSE"],
                    [[x.label, f"{x.seconds:.3g}", _pct(x.error)] for x in
                     sorted(pts[which], key=lambda x: x.seconds)
                     if x.kind != "analytic" or "this scoring" in x.label]) + [""]
    return L


def write_models_report(out: dict, folder) -> list:
    """Add the three models to a written benchmark report (run_accuracy calls it after
    report.write_report): error_vs_time_models.png, and the section of
    :func:`report_lines` in report.md before its "## Availability" section.  Returns the
    files written or changed."""
    if "models" not in out:
        return []
    folder = Path(folder)
    written = []
    if plot_models_pareto(out, folder / "error_vs_time_models.png"):
        written.append("error_vs_time_models.png")
    path = folder / "report.md"
    text = path.read_text() if path.exists() else ""
    section = "\n".join(report_lines(out)) + "\n"
    head, sep, tail = text.partition("## Availability")
    path.write_text(head + section + sep + tail if sep else text + "\n" + section)
    written.append("report.md")
    return written
