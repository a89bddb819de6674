#!/usr/bin/env bash
# Set up (if needed) and run the main job on the built-in defaults: the shipped pipeline.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/quadinspect pipeline --out runs/pipeline "$@"
