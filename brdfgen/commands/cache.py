"""``brdfgen cache info`` / ``brdfgen cache clear [NAME]``: see and empty the on-disk caches
(model LUTs, host tables, calibrations; brdfgen/caches.py)."""

from __future__ import annotations


def _info(args) -> int:
    from ..caches import LIMIT_ENV, cache_info, cache_root, format_size
    rows = cache_info()
    print(f"caches in {cache_root()} (limit per cache {format_size(rows[0]['limit'])}; "
          f"set {LIMIT_ENV})")
    for r in rows:
        print(f"  {r['name']:13s} {r['entries']:6d} entries {r['files']:6d} files "
              f"{format_size(r['bytes']):>10s}  {r['path']}")
    return 0


def _clear(args) -> int:
    from ..caches import clear, format_size
    for name, n, size in clear(args.name):
        print(f"cleared {name}: {n} entries, {format_size(size)}")
    return 0


def register(sub):
    from ..caches import CACHE_NAMES
    p = sub.add_parser("cache", help="show or clear the on-disk caches (LUTs, host tables, "
                       "calibrations)")
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    info = actions.add_parser("info", help="entries, files and size of each cache, and the "
                              "limit")
    info.set_defaults(func=_info)
    clr = actions.add_parser("clear", help="delete the entries of one cache or of all")
    clr.add_argument("name", nargs="?", default=None, metavar="NAME",
                     help=f"the cache to clear: {', '.join(CACHE_NAMES)} (default: all)")
    clr.set_defaults(func=_clear)
