"""The package's layering (issue 17): no module of brdfgen imports another in a circle.

The import graph is read from the sources with ``ast``: every ``import`` and ``from …
import`` counts as an edge, at module level and inside functions alike (an import moved
into a function hides a circle from the interpreter, not from the design).  Importing
``brdfgen.a.b`` also runs ``brdfgen/a/__init__.py``, so it is an edge to the package
``brdfgen.a`` too — except from inside that package, whose own modules import their
siblings while it initialises.  Third-party packages (optional or not) are not part of
the graph.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "brdfgen"

#: Circles known to be fixed on another branch; the lead removes each entry after merging
#: that branch (the test then guards the whole package).
KNOWN_CIRCLES: dict = {}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict:
    """Dotted name -> source path of every module of the package."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _package_of(name: str, path: Path) -> str:
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def _absolute(node: ast.ImportFrom, package: str) -> str:
    if not node.level:
        return node.module or ""
    base = package.split(".")
    if node.level > 1:
        base = base[:-(node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imported(name: str, path: Path, known) -> set:
    """The brdfgen modules that ``name`` (at ``path``) imports, anywhere in its source."""
    package = _package_of(name, path)
    targets = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, package)
            targets.add(base)
            # ``from pkg import sub`` imports the submodule pkg.sub when there is one
            subs = (f"{base}.{a.name}" for a in node.names)
            targets.update(sub for sub in subs if sub in known)
    edges = set()
    for target in targets:
        if target != "brdfgen" and not target.startswith("brdfgen."):
            continue
        parts = target.split(".")
        for i in range(2, len(parts) + 1):
            mod = ".".join(parts[:i])
            # a package's own modules do not re-enter its __init__ by importing siblings
            if mod in known and mod != name and not (name + ".").startswith(mod + "."):
                edges.add(mod)
    return edges


def import_graph() -> dict:
    known = modules()
    return {name: imported(name, path, known) for name, path in known.items()}


def circles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(frozenset(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def a_cycle(graph: dict, comp: frozenset) -> list:
    """One concrete cycle inside ``comp``, for the failure message."""
    start = min(comp)
    path, seen = [start], {start}
    while True:
        nxt = sorted(w for w in graph[path[-1]] if w in comp)
        back = [w for w in nxt if w in path]
        if back:
            return path[path.index(back[0]):] + [back[0]]
        step = next(w for w in nxt if w not in seen)
        seen.add(step)
        path.append(step)


def test01_the_graph_sees_function_level_and_relative_imports():
    graph = import_graph()
    # brdfgen/cli.py imports its commands inside functions; tables/bake.py imports
    # relatively from its own package and from the parent
    assert "brdfgen.tables.journal" in graph["brdfgen.tables.bake"]
    assert "brdfgen.material" in graph["brdfgen.tables.bake"]
    assert "brdfgen.tables" not in graph["brdfgen.tables.bake"]
    assert any(m.startswith("brdfgen.commands") for m in graph["brdfgen.cli"])
    # the circle finder finds a planted circle
    planted = dict(graph, **{"brdfgen.errors": graph["brdfgen.errors"] | {"brdfgen.cli"}})
    assert any("brdfgen.errors" in c for c in circles(planted))


def test02_no_module_imports_another_in_a_circle():
    graph = import_graph()
    found = circles(graph)
    unknown = [c for c in found if c not in KNOWN_CIRCLES]
    assert not unknown, "import circles: " + "; ".join(
        " -> ".join(a_cycle(graph, c)) for c in unknown)


@pytest.mark.parametrize("circle", sorted(KNOWN_CIRCLES, key=sorted),
                         ids=lambda c: "+".join(sorted(m.rsplit(".", 1)[-1] for m in c)))
def test03_known_circles_are_still_there(circle):
    """An allow-list entry whose circle is gone must be removed (so it cannot hide a new
    one): this fails once the branch named in the entry has been merged."""
    assert circle in circles(import_graph()), \
        f"circle {sorted(circle)} is gone ({KNOWN_CIRCLES[circle]}): remove its entry"


#: a module or kernel file longer than this says at its top why it is one piece (issue 17)
LONG_MODULE_LINES = 520


def test04_long_modules_say_why_they_are_one_piece():
    """Every brdfgen module and kernel file over LONG_MODULE_LINES lines states, within
    its first 80 lines, "Why one module/header of ~N lines: ..." -- the reason it is not
    split (a twin as long as its header, one renderer, one file's life...)."""
    files = sorted(PACKAGE.rglob("*.py")) + sorted((ROOT / "kernels").glob("*.[hc]*"))
    unexplained = []
    for f in files:
        lines = f.read_text(encoding="utf-8").splitlines()
        if len(lines) > LONG_MODULE_LINES and \
                not any("Why one " in line for line in lines[:80]):
            unexplained.append(f"{f.relative_to(ROOT)} ({len(lines)} lines)")
    assert not unexplained, "long modules without a stated reason: " + ", ".join(unexplained)
