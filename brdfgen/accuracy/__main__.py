"""``python -m brdfgen.accuracy -o DIR [--quick]``: the accuracy benchmark with every size
as an option (``brdfgen bench accuracy`` runs the same with the bench command's -n,
--repeat and -o)."""

from __future__ import annotations

import argparse
import sys

from .benchmark import PRESETS, AccuracyConfig, run_accuracy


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
    return ap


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
    run_accuracy(cfg, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
