"""The accuracy benchmark: the analytic layered model against the Monte Carlo reference,
for every option set, over the material matrix of :mod:`.materials` (issue 6).

Per case (material × incident angle θ, azimuth 0):

1. the reference: :func:`brdfgen.montecarlo.mc_lobe` from w -- binned f cos θ, per-depth
   energies and disc covariances; each deeper lobe's covariance inverted into
   (α_u, α_v, ψ) (:func:`.roughness.lobe_roughness`);
2. per model option set (precision-independent): :func:`brdfgen.lobes` for w -- lobe
   energies and (α_u, α_v, ψ);
3. per option set with precision: ``brdfgen.evaluate`` at the bin quadrature points of
   :mod:`.quadrature` with the viewer fixed at w and the light direction varying (the view
   mode's lobes are driven by the viewer; by reciprocity of the physical BSDF the MC walk
   from w gives the same lobe), cosine-weighted and bin-averaged like mc_lobe.

Run times: the model's OpenCL kernel (the one ``brdfgen.evaluate`` runs, arguments
uploaded once) per direction pair for each option set on one material of each class
(best of ``repeat`` rounds, all materials and sets interleaved so drifting load hits all
alike), and the reference's time for the same kind of pairs with ``mc_evaluate`` at
``reference_samples`` samples per pair, with its noise.  Optional axes, one material per
class: the FGD modes with their LUTs re-baked at other resolutions
(``brdfgen.lut.model_lut(name, resolution)``), and dense tables baked at several
resolutions (``brdfgen.tables``) with the chosen default options.

Why one module of ~630 lines: the benchmark's driver -- configuration, the cases, the
reference cache, the option-set runs and the table/LUT axes -- share one configuration and
one Monte Carlo cache; the metrics, quadrature, report and three-model picture are their
own modules.
"""

from __future__ import annotations

import json
import tempfile
import time
import zlib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import ModelOptions, evaluate, lobes
from ..options import PAPER_DEFAULTS
from ..bench import random_hemisphere
from ..cl.runtime import get_runtime
from ..io import read
from ..lut import model_lut, model_luts, pack_for_device
from ..material import Material, Medium
from ..model import device_brdf, material_args
from ..montecarlo import mc_evaluate, mc_lobe
from ..reference.fresnel import fresnel_conductor, fresnel_dielectric
from ..reference.layered import layered_lobes
from ..tables import bake_table, sample_table, table_spec
from .aggregate import aggregate, case_rows
from .materials import CLASSES, Case, material_matrix
from .metrics import MIN_LOBE_FRACTION, lobe_energy_errors, lobe_rrmse, \
    orientation_error_deg, relative_l1, roughness_error
from .optionsets import OptionSet, all_option_sets, energy_availability
from .pareto import pareto_front, pick_tradeoff, tradeoff_candidates
from .quadrature import lobe_quadrature, needs_lobe_component
from .report import write_report
from .roughness import incident_direction, lobe_roughness, tabulate_disc_variance

__all__ = ["AccuracyConfig", "run_accuracy", "PRESETS", "aggregate", "choose_defaults"]

#: Benchmark sizes.  full: 7 min on the 2-core PoCL machine (13 min with 2^20 walks on a
#: busy machine; most of it is the reference's walks); quick: 1–2 min; test: the test
#: suite's seconds-long version (same code paths).
PRESETS = {
    "full": dict(samples=1 << 19, angles_deg=(0.0, 30.0, 50.0, 65.0, 80.0), n_theta=32,
                 n_phi=64, timing_pairs=1 << 15, repeat=3, reference_pairs=48,
                 table_resolutions=((16, 32, 16, 32), (32, 64, 32, 64), (48, 96, 48, 96)),
                 lut_levels=("8", "16", "default"), models="full"),
    "quick": dict(samples=1 << 18, angles_deg=(0.0, 45.0, 75.0), n_theta=32, n_phi=64,
                  timing_pairs=1 << 14, repeat=2, reference_pairs=16,
                  table_resolutions=((16, 32, 16, 32), (32, 64, 32, 64)),
                  lut_levels=("8", "default"), models="quick"),
    "test": dict(samples=1 << 15, angles_deg=(0.0, 60.0), n_theta=16, n_phi=32,
                 timing_pairs=1 << 11, repeat=1, reference_pairs=4, reference_samples=128,
                 table_resolutions=((8, 16, 8, 16),), lut_levels=("8", "default")),
}


