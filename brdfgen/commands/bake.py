"""``brdfgen bake SCENE.toml``: bake every ``[[outputs]]`` entry of a scene file.

All entries are validated first (brdfgen.tables.scene.plan_outputs): a bad entry stops
the command with an error naming its key before anything is baked.  Table outputs are
streamed to disk (bounded memory, progress on stderr, resumable after an interruption);
LUT outputs go to brdfgen.lut when it is installed.
"""

from __future__ import annotations

import sys


def run(args) -> int:
    from ..errors import InputError
    from ..tables.scene import bake_outputs, plan_outputs
    if not args.chunk_mb > 0:
        raise InputError("--chunk-mb", f"must be > 0, got {args.chunk_mb}")
    chunk_bytes = int(args.chunk_mb * 2**20)
    plan = plan_outputs(args.scene, device=args.device, chunk_bytes=chunk_bytes)
    print(f"# {args.scene}: {len(plan)} output(s)", file=sys.stderr)
    bake_outputs(plan, device=args.device, chunk_bytes=chunk_bytes,
                 progress=not args.no_progress, resume=not args.no_resume)
    return 0


def register(sub):
    from ..tables.bake import DEFAULT_CHUNK_BYTES
    p = sub.add_parser("bake", help="bake the [[outputs]] of a scene file (tables, LUTs)")
    p.add_argument("scene", help="scene TOML file with [materials.NAME] and [[outputs]]")
    p.add_argument("--chunk-mb", type=float, default=DEFAULT_CHUNK_BYTES / 2**20,
                   help="memory budget of the table baker's chunk buffers, MiB "
                        "(default %(default)g)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--no-resume", action="store_true",
                   help="start interrupted table bakes afresh instead of resuming them")
    p.set_defaults(func=run)
