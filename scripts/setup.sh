#!/usr/bin/env bash
# Set up brdfgen on a fresh Debian machine with Python >= 3.11: Debian packages that headless
# pyvista needs (EGL), a local virtual environment in .venv, the package and its pinned
# dependencies. Idempotent: a second run with nothing changed takes about a second.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
venv="$root/.venv"
py=${PYTHON:-python3}

# 1. Debian packages for off-screen rendering through EGL, and glslang-tools, whose
# glslangValidator compiles the GLSL/HLSL LUT headers in tests/test_io_header.py (the test
# skips without it). Only when missing.
debs="libegl1 libegl-mesa0 libgl1-mesa-dri glslang-tools"
missing=""
for d in $debs; do
  dpkg-query -W -f='${Status}' "$d" 2>/dev/null | grep -q "install ok installed" || missing="$missing $d"
done
if [ -n "$missing" ]; then
  echo "setup: installing Debian packages:$missing"
  sudo_cmd=""; [ "$(id -u)" = 0 ] || sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends $missing
fi

# 2. The virtual environment and the package (uv: seconds instead of ~40 s with pip).
stamp="$venv/.brdfgen-setup-stamp"
want=$(cat pyproject.toml | sha256sum | cut -c1-16)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$venv/bin/brdfgen" ]; then
  exit 0
fi
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating $venv"
  "$py" -m venv "$venv"
fi
if [ ! -x "$venv/bin/uv" ]; then
  "$venv/bin/python" -m pip install -q --disable-pip-version-check uv==0.13.8
fi
echo "setup: installing brdfgen and its dependencies"
# --compile-bytecode: the environment sets PYTHONDONTWRITEBYTECODE=1, without it every import
# of colour-science recompiles from source (4.3 s instead of 1 s, docs/platform.md §3).
"$venv/bin/uv" pip install -q -p "$venv/bin/python" --compile-bytecode -e ".[test]"
echo "$want" > "$stamp"