#: LUT resolutions of the LUT-resolution axis: name -> (FGD (μ, α, η, κ), TIR (μ, α, η))
#: sample counts; None = the LUT package's own default (brdfgen.lut.model_lut).
LUT_LEVELS = {
    "8": ((8, 8, 9, 8), (8, 8, 12)),
    "16": ((16, 16, 18, 16), (16, 16, 24)),
    "default": (None, None),
}


@dataclass
class AccuracyConfig:
    """Sizes of one benchmark run.

    size: material matrix ("full", "quick", "test"); samples: MC walks per case
    (material × angle); angles_deg: incident polar angles; n_theta, n_phi: lobe bins
    (mc_lobe's); refine: quadrature density factor; timing_pairs: direction pairs per
    timed evaluation; repeat: timing repetitions (best kept); reference_pairs,
    reference_samples: the MC reference's timed pointwise evaluation; table_resolutions:
    table sizes of the table-resolution axis (() skips it); lut_levels: names of
    :data:`LUT_LEVELS` for the LUT-resolution axis (() skips it); precisions; energies (None:
    every available energy mode); seed; device: OpenCL device spec; cases: an explicit
    case list instead of the size's matrix."""

    size: str = "full"
    samples: int = 1 << 19
    angles_deg: tuple = (0.0, 30.0, 50.0, 65.0, 80.0)
    n_theta: int = 32
    n_phi: int = 64
    refine: float = 1.0
    timing_pairs: int = 1 << 15
    repeat: int = 3
    reference_pairs: int = 48
    reference_samples: int = 1024
    table_resolutions: tuple = ()
    lut_levels: tuple = ()
    precisions: tuple = ("float32", "float64")
    energies: tuple | None = None
    seed: int = 0
    device: str | None = None
    cases: list | None = field(default=None, repr=False)
    #: the calibrated model and the pointwise reference on the same picture
    #: (:mod:`.models`): a name of models.MODELS_PRESETS or a dict of ModelsConfig
    #: fields; None skips them
    models: str | dict | None = None

    @classmethod
    def preset(cls, size: str, **overrides) -> "AccuracyConfig":
        """The configuration of a named size with some fields overridden (None values are
        ignored, so command-line defaults pass through)."""
        base = dict(PRESETS[size], size=size)
        base.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**base)

    def to_json(self) -> dict:
        d = asdict(replace(self, cases=None))
        d.pop("cases")
        if self.cases is not None:                # a subset of the size's matrix
            d["case_names"] = [c.name for c in self.cases]
        return d


def _case_seed(material_json: str, theta: float, seed: int) -> int:
    """A case's MC seed: a checksum of the physical material and angle, so a case draws
    the same walks whichever matrix it is part of."""
    return (zlib.crc32(f"{material_json}|{theta:.6g}".encode()) + 7919 * seed) % (1 << 63)


def _top_only(material):
    """The material's top interface alone (lobe 0's exact counterpart)."""
    return Material([material.layers[0]], name=f"{material.name}_top")


def _narrowest_alpha(material, model_lobes) -> float:
    """Smallest α among the material's interfaces and the model's lobes (sets the
    quadrature's resolution at the specular peak)."""
    a = [min(i.alpha_x, i.alpha_y) for i in material.interfaces]
    for set_lobes in model_lobes:
        a += [lb.alpha_v for lb in set_lobes if np.sum(lb.energy) > 0]
    return max(min(a), 1e-4)


#: Options whose lobes size the quadrature (the paper's statistical lobes, both s modes):
#: every model is integrated on the same points.
PROBE_OPTIONS = ({"lobes": "statistical", "energy": "fgd", "s_mode": "normal", "cosine": "half"},
                 {"lobes": "statistical", "energy": "fgd", "s_mode": "angular", "cosine": "half"})


