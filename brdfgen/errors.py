"""Exceptions raised at brdfgen's boundaries (DESIGN.md §7).

Every user-facing error names the parameter, its value and the allowed values; the CLI
prints the message and exits with status 2.
"""

from __future__ import annotations

import difflib

__all__ = ["BrdfgenError", "InputError", "DeviceError", "BuildError", "did_you_mean"]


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


class DeviceError(BrdfgenError, RuntimeError):
    """No usable OpenCL device, or the device lacks a required capability."""


class BuildError(BrdfgenError, RuntimeError):
    """An OpenCL program failed to build; the message carries the options and the log."""
