"""The constants the kernels and the Python side share, read from the kernel headers.

Each constant is defined once, as a ``#define`` in ``kernels/*.h``; the Python modules
that need it (the twins in :mod:`brdfgen.reference`, :mod:`brdfgen.material`,
:mod:`brdfgen.options`) read it from there at import instead of repeating the number, so
the two sides cannot drift apart.  Only object-like defines whose value is an integer
literal (``8``, ``1u``) or a ``real`` literal (``R(1e-4)``) are constants in this sense;
everything else (macros with arguments, expressions) is left to the C preprocessor.
Reading a header is a file read (no OpenCL): ``import brdfgen`` needs no device.
"""

from __future__ import annotations

import re
from functools import lru_cache

from .runtime import kernels_dir

__all__ = ["header_defines"]

_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
_DEFINE = re.compile(r"^[ \t]*#[ \t]*define[ \t]+([A-Za-z_]\w*)[ \t]+(.+?)[ \t]*$", re.M)
_INT = re.compile(r"[-+]?\d+[uU]?")
_REAL = re.compile(r"R\(\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*\)")


def _value(text: str):
    if _INT.fullmatch(text):
        return int(text.rstrip("uU"))
    m = _REAL.fullmatch(text)
    return float(m.group(1)) if m else None


@lru_cache(maxsize=None)
def header_defines(header: str) -> dict:
    """name -> value (int, or float for ``R(x)``) of every literal ``#define`` in
    ``kernels/<header>``, in the order of the file."""
    text = _COMMENT.sub(" ", (kernels_dir() / header).read_text())
    out = {}
    for name, raw in _DEFINE.findall(text):
        value = _value(raw)
        if value is not None:
            out[name] = value
    return out