def case_quadrature(material, w, cfg):
    """The bin quadrature of one case (:func:`.quadrature.lobe_quadrature`): the grid
    refined for the narrowest lobe at the specular peak, plus a lobe component for the
    top interface's exact lobe and each probe lobe that is sharp and anisotropic."""
    probe = [lobes(material, w, o) for o in PROBE_OPTIONS]
    top = material.interfaces[0]
    sharp = [(top.alpha_x, top.alpha_y, np.radians(top.rotation_deg))]
    for lb in probe:
        sharp += [(x.alpha_u, x.alpha_v, np.radians(x.orientation_deg)) for x in lb[1:]
                  if np.sum(x.energy) > 0]
    sharp = list(dict.fromkeys((round(a, 6), round(b, 6), round(p, 6)) for a, b, p in sharp
                               if needs_lobe_component(a, b)))
    return lobe_quadrature(w, _narrowest_alpha(material, probe), cfg.n_theta, cfg.n_phi,
                           cfg.refine, lobes=sharp)


def _mc_case(material, w, cfg, seed):
    t0 = time.perf_counter()
    r = mc_lobe(material, w, n_theta=cfg.n_theta, n_phi=cfg.n_phi, samples=cfg.samples,
                seed=seed, device=cfg.device)
    r["seconds"] = time.perf_counter() - t0
    return r


def _top_fresnel(material):
    """Channel-mean Fresnel of the top interface as a function of cos θd: the weight
    of MC lobe 0, which is the top interface's own exact reflection."""
    top = material.interfaces[0]
    eta, k = np.array(top.eta), np.array(top.k)
    if top.is_conductor:
        return lambda c: np.mean(fresnel_conductor(c[:, None], eta, k), axis=-1)
    return lambda c: fresnel_dielectric(c, eta[0])


def _lobe0_is_top(material) -> bool:
    """Whether MC depth class 0 is the top interface's reflection alone: not when a
    scattering medium lies under it (paths it turns back before they reach the next
    interface count for class 0, docs/montecarlo.md)."""
    below = material.layers[1] if len(material.layers) > 1 else None
    return not (isinstance(below, Medium) and below.sigma_s > 0)


def _mc_roughness(r, w, table, material):
    """MC lobe roughness per depth class (None where the class carries too little).

    Deeper lobes are inverted against a constant-weight GGX lobe -- the model renders
    lobe k as e_k D G2 with a constant e_k, so that is the α it should match.  Lobe 0 is
    inverted with the top interface's Fresnel as the weight, so it must return the top
    interface's α exactly: a check of the inversion at every angle (the Fresnel weight
    alone narrows a dielectric's lobe by a third at 60°)."""
    total = np.sum(r["energy"])
    out = []
    for k in range(r["energy"].shape[0]):
        if np.sum(r["energy"][k]) < MIN_LOBE_FRACTION * total or r["count"][k] < 100:
            out.append(None)
            continue
        lr = lobe_roughness(r["cov"][k], r["cov_se"][k], w, table,
                            fresnel=_top_fresnel(material) if k == 0 else None)
        out.append(asdict(lr))
    return out


def _model_lobe_stats(material, w, model_opts, exact_top_albedo):
    """Lobe energies (K, 3) and (α_u, α_v, ψ) lists of one model option set for w; with
    exact_top the top lobe's energy is the exact interface albedo (the model then
    renders the exact microfacet lobe, not a statistical one)."""
    lb = lobes(material, w, model_opts)
    energy = np.array([x.energy for x in lb])
    if model_opts.exact_top:
        energy[0] = exact_top_albedo
    return lb, energy


#: A lobe counts as anisotropic (has an orientation) when α_u/α_v exceeds this.
ANISOTROPIC_RATIO = 1.25


