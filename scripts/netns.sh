#!/usr/bin/env bash
# Three hosts for real on one machine: plant, edge and cloud each in its own network namespace,
# veth links between them, HMAC on, loss and delay on every link (tc netem where the kernel has
# it, else the roles' own fault injection: the report says which). Needs root and iproute2.
# Usage: bash scripts/netns.sh [LOSS,DELAY_MS] [extra crl2rt demo arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# shellcheck disable=SC1091
. .venv/bin/activate
netem=${1:-0.05,1}
shift || true
exec crl2rt demo --netns --netem "$netem" "$@"
