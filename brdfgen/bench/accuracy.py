"""``brdfgen bench accuracy -o DIR``: error of the analytic layered model against the Monte
Carlo reference and its run time, for every option set, written as a Markdown + PNG report
(issue 6; the logic lives in :mod:`brdfgen.accuracy`).

Bench arguments: ``-n`` MC walks per material and incident angle (the bench command's
default 2^20 is the full benchmark's); ``--repeat`` timing repetitions; ``-o`` the report
folder (default ``accuracy_report``); ``--quick`` when the bench command offers it.
``python -m brdfgen.accuracy`` exposes every size (``--quick``, ``--samples``,
``--angles``, ``--bins``, ``--tables``, ...).
"""

from __future__ import annotations

WORKLOAD = "accuracy"
DEFAULT_OUTPUT = "accuracy_report"
#: The bench command's default -n; taken to mean "the size's own walk count", so that
#: ``--quick`` without -n runs the quick size's 2^18 walks, not 2^20.
BENCH_DEFAULT_N = 1 << 20


def config_from_args(args):
    """The :class:`brdfgen.accuracy.AccuracyConfig` of the bench command's arguments."""
    from ..accuracy import AccuracyConfig
    size = "quick" if getattr(args, "quick", False) else "full"
    n = getattr(args, "n", None)
    return AccuracyConfig.preset(size, samples=None if n == BENCH_DEFAULT_N else n,
                                 repeat=getattr(args, "repeat", None),
                                 device=getattr(args, "device", None))


def run(args) -> int:
    from ..accuracy import run_accuracy
    cfg = config_from_args(args)
    out = args.output or DEFAULT_OUTPUT
    res = run_accuracy(cfg, out)
    ch = res["choice"]["overall"]
    print(f"best overall trade-off: {ch['set']} (lobe rRMSE {100 * ch['error']:.1f} %, "
          f"{ch['seconds_per_eval'] * 1e6:.2f} µs per evaluation); report: {out}/report.md")
    return 0