def _width_errors(model_lobes, mc_rough, mc_energy):
    """Energy-weighted mean relative α error and orientation error (degrees) over the
    deeper lobes (k ≥ 1) the inversion resolved; per-lobe lists alongside."""
    errs, oris, wts, owts = [], [], [], []
    per = []
    for k in range(1, len(model_lobes)):
        m = mc_rough[k]
        if m is None or not m["in_range"]:
            per.append(None)
            continue
        lb = model_lobes[k]
        e = 0.5 * (roughness_error(lb.alpha_u, m["alpha_u"])
                   + roughness_error(lb.alpha_v, m["alpha_v"]))
        # an axis angle means something only where both lobes have a long axis
        both = m["anisotropic"] and lb.alpha_u > ANISOTROPIC_RATIO * lb.alpha_v
        o = orientation_error_deg(lb.orientation_deg, m["orientation_deg"]) if both \
            else float("nan")
        per.append({"alpha": e, "orientation_deg": o})
        wk = float(np.sum(mc_energy[k]))
        errs.append(e)
        wts.append(wk)
        if np.isfinite(o):
            oris.append(o)
            owts.append(wk)
    width = float(np.average(errs, weights=wts)) if wts else float("nan")
    orient = float(np.average(oris, weights=owts)) if owts else float("nan")
    return width, orient, per


def evaluate_material(case: Case, cfg: AccuracyConfig, option_sets, table, mc_cache) -> list:
    """All per-case results of one material (one dict per incident angle): the MC
    reference (cached in ``mc_cache`` by physical material and angle), the model's lobe
    statistics per model option set, its binned-lobe errors per option set."""
    material = Material.from_dict(case.material, name=case.name)
    key = material.canonical_json()
    models = {}
    for s in option_sets:
        models.setdefault(s.model_key, s.options)
    top = _top_only(material)
    out, dirs, views, quads = [], [], [], []
    for theta in cfg.angles_deg:
        w = incident_direction(theta)
        ck = (key, float(theta), cfg.samples, cfg.n_theta, cfg.n_phi)
        if ck not in mc_cache:
            r = _mc_case(material, w, cfg, _case_seed(key, theta, cfg.seed))
            r["roughness"] = _mc_roughness(r, w, table, material)
            mc_cache[ck] = r
        r = mc_cache[ck]
        q = case_quadrature(material, w, cfg)
        g_top = evaluate(top, q.directions, w, backend="numpy") * q.directions[:, 2:3]
        top_albedo = q.integral(g_top)
        res = {"case": case.name, "class": case.klass, "group": case.group,
               "params": case.params, "theta_deg": float(theta), "points": q.size,
               "top_alpha": [material.interfaces[0].alpha_x, material.interfaces[0].alpha_y],
               "lobe0_is_top": _lobe0_is_top(material),
               "mc": {"albedo": r["albedo"].tolist(), "albedo_se": r["albedo_se"].tolist(),
                      "energy": r["energy"].tolist(), "energy_se": r["energy_se"].tolist(),
                      "roughness": r["roughness"], "samples": r["samples"],
                      "seconds": r["seconds"]},
               "exact_top_albedo": top_albedo.tolist(), "models": {}, "sets": {}}
        for mk, opts in models.items():
            lb, energy = _model_lobe_stats(material, w, opts, top_albedo)
            per, agg = lobe_energy_errors(energy, r["energy"])
            width, orient, per_w = _width_errors(lb, r["roughness"], r["energy"])
            res["models"][mk] = {
                "energy": energy.tolist(), "alpha_u": [x.alpha_u for x in lb],
                "alpha_v": [x.alpha_v for x in lb],
                "orientation_deg": [x.orientation_deg for x in lb],
                "lobe_energy_err": [None if not np.isfinite(x) else float(x) for x in per],
                "lobe_energy_err_total": agg, "width_err": width, "orientation_err": orient,
                "width_lobes": per_w}
        out.append(res)
        dirs.append(q.directions)
        views.append(np.broadcast_to(w, q.directions.shape))
        quads.append((q, r))
    wi_all, wo_all = np.concatenate(dirs), np.concatenate(views)
    bounds = np.cumsum([0] + [d.shape[0] for d in dirs])
    for s in option_sets:
        f = evaluate(material, wi_all, wo_all, options=s.options, precision=s.precision,
                     device=cfg.device).astype(np.float64)
        g = f * wi_all[:, 2:3]
        for i, (q, r) in enumerate(quads):
            b = q.bin_average(g[bounds[i]:bounds[i + 1]])
            alb = np.sum(b * q.solid_angle[..., None], axis=(0, 1))
            rm = lobe_rrmse(b, r["values"], r["stderr"], q.solid_angle)
            out[i]["sets"][s.key] = {"albedo": alb.tolist(),
                                     "albedo_err": relative_l1(alb, r["albedo"]),
                                     **rm}
    return out


