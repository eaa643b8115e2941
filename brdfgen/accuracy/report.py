"""The accuracy benchmark's report: Markdown tables and PNG plots (matplotlib's Agg
canvas through :class:`matplotlib.figure.Figure`, no pyplot state), written atomically.

Why one module of ~680 lines: every table and plot of the report reads the same result
document and shares its formatting and colour choices; split by section, each part would
repeat that plumbing.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_write_bytes
from ..options import ModelOptions
from .aggregate import aggregate
from .optionsets import OptionSet
from .pareto import pareto_front

__all__ = ["write_report", "PLOTS"]

#: The plots a full report has (some are skipped when their sweep is not in the matrix).
PLOTS = ("error_vs_time.png", "error_vs_angle.png", "error_map_coat_base.png",
         "error_rotation.png", "roughness.png", "table_resolution.png", "lut_resolution.png")
METRIC_LABELS = {
    "corrected": "lobe rRMSE", "albedo_err": "albedo err", "lobe_energy_err": "lobe-energy err",
    "width_err": "α err", "orientation_err": "orient. err",
}


def _pct(x, digits=1) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{100.0 * x:.{digits}f} %"


def _deg(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.1f}°"


def _us(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x * 1e6:.2f} µs"


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(path, buf.getvalue())


def _figure(w, h):
    # matplotlib is an optional dependency of the report's plots
    from matplotlib.figure import Figure
    return Figure(figsize=(w, h), layout="constrained")


def _current_default_key(out) -> str | None:
    """Key of today's defaults: ModelOptions() at evaluate()'s float64."""
    k = OptionSet(ModelOptions(), "float64").key
    return k if any(s["key"] == k for s in out["option_sets"]) else None


def _paper_defaults_key(out) -> str | None:
    """Key of PAPER_DEFAULTS (the previous defaults, the benchmark's anchor) at float64."""
    from ..options import PAPER_DEFAULTS
    k = OptionSet(PAPER_DEFAULTS, "float64").key
    return k if any(s["key"] == k for s in out["option_sets"]) else None


def _options_call(o: dict) -> str:
    """The ModelOptions(...) call of an option-set record of out["option_sets"]."""
    if o["lobes"] == "refracted":
        names = ("lobes", "energy", "s_mode", "trapped")
    else:
        names = ("lobes", "energy", "s_mode", "cosine", "exact_top")
    return "ModelOptions(" + ", ".join(
        f"{n}={o[n]!r}" if isinstance(o[n], str) else f"{n}={o[n]}" for n in names) + ")"


def _set_style(key):
    """(colour, marker, filled) of an option set in the scatter plots: colour = energy,
    marker = s mode × cosine, filled = exact top; float64 drawn larger."""
    energy, s, c, top, prec = key.split("/")
    colour = {"fresnel": "tab:blue", "fgd": "tab:orange", "fgd_tir": "tab:green"}[energy]
    if c.startswith("refr"):
        # the refracted lobes: stars / Xs (measured spread, its 2×2 or RMS Jacobian),
        # pentagons / crosses (Belcour's s)
        marker = {"measured": "*", "measured_rms": "X", "angular": "p", "normal": "P"}[s]
        return colour, marker, c == "refr", 140 if prec == "f64" else 80
    marker = {("normal", "view"): "o", ("angular", "view"): "s", ("normal", "half"): "^",
              ("angular", "half"): "D"}[(s, c)]
    return colour, marker, top == "top", 70 if prec == "f64" else 35


# -- plots ------------------------------------------------------------------------------
def plot_error_vs_time(out, path):
    ch = out["choice"]["overall"]
    keys = [s["key"] for s in out["option_sets"]]
    t = np.array([ch["times"][k] for k in keys]) * 1e6
    agg = aggregate(out["rows"], keys, ())
    metrics = ("corrected", "albedo_err", "lobe_energy_err")
    fig = _figure(15, 5)
    axes = fig.subplots(1, len(metrics))
    for ax, metric in zip(axes, metrics):
        e = np.array([ch["errors"][k] if metric == "corrected" else agg[k][()][metric]
                      for k in keys]) * 100
        for k, ti, ei in zip(keys, t, e):
            colour, marker, filled, size = _set_style(k)
            ax.scatter([ti], [ei], s=size, marker=marker, edgecolors=colour,
                       facecolors=colour if filled else "none", linewidths=1.2)
        front = pareto_front(t, e)
        order = np.argsort(t[front])
        ax.plot(t[front][order], e[front][order], "k--", lw=1, label="Pareto front")
        for k, ti, ei in zip(np.array(keys)[front], t[front], e[front]):
            ax.annotate(k, (ti, ei), fontsize=6, xytext=(3, 3), textcoords="offset points")
        if ch["set"] in keys:
            i = keys.index(ch["set"])
            ax.scatter([t[i]], [e[i]], s=250, facecolors="none", edgecolors="red", lw=2,
                       label=f"chosen: {ch['set']}")
        ax.set_xlabel("analytic run time per evaluation [µs] (mean over classes)")
        ax.set_ylabel(f"{METRIC_LABELS[metric]} [%] (mean over "
                      f"{'classes' if metric == 'corrected' else 'cases'})")
        ax.set_title(f"{METRIC_LABELS[metric]} vs run time")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle("One point per option set — colour: energy (blue fresnel, orange fgd, green "
                 "fgd_tir); marker: s mode/cosine (○ normal/view, □ angular/view, △ normal/"
                 "half, ◇ angular/half; refracted lobes ★ measured, ⬟ angular, ✚ normal, hollow: "
                 "no trapped light); filled: exact top; large: float64", fontsize=9)
    _save(fig, path)


def plot_error_vs_angle(out, path):
    keys = [s["key"] for s in out["option_sets"]]
    chosen = out["choice"]["overall"]["set"]
    prec = chosen.rsplit("/", 1)[1]
    shown = [k for k in keys if k.endswith(prec)]
    by_angle = aggregate(out["rows"], shown, ("theta_deg",))
    angles = sorted({r["theta_deg"] for r in out["rows"]})
    fig = _figure(16, 5)
    axes = fig.subplots(1, 3)
    for metric, ax in zip(("corrected", "albedo_err"), axes[:2]):
        for k in shown:
            y = [by_angle[k].get((a,), {}).get(metric, np.nan) * 100 for a in angles]
            colour, marker, filled, _ = _set_style(k)
            ax.plot(angles, y, marker=marker, color=colour, ls="-" if filled else ":",
                    lw=2.5 if k == chosen else 1, label=k.rsplit("/", 1)[0])
        ax.set_xlabel("incident angle θ [deg]")
        ax.set_ylabel(f"{METRIC_LABELS[metric]} [%] (mean over all cases)")
        ax.set_title(f"{METRIC_LABELS[metric]} vs incident angle ({prec})")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=2)
    by_ca = aggregate(out["rows"], [chosen], ("class", "theta_deg"))[chosen]
    for c in out["classes"]:
        y = [by_ca.get((c, a), {}).get("corrected", np.nan) * 100 for a in angles]
        axes[2].plot(angles, y, marker="o", label=c)
    axes[2].set_xlabel("incident angle θ [deg]")
    axes[2].set_ylabel("lobe rRMSE [%]")
    axes[2].set_title(f"chosen set {chosen}, per material class")
    axes[2].legend(fontsize=7)
    axes[2].grid(alpha=0.3)
    _save(fig, path)


