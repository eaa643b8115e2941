#!/usr/bin/env bash
# Set up (idempotent) and run brdfgen's main job: bake the shipped example scene
# (examples/scene.toml -> examples/out/, manifest examples/scene.manifest.json), then show
# what was written.  A second run skips every output that is already up to date.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup.sh"
cd "$root"
export VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow PYVISTA_OFF_SCREEN=true
"$root/.venv/bin/brdfgen" devices
"$root/.venv/bin/brdfgen" bake examples/scene.toml "$@"
"$root/.venv/bin/brdfgen" verify examples/scene.manifest.json
