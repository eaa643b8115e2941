"""Reading and writing every file brdfgen produces (docs/design.md §4).

``read(path)`` returns a :class:`Dataset` (``data``, ``axes``, ``channels``, ``meta``,
``sample(**coords)``) for any format; ``write(path, dataset, format=None, **options)``
picks the format from the extension unless told (``rgl`` — the renderers' ``.bsdf`` —
is written from a Material, see :mod:`brdfgen.io.rgl`).  Each format is a module of this package
defining ``FORMAT``, ``EXTENSIONS``, ``write(path, ds, **options)`` and ``read(path)``
(optionally ``sniff(first_bytes) -> bool``); they are discovered automatically.
All writes are atomic (:mod:`brdfgen.io.atomic`).  Every reader treats its file as
untrusted (:mod:`brdfgen.io.checks`): a damaged file raises one
:class:`~brdfgen.errors.DamagedFileError` naming it, and sizes are checked before memory
is committed.
"""

from __future__ import annotations

import importlib
import pkgutil
import struct
from pathlib import Path

from ..errors import DamagedFileError, InputError, display_path
from .atomic import check_path
from .checks import open_regular
from .dataset import Axis, Dataset, axis_values

__all__ = ["read", "write", "detect", "formats", "Axis", "Dataset", "axis_values"]

_SKIP = {"atomic", "checks", "dataset", "tensor_file"}
#: What a reader's own checks should have turned into DamagedFileError; caught here too,
#: so no malformed file ends in a traceback (MemoryError is not: sizes are checked first).
_PARSE_ERRORS = (ValueError, TypeError, KeyError, IndexError, EOFError, struct.error,
                 OverflowError, RecursionError)
_FORMATS: dict = {}


def formats() -> dict:
    """format name -> module."""
    if not _FORMATS:
        for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
            if info.name in _SKIP:
                continue
            module = importlib.import_module(f"{__name__}.{info.name}")
            if hasattr(module, "FORMAT"):
                _FORMATS[module.FORMAT] = module
    return _FORMATS


def _by_extension(path: Path):
    name = path.name.lower()
    for module in formats().values():
        if any(name.endswith(ext) for ext in module.EXTENSIONS):
            return module
    return None


def write(path, dataset, format: str | None = None, **options):
    """Write ``dataset`` (a :class:`Dataset`) to ``path`` in ``format`` (default: by
    extension).  The ``rgl`` format (``.bsdf``) is made from a material instead: pass a
    :class:`brdfgen.Material` (options as for :func:`brdfgen.io.rgl.write_material`)."""
    path = Path(check_path(path, "path"))
    if format is None:
        module = _by_extension(path)
        if module is None:
            raise InputError("path", f"cannot tell the format of '{display_path(path.name)}' "
                             f"from its extension; give format= one of {', '.join(formats())}")
    else:
        if format not in formats():
            raise InputError("format", f"{format!r} is not one of {', '.join(formats())}")
        module = formats()[format]
    if not isinstance(dataset, Dataset) and not getattr(module, "WRITES_MATERIALS", False):
        raise InputError("dataset", f"format {module.FORMAT!r} writes a Dataset (a baked "
                         f"table or LUT), got {type(dataset).__name__}; a material is "
                         "written as a renderer's tabulated BSDF by format='rgl' (.bsdf)")
    module.write(path, dataset, **options)


def detect(path):
    """The format module that reads ``path``: by its first bytes (each format's
    ``sniff``), else by its extension; None when neither tells."""
    path = Path(check_path(path, "path"))
    f, _ = open_regular(path, "brdfgen", empty_ok=True)
    with f:
        head = f.read(64)
    for module in formats().values():
        sniff = getattr(module, "sniff", None)
        if sniff is not None and sniff(head):
            return module
    return _by_extension(path)


def read(path) -> Dataset:
    """The :class:`Dataset` in the file ``path``, whatever its format.  A file that is
    missing, not a regular file or not readable raises InputError; one that is damaged
    or not what its name says raises :class:`~brdfgen.errors.DamagedFileError`."""
    path = Path(check_path(path, "path"))
    module = detect(path)
    if module is None:
        raise InputError(display_path(path), f"unknown file type; brdfgen reads "
                         f"{', '.join(formats())}")
    try:
        return module.read(path)
    except InputError:
        raise
    except _PARSE_ERRORS as exc:
        raise DamagedFileError(path, module.FORMAT,
                               f"unreadable ({type(exc).__name__}: {exc})") from None
