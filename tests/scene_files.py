"""Scene files shared by the tests (tests/scenes/): the materials of materials.toml, picked
by name, in front of a test's ``[[outputs]]`` (tests/scenes/<name>.toml)."""

from __future__ import annotations

import re
from pathlib import Path

SCENES = Path(__file__).resolve().parent / "scenes"

_HEAD = re.compile(r"^\[materials\.(\w+)\]$", re.M)


def _library() -> dict:
    text = (SCENES / "materials.toml").read_text()
    heads = list(_HEAD.finditer(text))
    ends = [m.start() for m in heads[1:]] + [len(text)]
    return {m.group(1): text[m.start():end].rstrip() + "\n" for m, end in zip(heads, ends)}


def materials(*names: str) -> str:
    """The ``[materials.NAME]`` tables of ``names``, in that order, blank-line separated."""
    lib = _library()
    return "\n" + "\n".join(lib[n] for n in names)


def outputs(name: str) -> str:
    """The ``[[outputs]]`` entries of tests/scenes/<name>.toml."""
    return (SCENES / f"{name}.toml").read_text()


def scene(name: str, *names: str) -> str:
    """A whole scene: the materials ``names`` and the outputs of ``name``."""
    return materials(*names) + outputs(name)
