"""``python -m brdfgen.accuracy -o DIR [--quick]``: the accuracy benchmark with every size
as an option (``brdfgen bench accuracy`` runs the same with the bench command's -n,
--repeat and -o)."""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from .benchmark import PRESETS, AccuracyConfig, run_accuracy
from .models import MODELS_PRESETS


def _resolutions(text: str) -> tuple:
    """'16x32x16x32,32x64x32x64' -> ((16, 32, 16, 32), (32, 64, 32, 64)); '' -> ()."""
    return tuple(tuple(int(n) for n in r.split("x")) for r in text.split(",") if r)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m brdfgen.accuracy",
                                 description="Analytic layered model vs Monte Carlo: error "
                                             "and run time of every option set.")
    ap.add_argument("-o", "--output", required=True, help="report folder")
    size = ap.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_const", const="quick", dest="size",
                      help="smaller matrix, 3 angles, 2^17 walks (a few minutes)")
    size.add_argument("--size", choices=sorted(PRESETS), default="full")
    ap.add_argument("--samples", type=int, help="MC walks per material and angle")
    ap.add_argument("--angles", type=lambda s: tuple(float(a) for a in s.split(",")),
                    dest="angles_deg", help="incident angles in degrees, e.g. 0,30,60")
    ap.add_argument("--bins", type=lambda s: tuple(int(a) for a in s.split("x")),
                    help="lobe bins THETAxPHI, e.g. 32x64")
    ap.add_argument("--refine", type=float, help="quadrature density factor (1 = default)")
    ap.add_argument("--timing-pairs", type=int, help="direction pairs per timed evaluation")
    ap.add_argument("--repeat", type=int, help="timing repetitions (best is kept)")
    ap.add_argument("--reference-samples", type=int,
                    help="MC samples per pair of the timed reference evaluation")
    ap.add_argument("--tables", type=_resolutions, dest="table_resolutions",
                    help="table resolutions, e.g. 16x32x16x32,32x64x32x64 ('' to skip)")
    ap.add_argument("--luts", type=lambda s: tuple(x for x in s.split(",") if x),
                    dest="lut_levels",
                    help="LUT levels of the LUT-resolution axis, e.g. 8,16,default ('' to skip)")
    ap.add_argument("--precisions", type=lambda s: tuple(s.split(",")),
                    help="float32,float64 (default both)")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--device", help="OpenCL device spec")
    ap.add_argument("--cases", type=lambda s: tuple(x for x in s.split(",") if x),
                    help="only these stacks of the size's matrix (names, comma-separated)")
    ap.add_argument("--models", choices=sorted(MODELS_PRESETS) + ["none"],
                    help="the calibrated model and the pointwise Monte Carlo on the "
                         "error-against-time picture at this size (default: the size's)")
    ap.add_argument("--models-budgets", type=_ints,
                    help="calibration walks per node, e.g. 262144,1048576")
    ap.add_argument("--models-all-budgets", type=_ints,
                    help="the budgets calibrated for every stack (the others for one "
                         "stack per class)")
    ap.add_argument("--models-bins", type=lambda s: tuple(int(a) for a in s.split("x")),
                    help="calibration half-vector bins THETAxPHI (default: the "
                         "calibration's)")
    ap.add_argument("--models-nodes", type=lambda s: tuple(int(a) for a in s.split("x")),
                    help="calibration nodes THETAxPHI (default: the calibration's)")
    return ap


def _ints(text: str) -> tuple:
    """'262144,1048576' -> (262144, 1048576)."""
    return tuple(int(n) for n in text.split(",") if n)


def _select_cases(size: str, names):
    """The cases of the size's matrix named in ``names`` (None: all of them)."""
    if names is None:
        return None
    from .materials import material_matrix
    cases = {c.name: c for c in material_matrix(size)}
    unknown = [n for n in names if n not in cases]
    if unknown:
        raise InputError("--cases", f"{', '.join(unknown)} not in the {size} matrix; "
                         f"valid: {', '.join(cases)}")
    return [cases[n] for n in names]


def _models(size: str, args):
    """The models part's setting: a preset name, a dict with the command line's overrides,
    or None (--models none)."""
    name = args.models or PRESETS[size].get("models")
    if name is None or name == "none":
        return None
    over = {k: v for k, v in (("budgets", args.models_budgets),
                              ("all_budgets", args.models_all_budgets),
                              ("bins", args.models_bins), ("nodes", args.models_nodes))
            if v is not None}
    return {**MODELS_PRESETS[name], **over} if over else name


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    n_theta, n_phi = args.bins if args.bins else (None, None)
    cfg = AccuracyConfig.preset(
        args.size or "full", samples=args.samples, angles_deg=args.angles_deg,
        n_theta=n_theta, n_phi=n_phi, refine=args.refine, timing_pairs=args.timing_pairs,
        repeat=args.repeat, reference_samples=args.reference_samples,
        table_resolutions=args.table_resolutions, lut_levels=args.lut_levels,
        precisions=args.precisions, seed=args.seed,
        device=args.device)
    try:
        cfg.cases = _select_cases(cfg.size, args.cases)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    cfg.models = _models(cfg.size, args)
    run_accuracy(cfg, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
