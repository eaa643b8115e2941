"""The ``brdfgen`` command line.  Parses arguments and prints; no physics lives here.

Each subcommand lives in its own module of :mod:`brdfgen.commands` exposing
``register(subparsers)``; modules are discovered automatically, in name order.
Errors raised as :class:`brdfgen.errors.BrdfgenError` are printed on stderr and exit with
status 2 (argparse's own usage errors exit 2 too).  Warnings print as one line,
``brdfgen: warning: …``, without the source line a Python warning shows.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import pkgutil
import sys
import warnings

from . import commands
from ._version import __version__
from .errors import BrdfgenError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="brdfgen", description="Bake BRDF tables and LUTs.")
    ap.add_argument("--version", action="version", version=f"brdfgen {__version__}")
    ap.add_argument("--device", default=None,
                    help="OpenCL device: 'P:D' indices or a name substring (default: "
                         "BRDFGEN_DEVICE, PYOPENCL_CTX, then PoCL's CPU device)")
    sub = ap.add_subparsers(dest="command", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return ap


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """A warning as the command line prints it: one line, no source file or line."""
    stream = sys.stderr if file is None else file
    with contextlib.suppress(OSError, ValueError):
        stream.write(f"brdfgen: warning: {message}\n")


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    saved = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        # a bad cache limit is an error before any work, not at the first cache write
        # (which may come minutes into a bake)
        from .caches import cache_limit
        cache_limit()
        return args.func(args)
    except BrdfgenError as exc:
        print(f"brdfgen: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("brdfgen: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = saved


if __name__ == "__main__":
    sys.exit(main())