# -- run times --------------------------------------------------------------------------
def _random_pairs(n, seed):
    """n (wi, wo) pairs uniform on the upper hemisphere (fixed seed)."""
    rng = np.random.default_rng(seed)
    return random_hemisphere(rng, n), random_hemisphere(rng, n)


def _kernel_eval(material, options, precision, device, luts=None):
    """A function (wi, wo) -> f of the layered model's kernel with its arguments (layers,
    LUTs) uploaded once -- what a table bake or a long-running user pays per pair;
    ``brdfgen.evaluate`` repacks and uploads the LUTs on every call."""
    luts = model_luts(options) if luts is None else luts
    args = material_args(material, options, get_runtime(device), precision, luts)
    return lambda wi, wo: device_brdf(material, wi, wo, options, precision, device, args=args)


def time_option_sets(materials: dict, option_sets, cfg) -> dict:
    """Seconds per direction pair of the model's kernel for each material (name ->
    Material) and option set: {name: {set key: seconds}}.  Best of cfg.repeat rounds over
    cfg.timing_pairs random pairs, transfers included; every round runs all materials and
    sets in turn, so a burst of load from elsewhere on the machine costs one sample of
    many sets instead of every sample of one."""
    wi, wo = _random_pairs(cfg.timing_pairs, seed=3)
    runs = {(name, s.key): _kernel_eval(m, s.options, s.precision, cfg.device)
            for name, m in materials.items() for s in option_sets}
    for run in runs.values():
        # warm-up at the timed size: kernel build and PoCL's specialisation of a kernel
        # per launch size (a first launch of a new size is ~40× slower)
        run(wi, wo)
    best = {name: {} for name in materials}
    for _ in range(max(1, cfg.repeat)):
        for (name, key), run in runs.items():
            t0 = time.perf_counter()
            run(wi, wo)
            dt = (time.perf_counter() - t0) / cfg.timing_pairs
            best[name][key] = min(best[name].get(key, np.inf), dt)
    return best


def time_reference(material, cfg) -> dict:
    """The MC reference on the same kind of work: seconds per direction pair of
    mc_evaluate at cfg.reference_samples samples, and the median relative standard error
    it reaches there."""
    wi, wo = _random_pairs(cfg.reference_pairs, seed=5)
    dt = np.inf
    for _ in range(2):     # the first launch of a size builds and specialises the kernel
        t0 = time.perf_counter()
        f, se = mc_evaluate(material, wi, wo, samples=cfg.reference_samples, seed=1,
                            device=cfg.device)
        dt = min(dt, time.perf_counter() - t0)
    ok = f > 1e-6
    noise = float(np.median(se[ok] / f[ok])) if np.any(ok) else float("nan")
    return {"seconds_per_pair": dt / cfg.reference_pairs, "samples": cfg.reference_samples,
            "median_relative_se": noise}


# -- defaults -------------------------------------------------------------------------
def _precision_preference(keys):
    """0 for float32 sets, 1 for float64: the precision changes no error beyond 1e-4, so
    between sets the clock cannot separate, float32 (half the memory and bandwidth of a
    table) is preferred."""
    return np.array([0 if k.endswith("/f32") else 1 for k in keys])


