"""``brdfgen bake SCENE.toml``: bring the ``[[outputs]]`` of a scene file up to date.

The whole scene is validated first (:func:`brdfgen.scene.load_scene`; a bad entry stops
the command with exit status 2 and an error naming the file and key, before anything is
written), then planned (:func:`brdfgen.scene.plan_bake`: what to bake, copy or skip, and
why) and run (:func:`brdfgen.scene.bake_scene`), here or over a Dask cluster with
``--scheduler``.  The manifest (``<scene name>.manifest.json`` beside the scene, or
``--manifest``) is rewritten after every completed output; ``brdfgen verify`` checks it.
"""

from __future__ import annotations

import sys


#: Largest --chunk-mb / --memory-limit-mb: 2^30 MiB (1 PiB) keeps every size derived
#: from them exact in the int64 arithmetic of numpy and OpenCL buffer sizes.
MAX_BUDGET_MB = 1 << 30


def _budget(value: float, flag: str) -> int:
    import math

    from ..errors import InputError
    if not math.isfinite(value) or not 0 < value <= MAX_BUDGET_MB:
        raise InputError(flag, f"must be a finite number of MiB in (0, {MAX_BUDGET_MB}], got "
                         f"{value:g}")
    return int(value * 2**20)


def run(args) -> int:
    from ..errors import InputError
    from ..scene import bake_scene, format_plan, load_scene, plan_bake
    chunk_bytes = _budget(args.chunk_mb, "--chunk-mb")
    memory_limit = _budget(args.memory_limit_mb, "--memory-limit-mb")
    if chunk_bytes > memory_limit:
        raise InputError("--chunk-mb", f"{args.chunk_mb:g} MiB exceeds --memory-limit-mb "
                         f"{args.memory_limit_mb:g} MiB")
    scene = load_scene(args.scene, out_dir=args.out_dir, allow_outside=args.allow_outside,
                       manifest=args.manifest, chunk_bytes=chunk_bytes,
                       memory_limit=memory_limit)
    plan = plan_bake(scene, force=args.force)
    if args.dry_run:
        for line in format_plan(plan):
            print(line)
        return 0
    client = None
    if args.scheduler:
        from ..scene.distributed import connect
        client = connect(args.scheduler, timeout=args.scheduler_timeout)
    try:
        print(f"# {args.scene}: {len(plan.steps)} output(s): {plan.count('bake')} to bake, "
              f"{plan.count('copy')} to copy, {plan.count('skip')} up to date"
              + (f"; on the cluster at {args.scheduler}" if client is not None else ""),
              file=sys.stderr)
        try:
            res = bake_scene(plan, device=args.device, progress=not args.no_progress,
                             resume=not args.no_resume, client=client)
        except KeyboardInterrupt:
            keep = "" if args.no_resume else (" and an interrupted table's partial file is "
                                              "kept: the next run resumes it")
            print(f"brdfgen: bake interrupted; the outputs completed so far are in the "
                  f"manifest{keep}", file=sys.stderr)
            raise
    finally:
        if client is not None:
            client.close()
    split = ""
    if res.workers:
        split = "; chunk tasks per worker: " + ", ".join(
            f"{w} {n}" for w, n in sorted(res.workers["tasks"].items())) + \
            f" ({res.workers['shared_writes']} written by the workers to the shared files)"
    dropped = f"; dropped from the manifest: {', '.join(res.dropped)}" if res.dropped else ""
    print(f"# baked {len(res.baked)}, copied {len(res.copied)}, skipped {len(res.skipped)} "
          f"in {res.seconds:.1f} s; manifest {scene.show(scene.manifest_path)}{split}"
          f"{dropped}", file=sys.stderr)
    return 0


def register(sub):
    from ..tables.bake import DEFAULT_CHUNK_BYTES, IN_MEMORY_LIMIT
    p = sub.add_parser("bake", help="bake the [[outputs]] of a scene file that are out of "
                                    "date (tables, LUTs) and update its manifest")
    p.add_argument("scene", help="scene TOML file with [materials.NAME] and [[outputs]]")
    p.add_argument("--dry-run", action="store_true",
                   help="validate and print the plan (bake / copy / skip, with the reason "
                        "for each); write nothing")
    p.add_argument("--force", action="store_true",
                   help="bake every output again, even when up to date")
    p.add_argument("--manifest", metavar="PATH", default=None,
                   help="manifest to write (default: <scene name>.manifest.json beside the "
                        "scene file)")
    p.add_argument("--out-dir", metavar="DIR", default=None,
                   help="folder that relative output paths start from and stay inside "
                        "(default: the scene file's folder)")
    p.add_argument("--allow-outside", action="store_true",
                   help="accept absolute output paths and paths leaving the output folder")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="bake on a Dask distributed cluster (e.g. tcp://host:8786); needs "
                        "the 'distributed' package")
    p.add_argument("--scheduler-timeout", type=float, default=20.0, metavar="SECONDS",
                   help="how long to wait for the scheduler and a first worker "
                        "(default %(default)g)")
    p.add_argument("--chunk-mb", type=float, default=DEFAULT_CHUNK_BYTES / 2**20,
                   help="memory budget of the table baker's chunk buffers, MiB "
                        "(default %(default)g)")
    p.add_argument("--memory-limit-mb", type=float, default=IN_MEMORY_LIMIT / 2**20,
                   help="refuse outputs whose bake would hold more than this in memory "
                        "(OpenEXR tables are assembled whole), MiB (default %(default)g)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--no-resume", action="store_true",
                   help="start interrupted table bakes afresh instead of resuming them")
    p.set_defaults(func=run)
