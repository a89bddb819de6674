#!/usr/bin/env bash
# Set up (if needed) and run the fast test suite; pass extra pytest arguments through.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python -m pytest "$@"