def choose_defaults(per_class, times, classes, keys, metric="corrected") -> dict:
    """Best trade-off per material class and overall (:func:`.pareto.pick_tradeoff` on
    the class-mean ``metric`` against the class's time per evaluation, float32
    preferred among sets the margins cannot separate; overall: the mean over classes of
    both, so every class counts alike).  Each entry lists the pick, its error and time,
    the Pareto front and the candidates (equal to the pick within the margins)."""
    out = {}
    pref = _precision_preference(keys)
    err_cls = {c: np.array([per_class[k].get((c,), {}).get(metric, np.nan) for k in keys])
               for c in classes}
    t_cls = {c: np.array([times[c].get(k, np.nan) for k in keys]) for c in classes}

    def entry(t, e):
        i = pick_tradeoff(t, e, pref)
        return {"set": keys[i], "error": float(e[i]), "seconds_per_eval": float(t[i]),
                "front": [keys[j] for j in np.flatnonzero(pareto_front(t, e))],
                "candidates": [keys[j] for j in tradeoff_candidates(t, e)]}
    for c in classes:
        if np.all(~np.isfinite(err_cls[c])):
            continue
        out[c] = entry(t_cls[c], err_cls[c])
    present = [c for c in classes if c in out]
    e_all = np.nanmean(np.array([err_cls[c] for c in present]), axis=0)
    t_all = np.nanmean(np.array([t_cls[c] for c in present]), axis=0)
    out["overall"] = {**entry(t_all, e_all), "errors": dict(zip(keys, map(float, e_all))),
                      "times": dict(zip(keys, map(float, t_all)))}
    return out


