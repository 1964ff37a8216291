#!/usr/bin/env bash
# The tests: set up if needed, lint, then the whole pytest suite (latency checks included).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check src tests
exec .venv/bin/python -m pytest "$@"
