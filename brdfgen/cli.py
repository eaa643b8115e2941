"""The ``brdfgen`` command line.  Parses arguments and prints; no physics lives here.

Errors raised as :class:`brdfgen.errors.BrdfgenError` are printed on stderr and exit with
status 2 (argparse's own usage errors exit 2 too).
"""

from __future__ import annotations

import argparse
import sys

from ._version import __version__
from .errors import BrdfgenError

__all__ = ["main"]


def _cmd_devices(args) -> int:
    from .cl.runtime import available_devices, get_runtime
    devices = available_devices()
    if not devices:
        print("no OpenCL devices found", file=sys.stderr)
        return 1
    chosen = get_runtime(args.device).device
    for pi, di, p, d in devices:
        mark = "*" if d.int_ptr == chosen.int_ptr else " "
        fp64 = "fp64" if "cl_khr_fp64" in d.extensions.split() else "no-fp64"
        print(f"{mark} {pi}:{di}  {p.name.strip()} / {d.name.strip()}  "
              f"[{d.version.strip()}; {d.max_compute_units} CU; {fp64}; "
              f"{d.global_mem_size // 2**20} MiB]")
    print("(* = default; choose with --device P:D or BRDFGEN_DEVICE; PYOPENCL_CTX is honoured)")
    return 0


def _cmd_eval(args) -> int:
    from .sweep import evaluate_sweep
    from .material import Material
    material = Material.from_toml(args.scene, args.material)
    rows = evaluate_sweep(material, args.theta_i, args.phi_i, args.theta_o, args.phi_o,
                          backend=args.backend, precision=args.precision, device=args.device)
    print(f"# {material.name}: {material.description}".rstrip(": "))
    print("# theta_i  phi_i  theta_o  phi_o   f_R [1/sr]     f_G [1/sr]     f_B [1/sr]")
    for r in rows:
        print(f"{r[0]:8.2f} {r[1]:6.1f} {r[2]:8.2f} {r[3]:6.1f}  "
              f"{r[4]:13.6e}  {r[5]:13.6e}  {r[6]:13.6e}")
    return 0


def _cmd_bench(args) -> int:
    from .bench import run_benchmark
    return run_benchmark(args.workload, n=args.n, device=args.device, repeat=args.repeat)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="brdfgen", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"brdfgen {__version__}")
    ap.add_argument("--device", default=None,
                    help="OpenCL device: 'P:D' indices or a name substring (default: "
                         "BRDFGEN_DEVICE, PYOPENCL_CTX, then PoCL's CPU device)")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("devices", help="list OpenCL devices and the default choice")
    p.set_defaults(func=_cmd_devices)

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
    p.set_defaults(func=_cmd_eval)

    p = sub.add_parser("bench", help="throughput benchmarks (ratios measured side by side)")
    p.add_argument("workload", choices=("interface",), help="what to measure")
    p.add_argument("-n", type=int, default=1 << 20, help="evaluations per run")
    p.add_argument("--repeat", type=int, default=5, help="runs per variant (best is kept)")
    p.set_defaults(func=_cmd_bench)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrdfgenError as exc:
        print(f"brdfgen: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("brdfgen: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
