#!/usr/bin/env bash
# Set up (idempotent) and run brdfgen's default test suite.  Extra arguments go to pytest,
# e.g. `bash scripts/test.sh -m slow` for the long stress runs.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup.sh"
cd "$root"
export VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow PYVISTA_OFF_SCREEN=true
exec "$root/.venv/bin/python" -m pytest -q --durations=25 "$@"
