#!/usr/bin/env bash
# Reproduce the paper's tables and figures: `crl2rt experiment` with a preset (default paper:
# 450 000 steps per cell, about an hour on 2 cores; `quick` about 15 minutes). Finished cells
# are kept, so an interrupted run picks up where it stopped. Extra arguments pass through,
# e.g. `bash scripts/reproduce.sh quick --seeds 0,1` or `bash scripts/reproduce.sh paper --ray auto`.
# The matrix's TD3/SAC cells need the rl extra (stable-baselines3), --ray the ray extra: set-up
# installs them here (CRL2RT_EXTRAS overrides the choice).
set -euo pipefail
cd "$(dirname "$0")/.."
extras=cloud,rl,dev
for arg in "$@"; do
  if [ "$arg" = --ray ]; then extras=$extras,ray; fi
done
CRL2RT_EXTRAS=${CRL2RT_EXTRAS:-$extras} bash scripts/setup.sh
# shellcheck disable=SC1091
. .venv/bin/activate
preset=${1:-paper}
shift || true
exec crl2rt experiment --preset "$preset" --out "runs/experiment-$preset" "$@"
