"""Exceptions raised at brdfgen's boundaries (docs/design.md §7).

Every user-facing error names the parameter, its value and the allowed values; the CLI
prints the message and exits with status 2.
"""

from __future__ import annotations

import difflib
import os
import sys

__all__ = ["BrdfgenError", "InputError", "DamagedFileError", "DeviceError", "BuildError",
           "did_you_mean", "display_path", "external_stacklevel"]


def did_you_mean(word, choices) -> str:
    """" (did you mean 'x'?)" naming the choice closest to a mistyped ``word`` (difflib's
    ratio >= 0.6), or "" when none is close."""
    near = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


class BrdfgenError(Exception):
    """Base class of brdfgen's own errors."""


class InputError(BrdfgenError, ValueError):
    """Bad user input.  ``parameter`` is the dotted name of the offending parameter."""

    def __init__(self, parameter: str, message: str):
        self.parameter = parameter
        super().__init__(f"{parameter}: {message}")


class DamagedFileError(InputError):
    """A file that is not what its name or contents say: empty, truncated, a header that
    contradicts the data or the file's size, a missing or mismatched sidecar.  ``path`` is
    the file (``parameter`` is its printable form), ``format`` the brdfgen.io format it
    was read as and ``reason`` what is wrong.  Callers that keep outputs up to date catch
    this class to treat the file as changed on disk and write it again."""

    def __init__(self, path, format: str, reason: str):
        self.path = path
        self.format = format
        self.reason = reason
        super().__init__(display_path(path), f"not a valid {format} file: {reason}")


class DeviceError(BrdfgenError, RuntimeError):
    """No usable OpenCL device, or the device lacks a required capability."""


class BuildError(BrdfgenError, RuntimeError):
    """An OpenCL program failed to build; the message carries the options and the log."""


def display_path(path) -> str:
    """``path`` as text that any terminal prints: bytes the file system encoding could
    not decode (kept by Python as lone surrogates) and control characters are shown as
    backslash escapes, so a file name is never a reason for an error message to fail."""
    text = os.fsdecode(path) if isinstance(path, (str, bytes, os.PathLike)) else str(path)
    raw = text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    if raw.isprintable():
        return raw
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in raw)


def external_stacklevel() -> int:
    """The ``stacklevel`` for :func:`warnings.warn` called here's caller that points at
    the first frame outside the brdfgen package: the user's line, not ours."""
    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    frame = sys._getframe(1)
    level = 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package):
        frame = frame.f_back
        level += 1
    return level