def _coat_base_grid(out, key, metric):
    res = [r for r in out["cases"] if r["group"] == "coat_base"]
    coats = sorted({tuple(r["params"]["coat_alpha"]) for r in res})
    bases = sorted({r["params"]["base_alpha"] for r in res})
    angles = sorted({r["theta_deg"] for r in res})
    grid = np.full((len(angles), len(coats), len(bases)), np.nan)
    model = key.rsplit("/", 1)[0]
    for r in res:
        i = angles.index(r["theta_deg"])
        j = coats.index(tuple(r["params"]["coat_alpha"]))
        k = bases.index(r["params"]["base_alpha"])
        if metric in ("corrected", "albedo_err"):
            grid[i, j, k] = r["sets"][key][metric]
        elif metric == "base_alpha_err":
            wl = r["models"][model]["width_lobes"]
            grid[i, j, k] = wl[0]["alpha"] if wl and wl[0] else np.nan
        else:
            grid[i, j, k] = r["models"][model][metric]
    return coats, bases, angles, grid


def plot_coat_base_map(out, path) -> bool:
    res = [r for r in out["cases"] if r["group"] == "coat_base"]
    if len({tuple(r["params"]["coat_alpha"]) for r in res}) < 2:
        return False
    key = out["choice"]["overall"]["set"]
    metrics = ("corrected", "albedo_err", "lobe_energy_err_total", "base_alpha_err")
    titles = ("lobe rRMSE", "albedo err", "lobe-energy err", "base lobe α err")
    coats, bases, angles, _ = _coat_base_grid(out, key, "corrected")
    fig = _figure(3.2 * len(angles), 2.6 * len(metrics))
    axes = np.atleast_2d(fig.subplots(len(metrics), len(angles), squeeze=False))
    for row, (metric, title) in enumerate(zip(metrics, titles)):
        _, _, _, grid = _coat_base_grid(out, key, metric)
        vmax = np.nanmax(grid) * 100 if np.any(np.isfinite(grid)) else 1.0
        for col, a in enumerate(angles):
            ax = axes[row, col]
            im = ax.imshow(grid[col] * 100, origin="lower", cmap="viridis", vmin=0, vmax=vmax,
                           aspect="auto")
            for j in range(len(coats)):
                for k in range(len(bases)):
                    v = grid[col, j, k] * 100
                    if np.isfinite(v):
                        ax.text(k, j, f"{v:.0f}", ha="center", va="center", fontsize=7,
                                color="w" if v < 0.6 * vmax else "k")
            ax.set_xticks(range(len(bases)), [f"{b:g}" for b in bases], fontsize=7)
            ax.set_yticks(range(len(coats)), [f"({c[0]:g},{c[1]:g})" for c in coats],
                          fontsize=7)
            if row == len(metrics) - 1:
                ax.set_xlabel("base α (gold)")
            if col == 0:
                ax.set_ylabel(f"{title}\ncoat (αx, αy)")
            if row == 0:
                ax.set_title(f"θ = {a:g}°")
        fig.colorbar(im, ax=axes[row, :].tolist(), label=f"{title} [%]", shrink=0.9)
    fig.suptitle(f"Yamaguchi et al. 2019 sweep: IOR 1.5 coat over gold, set {key} "
                 "(numbers in %)", fontsize=10)
    _save(fig, path)
    return True


