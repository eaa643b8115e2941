"""``brdfgen bench WORKLOAD``: benchmarks printing ratios measured side by side.

Every workload is its own subcommand with its own ``--help`` (what ``-n`` means there and
its default).  ``-o [DIR]`` writes a report folder where the workload has one; given
without a folder it goes to ``<temp dir>/brdfgen-bench/<workload>``, outside the checkout.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

#: The bench command's -n default (each workload reads it its own way, below).
DEFAULT_N = 1 << 20

#: workload -> (one-line help, what -n counts, reads --repeat, writes a report with -o)
_WORKLOAD_ARGS = {
    "accuracy": ("the analytic model's error against the Monte Carlo reference, per option "
                 "set", "Monte Carlo walks per material and incident angle; the default "
                 "means the size's own count (2^20 full, 2^18 with --quick)", True, True),
    "calibration": ("what the calibrated model costs: an isotropic and an anisotropic "
                    "calibration, a 32x64x32x64 calibrated table end to end",
                    "Monte Carlo walks per calibration node (the default means the "
                    "calibration's default, 2^20)", False, False),
    "evaluate": ("brdfgen.evaluate end to end and its kernels against Mitsuba 3 and the "
                 "sqrt/div bound; layered against the twin; NumPy memory; start-up",
                 "direction pairs per timed run (the default means 2^21)", True, True),
    "interface": ("single-interface evaluations per second, OpenCL against the NumPy twin",
                  "single-interface evaluations per timed run", True, False),
    "layered": ("3-interface stack evaluations per second, OpenCL against the NumPy twin",
                "3-interface stack evaluations per timed run", True, False),
    "lut": ("accuracy and cost of every default LUT", "random points of the "
            "interpolation test, clamped to [1000, 4000]", True, True),
    "mc": ("Monte Carlo random-walk samples per second, OpenCL against the NumPy twin",
           "random-walk samples per timed run", True, False),
    "preview": ("noise of the preview's environment sample sets against scipy's Sobol "
                "and Halton sets", "sphere size in pixels, at most 64 (the default means "
                "40)", False, False),
    "perf": ("tables, LUTs and Monte Carlo against the machine's measured limits",
             "table cells: below 90*180*90*180 = 262440000 the quick 45x90x45x90 table is "
             "baked, at or above it the full one", False, True),
    "table": ("dense 4D table bakes: cells per second, memory, lookup error",
              "table cells: 90x180x90x180 scaled evenly to about this many", False, True),
}


def default_report_dir(workload: str) -> Path:
    """Where ``-o`` without a folder writes: a folder of the system's temp dir."""
    return Path(tempfile.gettempdir()) / "brdfgen-bench" / workload


def _description(module) -> str:
    """The module docstring's first paragraph, without its leading command name."""
    doc = (module.__doc__ or "").strip().split("\n\n", 1)[0].replace("\n", " ")
    return doc.split(": ", 1)[1] if doc.startswith("``") and ": " in doc else doc


def run(args) -> int:
    from ..bench import WORKLOADS
    if getattr(args, "output", None) == "":
        args.output = str(default_report_dir(args.workload))
    return WORKLOADS[args.workload](args)


def register(sub):
    import importlib

    from ..bench import WORKLOADS
    p = sub.add_parser("bench", help="throughput/accuracy benchmarks (ratios in one run)",
                       description="Benchmarks that print ratios measured side by side in "
                                   "one run. `brdfgen bench WORKLOAD --help` shows a "
                                   "workload's own options.")
    wsub = p.add_subparsers(dest="workload", required=True, metavar="WORKLOAD")
    for name in sorted(WORKLOADS):
        module = importlib.import_module(WORKLOADS[name].__module__)
        short, what, repeats, has_report = _WORKLOAD_ARGS.get(
            name, (_description(module), "evaluations per run", True, True))
        w = wsub.add_parser(name, help=short, description=_description(module))
        # a workload that reads the shared default as its own count says which in `what`
        # (printing DEFAULT_N there would contradict it)
        w.add_argument("-n", type=int, default=DEFAULT_N,
                       help=what if "the default means" in what else
                       f"{what} (default %(default)d)")
        if repeats:
            w.add_argument("--repeat", type=int, default=5,
                           help="timed runs per variant, the best is kept (default "
                                "%(default)d)")
        if has_report:
            w.add_argument("-o", "--output", nargs="?", const="", default=None,
                           metavar="DIR",
                           help="write the report into DIR; -o alone: "
                                f"{default_report_dir(name)}")
        if name == "evaluate":
            w.add_argument("--before", default=None, metavar="DIR",
                           help="another brdfgen checkout (e.g. the previous release) timed "
                                "side by side, each variant in its own process")
        if name == "bake":
            w.add_argument("--options", default="paper", choices=("paper", "defaults"),
                           help="the model options of the standard table: paper "
                                "(options.PAPER_DEFAULTS, the row kernel: the fastest "
                                "table) or defaults (ModelOptions()) (default %(default)s)")
        if name == "accuracy":
            w.add_argument("--quick", action="store_true",
                           help="the quick size (fewer materials, angles and walks)")
        w.set_defaults(func=run, workload=name)
