"""``brdfgen verify MANIFEST``: check that the outputs a manifest lists are what it says —
the job a CI pipeline runs (docs/design.md §6).

Re-reads every file and compares its canonical data hash with the manifest; with
``--rebake`` bakes every output again into a temporary folder and compares (bit-identical
on the recorded device and precision, within the entry's tolerance elsewhere).  Prints
one line per output and, for drift, where (output, worst cell by axis coordinates, by
how much).  Exit status 0 when everything matches, 1 on drift, 2 on bad input.
The comparison itself lives in :func:`brdfgen.scene.verify_manifest`.
"""

from __future__ import annotations

import sys


def run(args) -> int:
    from ..errors import InputError
    from ..scene import verify_manifest
    for flag, v in (("--rtol", args.rtol), ("--atol", args.atol)):
        if v is not None and not v >= 0:
            raise InputError(flag, f"must be a number >= 0, got {v}")
    mode = "re-bake" if args.rebake else "re-read"
    print(f"# verify {args.manifest} ({mode})", file=sys.stderr)
    res = verify_manifest(args.manifest, rebake=args.rebake, device=args.device,
                          locate=not args.no_locate, rtol=args.rtol, atol=args.atol,
                          progress=not args.no_progress, keep=args.keep)
    bad = [k for k, (ok, _) in res.outputs.items() if not ok]
    if bad:
        print(f"verify: {len(bad)} of {len(res.outputs)} output(s) drifted: {', '.join(bad)}")
        return 1
    print(f"verify: all {len(res.outputs)} output(s) match")
    return 0


def register(sub):
    p = sub.add_parser("verify", help="check baked outputs against a manifest (CI); exit 1 "
                                      "on drift")
    p.add_argument("manifest", help="manifest JSON written by brdfgen bake")
    p.add_argument("--rebake", action="store_true",
                   help="bake every output again into a temporary folder and compare it "
                        "with the manifest")
    p.add_argument("--rtol", type=float, default=None,
                   help="relative tolerance where bit-identical output is not promised "
                        "(default: each output's, from the scene or by precision)")
    p.add_argument("--atol", type=float, default=None,
                   help="absolute tolerance (the data's unit, 1/sr for tables), as --rtol")
    p.add_argument("--no-locate", action="store_true",
                   help="on a hash mismatch, do not re-bake to find the differing cell")
    p.add_argument("--keep", metavar="DIR", default=None,
                   help="keep re-baked files in DIR instead of a temporary folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)
