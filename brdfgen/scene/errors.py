"""Bad scene input: :class:`SceneError`, an :class:`~brdfgen.errors.InputError` naming the
scene (or manifest) file and the key (docs/design.md §7)."""

from __future__ import annotations

from ..errors import InputError

__all__ = ["SceneError", "rekey"]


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
