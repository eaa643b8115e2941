"""``brdfgen plot lobe|slice|figures``: pictures of BRDFs (docs/plots.md).

Argument handling only; the work is in :mod:`brdfgen.plot`.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError


def parse_options(pairs) -> dict | None:
    """``--option KEY=VALUE`` pairs → a ModelOptions dict (true/false → bool)."""
    if not pairs:
        return None
    out = {}
    for p in pairs:
        if "=" not in p:
            raise InputError("option", f"{p!r}: expected KEY=VALUE, e.g. energy=fgd")
        k, v = p.split("=", 1)
        out[k.strip()] = {"true": True, "false": False}.get(v.strip().lower(), v.strip())
    return out


def parse_calibration(pairs) -> dict | None:
    """``--calibration KEY=VALUE`` pairs → calibration settings (docs/calibrated.md):
    integers, or comma-separated integers for lists (nodes=10,8)."""
    if not pairs:
        return None
    out = {}
    for p in pairs:
        if "=" not in p:
            raise InputError("calibration", f"{p!r}: expected KEY=VALUE, e.g. samples=1048576")
        k, v = (x.strip() for x in p.split("=", 1))
        try:
            vals = [int(x) for x in v.split(",")]
        except ValueError:
            raise InputError(f"calibration.{k}", f"{v!r}: expected an integer or integers "
                             "separated by commas") from None
        out[k] = vals if "," in v else vals[0]
    return out


def sources_from_args(args, reference_too: bool):
    """The plot sources named by SOURCE arguments and --material names: for a scene file
    each named material (analytic, then its Monte Carlo reference when asked), for a
    table file the table."""
    from ..plot import load_source
    options = parse_options(getattr(args, "option", None))
    names = args.material or [None]
    out = []
    for s in args.source:
        if Path(s).suffix.lower() == ".toml":
            for name in names:
                common = dict(options=options, device=args.device)
                if not getattr(args, "reference_only", False):
                    out.append(load_source(s, name, model=getattr(args, "model", "analytic"),
                                           calibration=parse_calibration(
                                               getattr(args, "calibration", None)), **common))
                if reference_too or getattr(args, "reference_only", False):
                    out.append(load_source(s, name, reference=True, samples=args.samples,
                                           seed=args.seed, **common))
        else:
            if args.material and len(args.source) == 1:
                raise InputError("material", f"{Path(s).name} is a table file, not a scene; "
                                 "--material only applies to scene files (.toml)")
            out.append(load_source(s, method=getattr(args, "method", "linear")))
    return out


def run_lobe(args) -> int:
    from ..plot import plot_lobe
    sources = sources_from_args(args, args.reference)
    res = plot_lobe(sources, args.theta_i, args.phi_i, layout="overlay" if args.overlay
                    else "side", scale=args.scale, decades=args.decades, channel=args.channel,
                    resolution=args.resolution, reference_resolution=args.reference_resolution,
                    frames=args.frames, shared_scale=args.shared_scale,
                    panel_size=args.size, title=args.title, path=args.output)
    for row in res.meshes:
        for m in row:
            print(f"{m.label}: theta_i {m.theta_i:g}, phi_i {m.phi_i:g}: max "
                  f"{m.channel}*cos(theta_o) = {m.max_value:.6g} 1/sr")
    print(f"{res.scale_note}; wrote {res.path} ({res.image.shape[1]} x {res.image.shape[0]})")
    return 0


def run_slice(args) -> int:
    from ..plot import plot_slice
    sources = sources_from_args(args, False)
    if len(sources) != 1:
        raise InputError("source", f"a slice shows one source; got {len(sources)}")
    res = plot_slice(sources[0], args.kind, phi_d=args.phi_d, phi_h=args.phi_h,
                     theta_i=args.theta_i, phi_i=args.phi_i, channel=args.channel,
                     cosine=args.cosine, scale=args.scale, decades=args.decades,
                     vmin=args.vmin, vmax=args.vmax, resolution=args.resolution,
                     projection=args.projection, panel_px=args.size, title=args.title,
                     path=args.output)
    fixed = ", ".join(f"{k} {v:.4g}" for k, v in res.fixed.items())
    print(f"{res.label}: {res.kind} at {fixed}: values {res.vmin:.4g} .. {res.vmax:.4g} 1/sr "
          f"({'table cells' if res.exact_cells else 'evaluated or interpolated'})")
    print(f"wrote {res.path} ({res.image.shape[1]} x {res.image.shape[0]})")
    return 0


def run_figures(args) -> int:
    from ..plot import plot_figures
    from ..plot.figures import FIGURES, figure_materials
    from ..progress import Progress
    names = args.only or list(FIGURES)
    cells = {n: sum(len(row) for row in figure_materials(n)[0]) for n in names}
    done = {}
    with Progress(sum(cells.values()), "figure cells", unit="cells",
                  enabled=args.progress) as bar:

        def progress(name, n_done, total):
            done[name] = n_done
            bar.advance(sum(done.values()) - bar.done)

        res = plot_figures(args.output, args.only or None, size=args.size,
                           samples=args.samples, seed=args.seed, light=args.light,
                           intensity=args.intensity, exposure=args.exposure,
                           error_range=args.error_range, exr=args.exr, device=args.device,
                           options=parse_options(args.option), progress=progress)
    for name, fig in res.items():
        worst = max(c["rel_rmse"] for row in fig.stats for c in row)
        print(f"{name}: {len(fig.row_labels)} x {len(fig.col_labels)} cells, largest relative "
              f"RMS difference {100 * worst:.1f}%")
        for p in fig.paths.values():
            print(f"wrote {p}")
    return 0


def _add_source(p, what="scene file (.toml) or table file (.binary, .brdf4d, .exr, .npy)"):
    p.add_argument("source", nargs="+", help=what)
    p.add_argument("--material", nargs="+", default=None,
                   help="material name(s) in a scene file (optional if it has one)")
    p.add_argument("--option", action="append", default=None, metavar="KEY=VALUE",
                   help="analytic model option (energy, s_mode, cosine, exact_top)")
    add_model_arguments(p)
    p.add_argument("--method", choices=("linear", "nearest"), default="linear",
                   help="table interpolation")


def add_model_arguments(p) -> None:
    """--model and --calibration of the commands that evaluate a material."""
    p.add_argument("--model", choices=("analytic", "calibrated"), default="analytic",
                   help="analytic layered model, or calibrated by the Monte Carlo reference "
                   "(docs/calibrated.md; computed once per material, then cached)")
    p.add_argument("--calibration", action="append", default=None, metavar="KEY=VALUE",
                   help="calibrated model setting: samples=N, nodes=NT,NP, bins=NH,NP, seed=S")


def register(sub):
    plot = sub.add_parser("plot", help="pictures of BRDFs: lobes, slices, figure grids")
    psub = plot.add_subparsers(dest="plot_command", required=True)

    p = psub.add_parser("lobe", help="3D lobes f(wi, wo) cos(theta_o) for fixed wi")
    _add_source(p)
    p.add_argument("--theta-i", type=float, nargs="+", required=True,
                   help="incident polar angle(s), degrees in [0, 90); several: one column each")
    p.add_argument("--phi-i", type=float, nargs="+", default=[0.0],
                   help="incident azimuth(s), degrees (one, or one per --theta-i)")
    p.add_argument("--reference", action="store_true",
                   help="add each material's Monte Carlo reference")
    p.add_argument("--reference-only", action="store_true",
                   help="the Monte Carlo reference instead of the analytic model")
    p.add_argument("--samples", type=int, default=64, help="Monte Carlo walks per direction")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--overlay", action="store_true",
                   help="overlay the sources in one panel (else side by side, a row each)")
    p.add_argument("--scale", choices=("auto", "linear", "log"), default="auto",
                   help="radius scale; auto (default): log when a lobe's peak exceeds its "
                        "hemisphere mean more than 100 times, else linear")
    p.add_argument("--decades", type=float, default=3.0, help="log scale: decades shown")
    p.add_argument("--channel", choices=("Y", "R", "G", "B"), default="Y")
    p.add_argument("--frames", action="store_true", help="draw each layer's tangent frame")
    p.add_argument("--resolution", type=int, nargs=2, default=None, metavar=("NT", "NP"),
                   help="theta_o x phi_o nodes (default 91 181)")
    p.add_argument("--reference-resolution", type=int, nargs=2, default=None,
                   metavar=("NT", "NP"), help="nodes of Monte Carlo lobes (default: same)")
    p.add_argument("--shared-scale", choices=("column", "all", "panel"), default="column")
    p.add_argument("--size", type=int, nargs=2, default=(420, 420), metavar=("W", "H"),
                   help="pixels per panel")
    p.add_argument("--title", default=None)
    p.add_argument("-o", "--output", required=True, help="output .png")
    p.set_defaults(func=run_lobe)

    p = psub.add_parser("slice", help="2D slices: theta_h x theta_d, or a fixed-wi hemisphere")
    _add_source(p)
    p.add_argument("--kind", choices=("hd", "theta_h_theta_d", "hemisphere"), default="hd")
    p.add_argument("--phi-d", type=float, default=90.0, help="hd: degrees")
    p.add_argument("--phi-h", type=float, default=0.0, help="hd (anisotropic): degrees")
    p.add_argument("--theta-i", type=float, default=30.0, help="hemisphere: degrees in [0, 90)")
    p.add_argument("--phi-i", type=float, default=0.0, help="hemisphere: degrees")
    p.add_argument("--channel", choices=("Y", "R", "G", "B"), default="Y")
    p.add_argument("--cosine", action="store_true", help="plot f cos(theta_o)")
    p.add_argument("--scale", choices=("linear", "log"), default="log")
    p.add_argument("--decades", type=float, default=4.0)
    p.add_argument("--vmin", type=float, default=None, help="colour range, 1/sr")
    p.add_argument("--vmax", type=float, default=None, help="colour range, 1/sr")
    p.add_argument("--resolution", type=int, nargs="+", default=None,
                   help="hd from a material: N_TH N_TD; hemisphere: pixels across")
    p.add_argument("--projection", choices=("equidistant", "orthographic"),
                   default="equidistant")
    p.add_argument("--size", type=int, default=360, help="panel pixels")
    p.add_argument("--title", default=None)
    p.add_argument("-o", "--output", required=True, help="output .png")
    p.set_defaults(func=run_slice, reference=False, samples=256, seed=0)

    p = psub.add_parser("figures", help="the paper's figure grids: analytic vs Monte Carlo")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--only", nargs="+", choices=("coat_roughness", "rotation"), default=None)
    p.add_argument("--size", type=int, default=48, help="sphere pixels per cell")
    p.add_argument("--samples", type=int, default=256, help="Monte Carlo walks per pixel")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--light", type=float, nargs=3, default=(-1.0, 1.0, 2.0),
                   metavar=("X", "Y", "Z"), help="toward the light, camera frame")
    p.add_argument("--intensity", type=float, default=3.141592653589793,
                   help="light irradiance E (default pi)")
    p.add_argument("--exposure", type=float, default=0.0, help="stops, PNG only")
    p.add_argument("--error-range", type=float, default=0.5,
                   help="relative error at the ends of the error colour scale")
    p.add_argument("--exr", action="store_true", help="also write linear EXR mosaics")
    p.add_argument("--option", action="append", default=None, metavar="KEY=VALUE")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=run_figures)
