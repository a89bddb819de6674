#!/usr/bin/env bash
# Idempotent set-up on a fresh machine: a virtual environment in .venv with the CPU build of torch
# installed first (so no dependency can pull a CUDA build), then the package and its dev tools.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.quadinspect-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/pip install --quiet --upgrade pip >/dev/null
  .venv/bin/pip install --quiet "torch==2.13.0"
  .venv/bin/pip install --quiet -e ".[dev]"
  touch "$stamp"
fi
# Headless OpenGL for `quadinspect play` (MuJoCo's offscreen renderer through Mesa's EGL; no GPU needed).
# Skipped when the packages are present; without them only the rendering tests skip.
gl_pkgs="libegl1 libegl-mesa0 libgl1-mesa-dri"
if command -v dpkg >/dev/null 2>&1 && ! dpkg -s $gl_pkgs >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $gl_pkgs >/dev/null; } \
      || echo "warning: could not install $gl_pkgs; 'quadinspect play' will not render" >&2
  else
    echo "note: install $gl_pkgs (Debian, as root) for 'quadinspect play'" >&2
  fi
fi
