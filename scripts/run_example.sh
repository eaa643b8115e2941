#!/usr/bin/env bash
# Set up (idempotent) and run brdfgen's main job on the shipped example scene.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup.sh"
cd "$root"
export VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow PYVISTA_OFF_SCREEN=true
"$root/.venv/bin/brdfgen" devices
exec "$root/.venv/bin/brdfgen" eval examples/scene.toml --material brushed_gold \
  --theta-i 30 --phi-i 0 --theta-o 0 15 30 45 60 75 89 --phi-o 180 "$@"
