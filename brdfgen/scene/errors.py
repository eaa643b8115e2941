"""Bad scene input: :class:`SceneError`, an :class:`~brdfgen.errors.InputError` naming the
scene (or manifest) file and the key (docs/design.md §7); a bake the file system stops:
:class:`WriteError`."""

from __future__ import annotations

from ..errors import BrdfgenError, InputError

__all__ = ["SceneError", "WriteError", "rekey"]


class SceneError(InputError):
    """Bad scene input: ``file`` (as given), ``parameter`` (the dotted key, e.g.
    ``outputs[1].resolution``, or a line and column) and the message."""

    def __init__(self, file, parameter: str | None, message: str):
        self.file = str(file)
        super().__init__(parameter or "", message)
        self.args = (f"{self.file}: {parameter}: {message}" if parameter
                     else f"{self.file}: {message}",)

    def __str__(self) -> str:
        return self.args[0]


def rekey(file, prefix: str | None, exc: InputError) -> SceneError:
    """An InputError from a lower layer (material, options, spec) as a SceneError whose
    key is prefixed with where it came from in the scene."""
    if isinstance(exc, SceneError):
        return exc
    text = str(exc)
    head = f"{exc.parameter}: "
    message = text[len(head):] if text.startswith(head) else text
    key = f"{prefix}.{exc.parameter}" if prefix else exc.parameter
    return SceneError(file, key, message)


class WriteError(BrdfgenError):
    """A bake stopped because a file could not be written: the disk (or quota) is full,
    the file system is read-only, or permission is denied.  One message, exit status 2;
    the outputs completed before are in the manifest, the others keep their old version,
    and an interrupted table's partial file is removed when the disk is full (its space
    given back) and kept for a resume otherwise."""

    def __init__(self, error: OSError, disk_full: bool):
        self.error = error
        where = f" {error.filename}" if error.filename else ""
        reason = error.strerror or str(error)
        then = ("the interrupted table's partial file was removed to free its space; free "
                "some space and bake again" if disk_full else
                "make the folder writable (or choose another with --out-dir) and bake again")
        super().__init__(f"cannot write{where}: {reason}. The outputs completed so far are "
                         f"in the manifest and the others keep their old version; {then}")