def plot_rotation(out, path) -> bool:
    groups = [g for g in ("coat_rotation", "base_rotation")
              if len([r for r in out["cases"] if r["group"] == g]) > 1]
    if not groups:
        return False
    key = out["choice"]["overall"]["set"]
    model = key.rsplit("/", 1)[0]
    fig = _figure(6 * len(groups), 8)
    axes = np.atleast_2d(fig.subplots(3, len(groups), squeeze=False))
    for col, g in enumerate(groups):
        res = [r for r in out["cases"] if r["group"] == g]
        angles = sorted({r["theta_deg"] for r in res})
        for a in angles:
            sel = sorted([r for r in res if r["theta_deg"] == a],
                         key=lambda r: r["params"]["rotation_deg"])
            rot = [r["params"]["rotation_deg"] for r in sel]
            axes[0, col].plot(rot, [r["sets"][key]["corrected"] * 100 for r in sel], "o-",
                              label=f"θ = {a:g}°")
            axes[1, col].plot(rot, [r["models"][model]["width_err"] * 100 for r in sel], "o-")
            axes[2, col].plot(rot, [r["models"][model]["orientation_err"] for r in sel], "o-")
        what = "coat" if g == "coat_rotation" else "base"
        axes[0, col].set_title(f"{what} frame rotated (the other fixed at 0°), set {key}",
                               fontsize=9)
        axes[0, col].set_ylabel("lobe rRMSE [%]")
        axes[1, col].set_ylabel("base lobe α err [%]")
        axes[2, col].set_ylabel("base lobe orientation err [deg]")
        axes[2, col].set_xlabel(f"{what} rotation [deg]")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
            ax.set_xticks(sorted({r["params"]["rotation_deg"] for r in res}))
        axes[0, col].legend(fontsize=7)
    _save(fig, path)
    return True


def plot_roughness(out, path):
    key = out["choice"]["overall"]["set"]
    model = key.rsplit("/", 1)[0]
    fig = _figure(12, 5)
    ax0, ax1 = fig.subplots(1, 2)
    for c in out["classes"]:
        xs, ys = [], []
        for r in out["cases"]:
            if r["class"] != c:
                continue
            md = r["models"][model]
            for k in range(1, len(md["alpha_u"])):
                m = r["mc"]["roughness"][k]
                if m is None or not m["in_range"]:
                    continue
                xs += [m["alpha_u"], m["alpha_v"]]
                ys += [md["alpha_u"][k], md["alpha_v"][k]]
        ax0.scatter(xs, ys, s=10, label=c)
    xs, ys = [], []
    for r in out["cases"]:
        m = r["mc"]["roughness"][0]
        if m is not None and m["in_range"] and r["lobe0_is_top"]:
            xs += [m["alpha_u"], m["alpha_v"]]
            ys += sorted(r["top_alpha"], reverse=True)
    ax1.scatter(ys, xs, s=10, color="k")
    for ax in (ax0, ax1):
        ax.set_xscale("log")
        ax.set_yscale("log")
        lims = [3e-3, 1.2]
        ax.plot(lims, lims, "k:", lw=1)
        ax.set_xlim(lims)
        ax.set_ylim(lims)
        ax.grid(alpha=0.3, which="both")
    ax0.set_xlabel("α of the MC lobe (disc covariance inverted)")
    ax0.set_ylabel(f"α of the model lobe ({model})")
    ax0.set_title("deeper lobes (k ≥ 1): α_u and α_v")
    ax0.legend(fontsize=7)
    ax1.set_xlabel("top interface (α_x, α_y) as given")
    ax1.set_ylabel("α of MC lobe 0, inverted")
    ax1.set_title("inversion check: the top lobe is the top interface")
    _save(fig, path)