# -- table-resolution axis --------------------------------------------------------------
def table_resolution_axis(cases_by_class, option_set, cfg, mc_cache, log=print) -> list:
    """Lobe errors of dense tables baked at each of cfg.table_resolutions (Rusinkiewicz,
    the table package's defaults otherwise) for one material per class, sampled at the
    quadrature points, against the same MC lobes; each row names the option set
    ("set")."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="brdfgen_accuracy_") as tmp:
        for klass, case in cases_by_class.items():
            m = Material.from_dict(case.material, name=case.name)
            key = m.canonical_json()
            for res in cfg.table_resolutions:
                path = Path(tmp) / f"{case.name}_{'x'.join(map(str, res))}.npy"
                spec = table_spec(m, res, options=option_set.options, device=cfg.device)
                t0 = time.perf_counter()
                bake_table(m, spec, path, "npy", options=option_set.options,
                           precision=option_set.precision, device=cfg.device, progress=False)
                bake_s = time.perf_counter() - t0
                ds = read(path)
                errs, alb = [], []
                for theta in cfg.angles_deg:
                    r = mc_cache[(key, float(theta), cfg.samples, cfg.n_theta, cfg.n_phi)]
                    w = incident_direction(theta)
                    q = case_quadrature(m, w, cfg)
                    f = sample_table(ds, q.directions, np.broadcast_to(w, q.directions.shape))
                    b = q.bin_average(np.asarray(f, np.float64) * q.directions[:, 2:3])
                    errs.append(lobe_rrmse(b, r["values"], r["stderr"],
                                           q.solid_angle)["corrected"])
                    alb.append(relative_l1(np.sum(b * q.solid_angle[..., None], axis=(0, 1)),
                                           r["albedo"]))
                rows.append({"set": option_set.key, "class": klass, "case": case.name,
                             "resolution": list(res),
                             "cells": spec.n_cells, "shape": list(spec.shape),
                             "bake_seconds": bake_s, "corrected": float(np.mean(errs)),
                             "albedo_err": float(np.mean(alb)),
                             "by_angle": [float(e) for e in errs]})
                log(f"  table {case.name} {spec.describe()}: lobe rRMSE "
                    f"{np.mean(errs):.3f} (bake {bake_s:.1f} s)")
                path.unlink()
    return rows


def lut_resolution_axis(cases_by_class, option_sets, cfg, mc_cache, log=print) -> list:
    """Errors of the FGD energy modes with their LUTs baked at each resolution of
    cfg.lut_levels (brdfgen.lut.model_lut(name, resolution)), for one material per class
    at every angle: the lobe rRMSE and albedo error of the kernel's BRDF and the lobe
    energies of the twin's recursion, against the same MC lobes.  option_sets: the sets
    to run (one per FGD energy mode)."""
    rows = []
    for level in cfg.lut_levels:
        fgd_res, tir_res = LUT_LEVELS[level]
        fgd = model_lut("fgd", resolution=fgd_res, device=cfg.device)
        tir = model_lut("tir", resolution=tir_res, device=cfg.device)
        luts = {"fgd": pack_for_device(fgd), "tir": pack_for_device(tir)}
        for s in option_sets:
            for klass, case in cases_by_class.items():
                m = Material.from_dict(case.material, name=case.name)
                run = _kernel_eval(m, s.options, s.precision, cfg.device, luts)
                errs, albs, lob = [], [], []
                for theta in cfg.angles_deg:
                    r = mc_cache[(m.canonical_json(), float(theta), cfg.samples, cfg.n_theta,
                                  cfg.n_phi)]
                    w = incident_direction(theta)
                    energy, _ = layered_lobes(m.pack(), np.array([w[2]]), s.options.bits(),
                                              luts["fgd"], luts["tir"])
                    energy = energy[0]
                    q = case_quadrature(m, w, cfg)
                    f = run(q.directions, np.ascontiguousarray(
                        np.broadcast_to(w, q.directions.shape))).astype(np.float64)
                    b = q.bin_average(f * q.directions[:, 2:3])
                    if s.options.exact_top:
                        energy[0] = q.integral(evaluate(_top_only(m), q.directions, w,
                                                        backend="numpy")
                                               * q.directions[:, 2:3])
                    errs.append(lobe_rrmse(b, r["values"], r["stderr"], q.solid_angle)
                                ["corrected"])
                    albs.append(relative_l1(np.sum(b * q.solid_angle[..., None], axis=(0, 1)),
                                            r["albedo"]))
                    lob.append(lobe_energy_errors(energy, r["energy"])[1])
                rows.append({"level": level, "set": s.key, "class": klass, "case": case.name,
                             "fgd_shape": list(fgd.data.shape[:-1]),
                             "tir_shape": list(tir.data.shape[:-1]),
                             "corrected": float(np.mean(errs)),
                             "albedo_err": float(np.mean(albs)),
                             "lobe_energy_err": float(np.mean(lob))})
            log(f"  LUT level {level} (FGD {'×'.join(map(str, fgd.data.shape[:-1]))}, TIR "
                f"{'×'.join(map(str, tir.data.shape[:-1]))}), {s.key}: lobe rRMSE "
                f"{np.mean([x['corrected'] for x in rows[-len(cases_by_class):]]):.3f}")
    return rows


def _best_per_energy(choice, option_sets, energies):
    """The best trade-off option set of each FGD energy mode (the overall rule of
    :func:`choose_defaults` restricted to that mode's sets)."""
    out = []
    ov = choice["overall"]
    for e in energies:
        # the LUT axis re-bakes the FGD / TIR LUTs of the statistical lobes
        sets = [s for s in option_sets if s.options.energy == e
                and s.options.lobes == "statistical"]
        if sets:
            i = pick_tradeoff([ov["times"][s.key] for s in sets],
                              [ov["errors"][s.key] for s in sets],
                              _precision_preference([s.key for s in sets]))
            out.append(sets[i])
    return out


# -- the whole run ----------------------------------------------------------------------
def run_accuracy(cfg: AccuracyConfig, output, log=print) -> dict:
    """Run the benchmark of ``cfg`` and write its report into the folder ``output``
    (created): report.md, results.json and the PNG plots.  Returns the results dict."""
    t_start = time.perf_counter()
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    rt = get_runtime(cfg.device)
    availability = energy_availability(device=cfg.device)
    energies = tuple(e for e in (cfg.energies or availability) if availability.get(e) is None)
    precisions = tuple(p for p in cfg.precisions if p != "float64" or rt.has_fp64)
    option_sets = all_option_sets(energies, precisions)
    keys = [s.key for s in option_sets]
    cases = cfg.cases if cfg.cases is not None else material_matrix(cfg.size)
    log(f"accuracy benchmark ({cfg.size}): {len(cases)} materials × {len(cfg.angles_deg)} "
        f"angles, {len(option_sets)} option sets, {cfg.samples} MC walks per case, "
        f"device {rt.name}")
    for e, why in availability.items():
        if why is not None:
            log(f"  energy={e}: not available ({why})")
    t0 = time.perf_counter()
    table = tabulate_disc_variance(cfg.angles_deg)
    t_table = time.perf_counter() - t0
    results, mc_cache = [], {}
    from ..progress import Progress
    with Progress(len(cases), "accuracy benchmark", unit="materials") as bar:
        for i, case in enumerate(cases):
            t0 = time.perf_counter()
            results += evaluate_material(case, cfg, option_sets, table, mc_cache)
            bar.log(log, f"  [{i + 1}/{len(cases)}] {case.name} ({case.klass}): "
                    f"{time.perf_counter() - t0:.1f} s")
            bar.advance()
    classes = [c for c in CLASSES if any(cs.klass == c for cs in cases)]
    representative = {c: next(cs for cs in cases if cs.klass == c) for c in classes}
    rep_materials = {c: Material.from_dict(cs.material, name=cs.name)
                     for c, cs in representative.items()}
    times = time_option_sets(rep_materials, option_sets, cfg)
    reference = {}
    for c, m in rep_materials.items():
        reference[c] = time_reference(m, cfg)
        log(f"  timed {m.name}: {min(times[c].values()) * 1e6:.2f} µs/eval analytic, "
            f"{reference[c]['seconds_per_pair'] * 1e6:.0f} µs/eval MC")
    rows = case_rows(results, option_sets)
    per_class = aggregate(rows, keys, ("class",))
    choice = choose_defaults(per_class, times, classes, keys)
    lut_rows = []
    fgd_modes = [e for e in energies if e != "fresnel"]
    if cfg.lut_levels and fgd_modes:
        lut_rows = lut_resolution_axis(representative,
                                       _best_per_energy(choice, option_sets, fgd_modes), cfg,
                                       mc_cache, log)
    tables = []
    if cfg.table_resolutions:
        best = next(s for s in option_sets if s.key == choice["overall"]["set"])
        # and the paper's model (the previous defaults) at the same precision: the bake
        # time per table of both on the Pareto's other axis
        paper = OptionSet(PAPER_DEFAULTS, best.precision)
        for s in [best] + ([paper] if paper.key != best.key and paper.key in keys else []):
            tables += table_resolution_axis(representative, s, cfg, mc_cache, log)
    models = None
    if cfg.models is not None:
        from .models import run_models
        models = run_models(cases, representative, cfg, mc_cache, _case_seed, log)
    out = {
        "config": cfg.to_json(), "device": rt.name, "availability": availability,
        "option_sets": [{"key": s.key, "model": s.model_key, **s.options.to_dict(),
                         "precision": s.precision} for s in option_sets],
        "classes": classes, "representative": {c: cs.name for c, cs in representative.items()},
        "cases": results, "rows": rows, "times": times, "reference": reference,
        "choice": choice, "tables": tables,
        "roughness_table": table.to_json(), "roughness_table_seconds": t_table,
        "luts": lut_rows,
    }
    if models is not None:
        out["models"] = models
    out["wall_seconds"] = time.perf_counter() - t_start
    # the results first: a report that fails to draw loses no measurement
    (output / "results.json").write_text(json.dumps(_jsonable(out), indent=1))
    write_report(out, output)
    if models is not None:
        from .models import write_models_report
        write_models_report(out, output)
    log(f"report written to {output} ({out['wall_seconds']:.0f} s)")
    return out


def _jsonable(x):
    """Plain JSON types (tuple keys joined, NaN → null)."""
    if isinstance(x, dict):
        return {("|".join(map(str, k)) if isinstance(k, tuple) else str(k)): _jsonable(v)
                for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x
