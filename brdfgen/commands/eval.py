"""``brdfgen eval``: evaluate a material of a scene file at a grid of angles."""

from __future__ import annotations


def run(args) -> int:
    from ..material import Material
    from ..options import ModelOptions
    from ..sweep import evaluate_sweep
    from .plot import parse_options
    options = ModelOptions.from_dict(parse_options(args.option))   # validated before work
    material = Material.from_toml(args.scene, args.material)
    from .plot import parse_calibration
    rows = evaluate_sweep(material, args.theta_i, args.phi_i, args.theta_o, args.phi_o,
                          backend=args.backend, precision=args.precision, device=args.device,
                          options=options, model=args.model,
                          calibration=parse_calibration(args.calibration))
    head = f"# {material.name}"
    print(f"{head}: {material.description}" if material.description else head)
    if args.option:
        print("# options: " + ", ".join(f"{k}={v}" for k, v in options.to_dict().items()))
    print("# theta_i  phi_i  theta_o  phi_o   f_R [1/sr]     f_G [1/sr]     f_B [1/sr]")
    for r in rows:
        print(f"{r[0]:8.2f} {r[1]:6.1f} {r[2]:8.2f} {r[3]:6.1f}  "
              f"{r[4]:13.6e}  {r[5]:13.6e}  {r[6]:13.6e}")
    return 0


def register(sub):
    p = sub.add_parser("eval", help="evaluate a material of a scene file at angles")
    p.add_argument("scene", help="scene TOML file with [materials.NAME] tables")
    p.add_argument("--material", required=True, help="material name in the scene file")
    p.add_argument("--theta-i", type=float, nargs="+", default=[30.0], help="degrees")
    p.add_argument("--phi-i", type=float, nargs="+", default=[0.0], help="degrees")
    p.add_argument("--theta-o", type=float, nargs="+", default=[0, 15, 30, 45, 60, 75, 89],
                   help="degrees")
    p.add_argument("--phi-o", type=float, nargs="+", default=[180.0], help="degrees")
    p.add_argument("--backend", choices=("opencl", "numpy"), default="opencl")
    p.add_argument("--precision", choices=("float32", "float64"), default="float64")
    p.add_argument("--option", action="append", default=None, metavar="KEY=VALUE",
                   help="analytic model option, repeatable: energy, s_mode, cosine, exact_top "
                        "(e.g. --option energy=fgd; docs/design.md §2)")
    from .plot import add_model_arguments
    add_model_arguments(p)
    p.set_defaults(func=run)