def plot_tables(out, path) -> bool:
    if not out["tables"]:
        return False
    fig = _figure(7, 5)
    ax = fig.subplots()
    key = out["choice"]["overall"]["set"]
    direct = aggregate(out["rows"], [key], ("case",))[key]
    for i, c in enumerate(out["classes"]):
        rows = [t for t in out["tables"] if t["class"] == c and t.get("set", key) == key]
        if not rows:
            continue
        line, = ax.plot([t["cells"] for t in rows], [t["corrected"] * 100 for t in rows], "o-",
                        label=f"{c} ({rows[0]['case']})")
        d = direct.get((rows[0]["case"],), {}).get("corrected", np.nan) * 100
        ax.axhline(d, color=line.get_color(), ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("table cells")
    ax.set_ylabel("lobe rRMSE against MC [%]")
    ax.set_title(f"baked table vs direct evaluation (dotted), set {key}", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    _save(fig, path)
    return True


def plot_luts(out, path) -> bool:
    if not out["luts"]:
        return False
    sets = sorted({t["set"] for t in out["luts"]})
    levels = list(dict.fromkeys(t["level"] for t in out["luts"]))
    fig = _figure(6 * len(sets), 4.5)
    axes = np.atleast_1d(fig.subplots(1, len(sets)))
    for ax, s in zip(axes, sets):
        for metric, style in (("corrected", "o-"), ("albedo_err", "s--"),
                              ("lobe_energy_err", "^:")):
            y = [np.mean([t[metric] for t in out["luts"] if t["set"] == s and t["level"] == lv])
                 * 100 for lv in levels]
            ax.plot(range(len(levels)), y, style, label=METRIC_LABELS[metric])
        shapes = {lv: next(t for t in out["luts"] if t["level"] == lv) for lv in levels}
        ax.set_xticks(range(len(levels)),
                      [f"{lv}\nFGD {'×'.join(map(str, shapes[lv]['fgd_shape']))}\nTIR "
                       f"{'×'.join(map(str, shapes[lv]['tir_shape']))}" for lv in levels],
                      fontsize=7)
        ax.set_ylabel("error [%] (mean over the class materials)")
        ax.set_title(f"LUT resolution, set {s}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _save(fig, path)
    return True


# -- Markdown ---------------------------------------------------------------------------
def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _table(header, rows) -> list:
    return [_row(header), _row(["---"] * len(header))] + [_row(r) for r in rows]


def headline_rows(out):
    """Rows of the headline table: per class and overall, the chosen set, its errors, its
    time per evaluation and the reference's for the same pairs."""
    keys = [s["key"] for s in out["option_sets"]]
    per_class = aggregate(out["rows"], keys, ("class",))
    overall = aggregate(out["rows"], keys, ())
    rows = []
    for c in out["classes"] + ["overall"]:
        ch = out["choice"].get(c)
        if ch is None:
            continue
        k = ch["set"]
        m = overall[k][()] if c == "overall" else per_class[k][(c,)]
        err = ch["error"]
        if c == "overall":
            ref = np.mean([out["reference"][x]["seconds_per_pair"] for x in out["classes"]])
            noise = np.median([out["reference"][x]["median_relative_se"]
                               for x in out["classes"]])
            n = len({r["case"] for r in out["rows"]})
        else:
            ref = out["reference"][c]["seconds_per_pair"]
            noise = out["reference"][c]["median_relative_se"]
            n = len({r["case"] for r in out["rows"] if r["class"] == c})
        spp = out["config"]["reference_samples"]
        rows.append([c, n, f"`{k}`", _pct(err), _pct(m["floor"]), _pct(m["albedo_err"]),
                     _pct(m["lobe_energy_err"]), _pct(m["width_err"]),
                     _us(ch["seconds_per_eval"]),
                     f"{_us(ref)} ({spp} spp, ±{_pct(noise, 0)})",
                     f"{ref / ch['seconds_per_eval']:.0f}×"])
    return rows


HEADLINE_HEADER = ["material class", "materials", "best option set", "lobe rRMSE",
                   "MC noise floor", "albedo err", "lobe-energy err", "α err",
                   "analytic time / eval",
                   "MC reference time / eval", "speed-up"]


RANK_METRICS = ("corrected", "albedo_err", "lobe_energy_err", "width_err")
#: The option axes of an option-set key ("energy/s_mode/cosine/top/precision"; the third
#: is "refr" / "refr-notrap" for the refracted lobes, see .optionsets).
OPTION_AXES = ("energy", "s_mode", "cosine or lobes", "exact_top", "precision")


def option_effect_rows(out):
    """Per option axis and value: the mean over all option sets with that value (the
    other axes averaged out) of the class-mean lobe rRMSE and of the case-mean albedo,
    lobe-energy and α errors, and of the time per evaluation."""
    keys = [s["key"] for s in out["option_sets"]]
    ch = out["choice"]["overall"]
    overall = aggregate(out["rows"], keys, ())
    rows = []
    for axis, name in enumerate(OPTION_AXES):
        values = list(dict.fromkeys(k.split("/")[axis] for k in keys))
        if len(values) < 2:
            continue
        for v in values:
            sel = [k for k in keys if k.split("/")[axis] == v]
            rows.append([name, v, _pct(np.mean([ch["errors"][k] for k in sel])),
                         _pct(np.mean([overall[k][()]["albedo_err"] for k in sel])),
                         _pct(np.mean([overall[k][()]["lobe_energy_err"] for k in sel])),
                         _pct(np.mean([overall[k][()]["width_err"] for k in sel])),
                         _us(np.mean([ch["times"][k] for k in sel]))])
    return rows


def best_by_metric_rows(out, per_class, keys):
    """Per class: the option set with the smallest mean of each metric (model options
    only -- precision never changes an error beyond 1e-4)."""
    rows = []
    for c in out["classes"]:
        row = [c]
        for m in RANK_METRICS:
            v = np.array([per_class[k].get((c,), {}).get(m, np.nan) for k in keys])
            if not np.any(np.isfinite(v)):
                row.append("n/a")
                continue
            i = int(np.nanargmin(v))
            row.append(f"`{keys[i].rsplit('/', 1)[0]}` {_pct(v[i])}")
        rows.append(row)
    return rows


def _conditions(out, key):
    """(label, predicate) pairs of the conditions the weak-spot table splits by."""
    def coat(r):
        a = r["params"].get("coat_alpha")
        return max(a) if a else None
    return [
        ("all cases", lambda r: True),
        ("θ ≤ 50°", lambda r: r["theta_deg"] <= 50),
        ("θ = 65°", lambda r: r["theta_deg"] == 65),
        ("θ ≥ 75° (grazing)", lambda r: r["theta_deg"] >= 75),
        ("coat αx ≤ 0.05", lambda r: coat(r) is not None and coat(r) <= 0.05),
        ("coat αx = 0.1–0.2", lambda r: coat(r) is not None and 0.1 <= coat(r) <= 0.2),
        ("coat αx = 0.5", lambda r: coat(r) is not None and coat(r) >= 0.5),
        ("base α ≥ 0.3", lambda r: r["params"].get("base_alpha", 0) >= 0.3),
        ("base α ≤ 0.05", lambda r: r["params"].get("base_alpha", 1) <= 0.05),
    ]


def weak_spot_rows(out, key):
    rows = [r for r in out["rows"] if r["set"] == key]
    by_case = {(r["case"], r["theta_deg"]): r for r in rows}
    cases = {(c["case"], c["theta_deg"]): c for c in out["cases"]}
    table = []
    for label, pred in _conditions(out, key):
        sel = [by_case[k] for k, c in cases.items() if k in by_case and pred(c)]
        if not sel:
            continue
        def mean(m):
            v = np.array([s[m] for s in sel], np.float64)
            v = v[np.isfinite(v)]
            return float(np.mean(v)) if v.size else float("nan")
        def worst(m):
            v = np.array([s[m] for s in sel], np.float64)
            v = v[np.isfinite(v)]
            return float(np.max(v)) if v.size else float("nan")
        table.append([label, len(sel), _pct(mean("corrected")), _pct(worst("corrected")),
                      _pct(mean("albedo_err")), _pct(mean("lobe_energy_err")),
                      _pct(mean("width_err")), _deg(mean("orientation_err"))])
    return table


def _inversion_check(out):
    """Relative errors (n,) of the MC-inverted top lobe against the top interface's α,
    and the axes as (error, case, θ, α given, α inverted, lobe-0 albedo -- about the
    share of the walks behind the estimate)."""
    errs, axes = [], []
    for r in out["cases"]:
        m = r["mc"]["roughness"][0]
        if m is None or not m["in_range"] or not r["lobe0_is_top"]:
            continue
        a = sorted(r["top_alpha"], reverse=True)
        share = float(np.mean(r["mc"]["energy"][0]))
        for given, got in ((a[0], m["alpha_u"]), (a[1], m["alpha_v"])):
            e = abs(got - given) / given
            errs.append(e)
            axes.append((e, r["case"], r["theta_deg"], given, got, share))
    return np.array(errs), sorted(axes, reverse=True)


def write_report(out, folder) -> list:
    """Write report.md and the plots into ``folder``; returns the files written."""
    folder = Path(folder)
    written = []
    plots = [("error_vs_time.png", plot_error_vs_time),
             ("error_vs_angle.png", plot_error_vs_angle),
             ("error_map_coat_base.png", plot_coat_base_map),
             ("error_rotation.png", plot_rotation), ("roughness.png", plot_roughness),
             ("table_resolution.png", plot_tables), ("lut_resolution.png", plot_luts)]
    for name, fn in plots:
        if fn(out, folder / name) is not False:
            written.append(name)
    keys = [s["key"] for s in out["option_sets"]]
    ch = out["choice"]["overall"]
    best = ch["set"]
    current = _current_default_key(out)
    overall = aggregate(out["rows"], keys, ())
    per_class = aggregate(out["rows"], keys, ("class",))
    by_angle = aggregate(out["rows"], [best] + ([current] if current else []), ("theta_deg",))
    cfg = out["config"]
    L = ["# Accuracy of the analytic layered model against the Monte Carlo reference", ""]
    n_materials = len({r["case"] for r in out["rows"]})
    L += [f"Device: {out['device']}. Size `{cfg['size']}`: {n_materials} "
          f"materials × {len(cfg['angles_deg'])} incident angles "
          f"({', '.join(f'{a:g}°' for a in cfg['angles_deg'])}), {len(keys)} option sets, "
          f"{cfg['samples']} MC walks per case, lobes on {cfg['n_theta']}×{cfg['n_phi']} "
          f"(θ, φ) bins. Wall time {out['wall_seconds']:.0f} s.", ""]
    L += ["## Headline: best measured trade-off per material class", "",
          "Best = among the option sets whose mean lobe rRMSE (reference noise removed) is "
          "within 5 % (relative) of the smallest in the class, and whose time is within 15 % "
          "of the fastest of those, the most accurate, float32 preferred over float64 (their "
          "errors agree to 1e-4); it is on the class's Pareto front up to those margins. "
          "Errors are means over the class's materials and incident angles; the MC noise "
          "floor is the rRMSE the reference's own noise would give (removed from the lobe "
          "rRMSE in quadrature). "
          "Times: the model's OpenCL kernel (the one `brdfgen.evaluate` runs) per direction "
          "pair on one material of the class, best of the repeats, transfers included; the "
          "reference: `mc_evaluate` on the same kind of pairs at the stated samples per pair "
          "(median relative standard error in brackets).", ""]
    L += _table(HEADLINE_HEADER, headline_rows(out)) + [""]
    L += ["## Recommended defaults", ""]
    o = next(x for x in out["option_sets"] if x["key"] == best)
    L += [f"Overall best trade-off: **`{best}`** — "
          f"mean lobe rRMSE {_pct(ch['error'])} over the classes at "
          f"{_us(ch['seconds_per_eval'])} per evaluation, i.e. "
          f"`{_options_call(o)}` with precision=\"{o['precision']}\".", ""]
    if current:
        L += [f"Today's defaults (`ModelOptions()`, evaluate's float64): `{current}` — lobe "
              f"rRMSE {_pct(ch['errors'][current])}, {_us(ch['times'][current])} per "
              "evaluation.", ""]
    anchor = _paper_defaults_key(out)
    if anchor:
        L += [f"The paper's model as the previous defaults (`PAPER_DEFAULTS`, float64): "
              f"`{anchor}` — lobe rRMSE {_pct(ch['errors'][anchor])}, "
              f"{_us(ch['times'][anchor])} per evaluation.", ""]
    L += ["Pareto front (overall): " + ", ".join(f"`{k}`" for k in ch["front"]), ""]
    L += ["Equally good within the margins (5 % error, 15 % time) overall: "
          + ", ".join(f"`{k}`" for k in ch["candidates"]), ""]
    L += ["Per-class picks, their equals within the margins, and fronts:", ""]
    for c in out["classes"]:
        if c in out["choice"]:
            L += [f"- {c}: `{out['choice'][c]['set']}`; equals: "
                  + ", ".join(f"`{k}`" for k in out["choice"][c]["candidates"]) + "; front: "
                  + ", ".join(f"`{k}`" for k in out["choice"][c]["front"])]
    L += [""]
    L += ["Most accurate model options by each metric alone (smallest class mean, no time "
          "trade-off):", ""]
    L += _table(["material class"] + [METRIC_LABELS[m] for m in RANK_METRICS],
                best_by_metric_rows(out, per_class, keys)) + [""]
    L += ["Effect of each option, averaged over all choices of the others:", ""]
    L += _table(["option", "value", "lobe rRMSE", "albedo err", "lobe-energy err", "α err",
                 "time / eval"], option_effect_rows(out)) + [""]
    L += ["## Every option set (means over all cases; rRMSE column: mean over classes)", ""]
    order = sorted(keys, key=lambda k: ch["errors"][k])
    front = set(ch["front"])
    L += _table(["option set", "lobe rRMSE", "albedo err", "lobe-energy err", "α err",
                 "orient. err", "time / eval", "Pareto"],
                [[f"`{k}`", _pct(ch["errors"][k]), _pct(overall[k][()]["albedo_err"]),
                  _pct(overall[k][()]["lobe_energy_err"]), _pct(overall[k][()]["width_err"]),
                  _deg(overall[k][()]["orientation_err"]), _us(ch["times"][k]),
                  "yes" if k in front else ""] for k in order]) + [""]
    L += ["## Lobe rRMSE per class and option set", ""]
    L += _table(["option set"] + out["classes"],
                [[f"`{k}`"] + [_pct(per_class[k].get((c,), {}).get("corrected"))
                               for c in out["classes"]] for k in order]) + [""]
    L += ["## Error against incident angle", ""]
    angles = sorted({r["theta_deg"] for r in out["rows"]})
    for k in [best] + ([current] if current and current != best else []):
        L += [f"Set `{k}`:", ""]
        L += _table(["θ", "lobe rRMSE", "albedo err", "lobe-energy err", "α err", "orient. err",
                     "MC noise floor"],
                    [[f"{a:g}°", _pct(by_angle[k][(a,)]["corrected"]),
                      _pct(by_angle[k][(a,)]["albedo_err"]),
                      _pct(by_angle[k][(a,)]["lobe_energy_err"]),
                      _pct(by_angle[k][(a,)]["width_err"]),
                      _deg(by_angle[k][(a,)]["orientation_err"]),
                      _pct(by_angle[k][(a,)]["floor"])] for a in angles]) + [""]
    L += ["## Where the model is weak (chosen set)", ""]
    L += _table(["condition", "cases", "lobe rRMSE (mean)", "lobe rRMSE (worst)", "albedo err",
                 "lobe-energy err", "α err", "orient. err"], weak_spot_rows(out, best)) + [""]
    worst = sorted([r for r in out["rows"] if r["set"] == best],
                   key=lambda r: -np.nan_to_num(r["corrected"]))[:12]
    L += ["Worst cases:", ""]
    L += _table(["case", "class", "θ", "lobe rRMSE", "albedo err", "lobe-energy err", "α err"],
                [[r["case"], r["class"], f"{r['theta_deg']:g}°", _pct(r["corrected"]),
                  _pct(r["albedo_err"]), _pct(r["lobe_energy_err"]), _pct(r["width_err"])]
                 for r in worst]) + [""]
    inv, inv_axes = _inversion_check(out)
    q = (lambda p: _pct(float(np.percentile(inv, p)))) if inv.size else (lambda p: "n/a")
    unresolved = [(r["case"], r["theta_deg"], k) for r in out["cases"]
                  for k, m in enumerate(r["mc"]["roughness"])
                  if m is not None and not m["in_range"]]
    n_lobes = sum(m is not None for r in out["cases"] for m in r["mc"]["roughness"])
    L += ["## Lobe widths", "",
          "Widths are compared as roughness (docs/accuracy.md, What is compared): each MC lobe's disc covariance "
          "is inverted into the (α_u, α_v, ψ) of the single GGX lobe with the same covariance "
          "(same estimator as the walk on one interface; `brdfgen/accuracy/roughness.py`). "
          "Check of the inversion on lobe 0, which is the top interface itself (inverted with "
          "its Fresnel weight; stacks with a scattering medium under the top are left out: "
          "their class 0 also holds the light the medium turns back): relative α error "
          f"median {q(50)}, 90th percentile {q(90)}, "
          f"max {q(100)} over {inv.size} axes; the worst: "
          + "; ".join(f"{c} θ={t:g}°: α {g:g} → {v:.4f} (lobe-0 albedo {sh:.3f}, about "
                      "that share of the walks)" for _, c, t, g, v, sh in inv_axes[:3]) + ".",
          f"{len(unresolved)} of {n_lobes} MC lobes had no single-GGX match within 0.2 % (left "
          "out of the α errors): "
          + (", ".join(f"{c} θ={t:g}° lobe {k}" for c, t, k in unresolved) or "none") + ".",
          ""]
    L += ["## Table resolution", ""]
    if out["tables"]:
        sets = list(dict.fromkeys(t.get("set", best) for t in out["tables"]))
        direct = aggregate(out["rows"], sets, ("case",))
        L += ["Dense Rusinkiewicz tables baked with " + " and ".join(f"`{k}`" for k in sets)
              + " (`brdfgen.tables.bake_table`, npy) and looked up with `sample_table` at the "
              "same quadrature points:", ""]
        L += _table(["set", "class", "material", "table", "cells", "bake time",
                     "lobe rRMSE (table)", "lobe rRMSE (direct)", "albedo err (table)"],
                    [[f"`{t.get('set', best)}`", t["class"], t["case"],
                      "×".join(map(str, t["shape"])), t["cells"],
                      f"{t['bake_seconds']:.1f} s", _pct(t["corrected"]),
                      _pct(direct[t.get("set", best)].get((t["case"],), {}).get("corrected")),
                      _pct(t["albedo_err"])] for t in out["tables"]]) + [""]
    else:
        L += ["Not run (no table resolutions configured).", ""]
    L += ["## LUT resolution", ""]
    if out["luts"]:
        L += ["The FGD energy modes with their LUTs re-baked at other resolutions "
              "(`brdfgen.lut.model_lut(name, resolution)`), the best option set of each mode, "
              "one material per class, all angles:", ""]
        L += _table(["LUTs (FGD μ×α×η×κ, TIR μ×α×η)", "option set", "class", "lobe rRMSE",
                     "albedo err", "lobe-energy err"],
                    [[f"{t['level']}: {'×'.join(map(str, t['fgd_shape']))}, "
                      f"{'×'.join(map(str, t['tir_shape']))}", f"`{t['set']}`", t["class"],
                      _pct(t["corrected"]), _pct(t["albedo_err"]), _pct(t["lobe_energy_err"])]
                     for t in out["luts"]]) + [""]
    else:
        L += ["Not run (no FGD energy mode available, or no LUT levels configured).", ""]
    L += ["## Availability", ""]
    for e, why in out["availability"].items():
        L += [f"- energy={e}: " + ("benchmarked" if why is None else f"not available ({why})")]
    L += [""]
    L += ["## Method", "",
          "- lobe rRMSE: relative RMSE over the hemisphere of the cosine-weighted lobe "
          "f(x, w) cos θx with the viewer w fixed, averaged over mc_lobe's bins "
          "(adaptive midpoint quadrature, `quadrature.py`), against mc_lobe's binned walk "
          "from w (reciprocity); solid-angle weighted, RGB; the reference noise is removed "
          "in quadrature (`corrected`), the noise floor is listed per angle;",
          "- albedo err: Σ_c|Δ|/Σ_c over RGB of the directional albedo ∫ f cos (model, by the "
          "same quadrature) against the MC albedo;",
          "- lobe-energy err: Σ_k Σ_c |e_k − m_k| / Σ m over lobes, e_k the model's lobe "
          "energy (`brdfgen.lobes`; with exact_top the top lobe's exact albedo), m_k the MC "
          "albedo of the paths whose deepest interface is k;",
          "- α err: mean of |Δα_u|/α_u and |Δα_v|/α_v of the deeper lobes (k ≥ 1), weighted by "
          "MC lobe energy; orient. err: angle between the principal axes where the MC lobe is "
          "resolvably anisotropic;",
          f"- config: {cfg}.", ""]
    atomic_write_bytes(folder / "report.md", "\n".join(L).encode())
    written.append("report.md")
    return written
