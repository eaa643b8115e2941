"""Reading and writing every file brdfgen produces (DESIGN.md §4).

``read(path)`` returns a :class:`Dataset` (``data``, ``axes``, ``channels``, ``meta``,
``sample(**coords)``) for any format; ``write(path, dataset, format=None, **options)``
picks the format from the extension unless told (``rgl`` — the renderers' ``.bsdf`` —
is written from a Material, see :mod:`brdfgen.io.rgl`).  Each format is a module of this package
defining ``FORMAT``, ``EXTENSIONS``, ``write(path, ds, **options)`` and ``read(path)``
(optionally ``sniff(first_bytes) -> bool``); they are discovered automatically.
All writes are atomic (:mod:`brdfgen.io.atomic`).
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

from ..errors import InputError
from .dataset import Axis, Dataset, axis_values

__all__ = ["read", "write", "formats", "Axis", "Dataset", "axis_values"]

_SKIP = {"atomic", "dataset", "tensor_file"}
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
    path = Path(path)
    if format is None:
        module = _by_extension(path)
        if module is None:
            raise InputError("path", f"cannot tell the format of {path.name!r} from its "
                             f"extension; give format= one of {', '.join(formats())}")
    else:
        if format not in formats():
            raise InputError("format", f"{format!r} is not one of {', '.join(formats())}")
        module = formats()[format]
    if not isinstance(dataset, Dataset) and not getattr(module, "WRITES_MATERIALS", False):
        raise InputError("dataset", f"format {module.FORMAT!r} writes a Dataset (a baked "
                         f"table or LUT), got {type(dataset).__name__}; a material is "
                         "written as a renderer's tabulated BSDF by format='rgl' (.bsdf)")
    module.write(path, dataset, **options)


def read(path) -> Dataset:
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "file not found")
    with open(path, "rb") as f:
        head = f.read(64)
    for module in formats().values():
        sniff = getattr(module, "sniff", None)
        if sniff is not None and sniff(head):
            return module.read(path)
    module = _by_extension(path)
    if module is None:
        raise InputError(str(path), f"unknown file type; brdfgen reads {', '.join(formats())}")
    return module.read(path)
