"""Every fenced command and snippet in README.md and docs/ runs (at the short sizes its
directives give, tests/docs_blocks.py), so the documentation stays true.

Commands and snippets run in a scratch folder holding a copy of examples/ (so outputs do
not land in the checkout), with the virtual environment's ``bin`` first on PATH and
``.venv`` linked to it. Every file's blocks share that folder: a file's Python blocks run
in order (test03), then every file's shell commands in order (test04), so a Python block
cannot count on a file a shell command of its page writes (a setup directive writes it).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from docs_blocks import ROOT, blocks, doc_files, shell_commands

ALL = [b for f in doc_files() for b in blocks(f)]
PYTHON = [b for b in ALL if b.lang == "python"]
SHELL = [(b, k, c) for b in ALL if b.lang in ("bash", "sh", "console") and not b.skip
         for k, c in enumerate(shell_commands(b))]
TOML = [b for b in ALL if b.lang == "toml" and not b.skip]
#: one command may take this long (the directives keep sizes short)
TIMEOUT = 240


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("docs")
    shutil.copytree(ROOT / "examples", d / "examples",
                    ignore=shutil.ignore_patterns("out", "*.manifest.json"))
    (d / ".venv").symlink_to(Path(sys.prefix))   # README commands say .venv/bin/brdfgen
    return d


def _env():
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.prefix) / "bin") + os.pathsep + env.get("PATH", "")
    env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    env.setdefault("PYVISTA_OFF_SCREEN", "true")
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test01_directives_and_fences_parse():
    """Every directive is well formed and every skip says why (collecting ALL did it);
    the list of skipped blocks is short and printed for review."""
    skipped = [(b.where, b.skip) for b in ALL if b.skip]
    assert all(reason for _, reason in skipped)
    assert len(skipped) <= len(ALL) // 3, skipped


def test01b_directive_language(tmp_path):
    """Each directive binds to the next fence, blank lines aside; a bad one is refused."""
    page = tmp_path / "page.md"
    page.write_text(
        '<!-- docs-test: setup\nx = 1\n-->\n<!-- docs-test: replace "64" "4" -->\n\n'
        "```python\nprint(64)\n```\n\n"
        "<!-- docs-test: status 2 -->\ntext between\n```bash\ntrue\n```\n\n"
        "<!-- docs-test: status 2 -->\n```console\n$ brdfgen info \\\n  x.brdf4d\n"
        "brdfgen: error: …\n```\n", encoding="utf-8")
    py, sh, con = blocks(page)
    assert py.setup == ["x = 1"] and py.runnable_text() == "print(4)" and py.status == 0
    assert sh.status == 0                 # the text line in between unbinds the directive
    assert con.status == 2 and shell_commands(con) == ["brdfgen info    x.brdf4d"]
    for bad in ("<!-- docs-test: status two -->", "<!-- docs-test: skip -->",
                "<!-- docs-test: unknown -->"):
        page.write_text(bad + "\n```bash\ntrue\n```\n", encoding="utf-8")
        with pytest.raises(AssertionError):
            blocks(page)


@pytest.mark.parametrize("block", TOML, ids=[b.where for b in TOML])
def test02_toml_blocks_parse(block):
    tomllib.loads(block.runnable_text())


def _python_files():
    return sorted({b.path for b in PYTHON if not b.skip})


@pytest.mark.parametrize("path", _python_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test03_python_snippets_run(path, scratch):
    """The file's Python blocks, in order, in one namespace (setup directives first)."""
    parts = ["import sys", "ns = {'__name__': '__docs__'}"]
    for b in PYTHON:
        if b.path != path or b.skip:
            continue
        for s in b.setup:
            parts.append(f"exec(compile({s!r}, {b.where + ' (setup)'!r}, 'exec'), ns)")
        parts.append(f"exec(compile({b.runnable_text()!r}, {b.where!r}, 'exec'), ns)")
    r = subprocess.run([sys.executable, "-c", "\n".join(parts)], cwd=scratch, env=_env(),
                       capture_output=True, text=True, timeout=TIMEOUT * 2)
    assert r.returncode == 0, f"{path.name}:\n{r.stdout[-3000:]}\n{r.stderr[-6000:]}"


@pytest.mark.parametrize("block,k,cmd", SHELL, ids=[f"{b.where}#{k}" for b, k, _ in SHELL])
def test04_shell_commands_run(block, k, cmd, scratch):
    """Each command exits with the block's status (0 unless a directive says otherwise);
    the block's setup directives run in the scratch folder before its first command."""
    if k == 0:
        for s in block.setup:
            code = f"exec(compile({s!r}, {block.where + ' (setup)'!r}, 'exec'), {{}})"
            r = subprocess.run([sys.executable, "-c", code], cwd=scratch, env=_env(),
                               capture_output=True, text=True, timeout=TIMEOUT)
            assert r.returncode == 0, f"{block.where} (setup):\n{r.stderr[-4000:]}"
    r = subprocess.run(["bash", "-c", cmd], cwd=scratch, env=_env(), capture_output=True,
                       text=True, timeout=TIMEOUT)
    assert r.returncode == block.status, \
        f"{block.where}: {cmd}\n{r.stdout[-3000:]}\n{r.stderr[-4000:]}"
