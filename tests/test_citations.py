"""Every citation in the repository points at something a user who clones it has: a file in
docs/ (and, where a section is named, that section) or a paper -- never the team's private
notes outside the repository (issue 16 §5)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP_DIRS = {".git", ".venv", "out", "__pycache__", "perf", ".pytest_cache", ".hypothesis"}
TEXT = {".py", ".h", ".cl", ".md", ".toml", ".sh", ".txt", ".cfg", ".yml", ".yaml", ".json"}

#: names of notes that live outside the repository (assembled so this file does not cite them)
PRIVATE = re.compile("|".join(re.escape(n) for n in (
    "../" + "shared", "shared/" + "reference", "DESIGN" + ".md", "layering" + ".md",
    "toolchain" + ".md", "formats-and-luts" + ".md", "style-study" + ".md")))
DOC_CITE = re.compile(r"\bdocs/([\w.-]+\.(?:md|png))(?:\s*§\s?([0-9]+(?:\.[0-9]+)*))?")
MD_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _files():
    out = []
    for p in sorted(ROOT.rglob("*")):
        rel = p.relative_to(ROOT)
        if any(part in SKIP_DIRS for part in rel.parts) or not p.is_file():
            continue
        if p.suffix in TEXT or rel.parts[0] == ".ci":
            out.append(p)
    return out


FILES = _files()


def _text(p: Path) -> str:
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return ""


def _sections(doc: Path) -> set[str]:
    """The '§N' numbers of a doc's headings ('## §1.5 ...', '## 2. ...')."""
    found = set()
    for line in _text(doc).splitlines():
        m = re.match(r"#+\s+§?\s?([0-9]+(?:\.[0-9]+)*)\.?\s", line)
        if m:
            found.add(m.group(1))
    return found


def test01_files_were_found():
    names = {p.relative_to(ROOT).as_posix() for p in FILES}
    assert {"README.md", "docs/design.md", "kernels/layered.h", "brdfgen/options.py"} <= names


@pytest.mark.parametrize("path", [p for p in FILES if p.name != Path(__file__).name],
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test02_no_citation_outside_the_repository(path):
    bad = [f"{i}: {line.strip()[:120]}" for i, line in enumerate(_text(path).splitlines(), 1)
           if PRIVATE.search(line)]
    assert not bad, "cites notes a clone does not have:\n" + "\n".join(bad)


def test03_cited_docs_and_sections_exist():
    missing = []
    for p in FILES:
        for i, line in enumerate(_text(p).splitlines(), 1):
            for m in DOC_CITE.finditer(line):
                doc = ROOT / "docs" / m.group(1)
                where = f"{p.relative_to(ROOT)}:{i}"
                if not doc.exists():
                    missing.append(f"{where}: docs/{m.group(1)} does not exist")
                elif m.group(2) and m.group(2) not in _sections(doc):
                    missing.append(f"{where}: docs/{m.group(1)} has no section §{m.group(2)}")
    assert not missing, "\n".join(missing)


def test04_markdown_links_resolve():
    broken = []
    for p in FILES:
        if p.suffix != ".md":
            continue
        fenced = False
        for i, line in enumerate(_text(p).splitlines(), 1):
            if line.lstrip().startswith("```"):
                fenced = not fenced
            if fenced:
                continue
            for m in MD_LINK.finditer(re.sub(r"`[^`]*`", "", line)):   # not inside code
                target = m.group(1)
                if re.match(r"[a-z]+:", target):      # http:, https:, mailto:
                    continue
                if not (p.parent / target).exists():
                    broken.append(f"{p.relative_to(ROOT)}:{i}: {target}")
    assert not broken, "\n".join(broken)
