"""``brdfgen preview``: a lit sphere (and a tilted plane) shaded with a material or a
table (docs/plots.md).  Argument handling only; the work is in :mod:`brdfgen.plot`."""

from __future__ import annotations

from ..errors import InputError
from .plot import add_model_arguments, sources_from_args


def environment_arg(text):
    """--environment: a number or R,G,B (constant radiance), or a path."""
    if text is None:
        return None
    parts = text.split(",")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        return text
    if len(vals) == 1:
        return vals[0]
    if len(vals) == 3:
        return tuple(vals)
    raise InputError("environment", f"{text!r}: give one radiance, R,G,B, or an .exr path")


def run(args) -> int:
    from ..plot import preview
    from ..plot.preview import clipped_fraction
    args.material = [args.material] if args.material else None
    args.source = [args.source]
    sources = sources_from_args(args, False)
    res = preview(sources[0], args.output, exr_path=args.exr, size=args.size,
                  light=None if args.no_light else args.light, intensity=args.intensity,
                  environment=environment_arg(args.environment), env_samples=args.env_samples,
                  plane=args.plane, tilt=args.tilt, tangent=args.tangent,
                  exposure=args.exposure, tonemap_curve=args.tonemap, seed=args.seed,
                  progress=not args.no_progress)
    inside = res.alpha > 0
    mean = res.radiance[inside].mean(axis=0) if inside.any() else [0.0, 0.0, 0.0]
    print(f"{res.settings['source']}: mean radiance on the object "
          f"({mean[0]:.4g}, {mean[1]:.4g}, {mean[2]:.4g})")
    share, suggest = clipped_fraction(res)
    if share > 0.01 and args.tonemap == "clip" and res.path and res.path.endswith(".png"):
        print(f"{100 * share:.0f}% of the object's pixels clip at exposure {args.exposure:g}; "
              f"--exposure {suggest:.1f} or --tonemap reinhard shows the highlights")
    for p in (res.path, res.exr_path):
        if p:
            print(f"wrote {p}")
    return 0


def register(sub):
    p = sub.add_parser("preview", help="render a lit sphere with a material or a table")
    p.add_argument("source", help="scene file (.toml) or table file")
    p.add_argument("--material", default=None, help="material name in a scene file")
    p.add_argument("--reference", dest="reference_only", action="store_true",
                   help="shade with the Monte Carlo reference (slow)")
    p.add_argument("--samples", type=int, default=64, help="Monte Carlo walks per pair")
    p.add_argument("--seed", type=int, default=0, help="sample-set rotation / Monte Carlo key")
    p.add_argument("--option", action="append", default=None, metavar="KEY=VALUE",
                   help="analytic model option (energy, s_mode, cosine, exact_top)")
    add_model_arguments(p)
    p.add_argument("--method", choices=("linear", "nearest"), default="linear",
                   help="table interpolation")
    p.add_argument("--light", type=float, nargs=3, default=(-1.0, 1.0, 2.0),
                   metavar=("X", "Y", "Z"), help="toward the light; camera frame (x right, "
                   "y up, z toward the viewer)")
    p.add_argument("--no-light", action="store_true", help="environment only")
    p.add_argument("--intensity", type=float, default=3.141592653589793,
                   help="irradiance E of the light (default pi: white Lambertian facing it = 1)")
    p.add_argument("--environment", default=None,
                   help="equirectangular .exr, or a constant radiance (number or R,G,B)")
    p.add_argument("--env-samples", type=int, default=64, help="environment directions/pixel")
    p.add_argument("--plane", action="store_true", help="add a tilted plane panel")
    p.add_argument("--tilt", type=float, default=60.0, help="plane tilt, degrees")
    p.add_argument("--tangent", choices=("longitude", "latitude"), default="longitude")
    p.add_argument("--size", type=int, default=256, help="pixels per panel side")
    p.add_argument("--exposure", type=float, default=0.0, help="stops (PNG)")
    p.add_argument("--tonemap", choices=("clip", "reinhard"), default="clip",
                   help="PNG tone curve: clip at 1, or compress highlights (Reinhard)")
    p.add_argument("--exr", default=None, help="also write the linear radiance here (.exr)")
    p.add_argument("-o", "--output", required=True, help="output .png or .exr (linear)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run, reference=False)
