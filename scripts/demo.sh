#!/usr/bin/env bash
# The main job: set up if needed, then run the classical baselines on all six conditions
# (until the loopback demo lands, this is the project's headline run). Extra arguments go to
# `crl2rt baselines`, e.g. `bash scripts/demo.sh --seconds 30 --json`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/crl2rt baselines --plot runs/baselines.png "$@"
