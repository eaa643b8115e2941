"""``brdfgen bench WORKLOAD``: benchmarks printing ratios measured side by side."""

from __future__ import annotations


def run(args) -> int:
    from ..bench import WORKLOADS
    return WORKLOADS[args.workload](args)


def register(sub):
    from ..bench import WORKLOADS
    p = sub.add_parser("bench", help="throughput/accuracy benchmarks (ratios in one run)")
    p.add_argument("workload", choices=sorted(WORKLOADS), help="what to measure")
    p.add_argument("-n", type=int, default=1 << 20, help="evaluations per run")
    p.add_argument("--repeat", type=int, default=5, help="runs per variant (best is kept)")
    p.add_argument("-o", "--output", default=None, help="report folder (where supported)")
    p.add_argument("--before", default=None, metavar="DIR",
                   help="another brdfgen checkout to time side by side (where supported)")
    p.set_defaults(func=run)
