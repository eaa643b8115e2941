"""Fenced blocks of README.md and docs/*.md, and the directives that say how a test runs
them (tests/test_docs.py).

A directive is an HTML comment right before a fenced block (invisible when rendered):

- ``<!-- docs-test: skip REASON -->``: not run; the reason is required and listed.
- ``<!-- docs-test: replace "OLD" "NEW" -->`` (repeatable): text substitutions applied to
  the next block before it runs — the short sizes a test can afford.
- ``<!-- docs-test: setup ... -->`` whose body after ``setup`` is Python: before a
  Python block, run in the file's shared namespace first (names a snippet takes as
  given); before a shell block, run in a fresh interpreter in the scratch folder before
  the block's first command (the files its commands take as given).
- ``<!-- docs-test: status N -->``: the exit status every command of the next shell block
  must return (default 0), for a block that shows a command refusing bad input or
  reporting drift.

Languages: ``python`` blocks of one file run in order in one shared namespace;
``bash``/``sh`` lines and ``console`` lines starting with ``$ `` are shell commands;
``toml`` blocks must parse. Blocks without a language (synopses, output) are text.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_FENCE = re.compile(r"^(\s*)```([A-Za-z0-9_-]*)\s*$")
_DIRECTIVE = re.compile(r"<!--\s*docs-test:\s*(\w+)(.*?)-->", re.S)


@dataclass
class Block:
    path: Path
    line: int               # 1-based line of the opening fence
    lang: str
    text: str
    skip: str | None = None
    replace: list = field(default_factory=list)
    setup: list = field(default_factory=list)
    status: int = 0

    @property
    def where(self) -> str:
        path = self.path.relative_to(ROOT) if self.path.is_relative_to(ROOT) else self.path
        return f"{path.as_posix()}:{self.line}"

    def runnable_text(self) -> str:
        t = self.text
        for old, new in self.replace:
            if old not in t:
                raise AssertionError(f"{self.where}: replace directive {old!r} not in the block")
            t = t.replace(old, new)
        return t


def doc_files() -> list:
    return [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))


def blocks(path: Path) -> list:
    """Every fenced block of one Markdown file with the directives written before it."""
    lines = path.read_text(encoding="utf-8").splitlines()
    out, pending, i = [], [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            if "<!--" in lines[i] and "docs-test" in lines[i]:
                j = i
                while "-->" not in lines[j]:
                    j += 1
                pending.append("\n".join(lines[i:j + 1]))
                i = j + 1
                continue
            if lines[i].strip():
                pending = []   # a directive binds to the block right after it (blank lines aside)
            i += 1
            continue
        indent, lang = m.group(1), m.group(2)
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith("```"):
            j += 1
        body = "\n".join(l[len(indent):] if l.startswith(indent) else l for l in lines[i + 1:j])
        b = Block(path, i + 1, lang, body)
        for d in pending:
            for kind, rest in _DIRECTIVE.findall(d):
                if kind == "skip":
                    b.skip = rest.strip() or None
                    if not b.skip:
                        raise AssertionError(f"{b.where}: a skip directive needs a reason")
                elif kind == "replace":
                    pair = shlex.split(rest.strip())
                    if len(pair) != 2:
                        raise AssertionError(f"{b.where}: replace takes two quoted strings")
                    b.replace.append(tuple(pair))
                elif kind == "setup":
                    b.setup.append(rest.strip("\n"))
                elif kind == "status":
                    if not rest.strip().isdigit():
                        raise AssertionError(f"{b.where}: status takes an exit status, got "
                                             f"{rest.strip()!r}")
                    b.status = int(rest.strip())
                else:
                    raise AssertionError(f"{b.where}: unknown docs-test directive {kind!r}")
        out.append(b)
        pending = []
        i = j + 1
    return out


def shell_commands(block: Block) -> list:
    """The command lines of a bash/sh/console block (continuations joined, comments and
    console output dropped)."""
    text = block.runnable_text()
    cmds, cur = [], ""
    for raw in text.splitlines():
        line = raw.rstrip()
        if block.lang == "console" and not cur:
            if not line.startswith("$ "):
                continue   # console output
            line = line[2:]
        if not cur and (not line.strip() or line.lstrip().startswith("#")):
            continue
        if line.endswith("\\"):
            cur += line[:-1] + " "
            continue
        cmds.append((cur + line).strip())
        cur = ""
    return cmds
