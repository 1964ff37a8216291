#!/usr/bin/env bash
# The main job: set up if needed, then the loopback demo: crl2rt-plant, crl2rt-edge and
# crl2rt-cloud as three processes on 127.0.0.1, the actor learning online while the loop runs.
# Extra arguments go to `crl2rt demo`, e.g. `bash scripts/demo.sh --steps 60000 --json`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/crl2rt demo "$@"
