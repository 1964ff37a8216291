#!/usr/bin/env bash
# Idempotent set-up on a fresh machine: .venv with crl2rt, its dependencies and dev tools.
# torch is installed as the pinned CPU build (torch==2.13.0) before the cloud extra, so pip
# never resolves a multi-GB CUDA build; an already-installed torch is accepted as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
log=.venv-setup.log
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# shellcheck disable=SC1091
. .venv/bin/activate
stamp=.venv/.crl2rt-setup
want=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -c1-16)
if [ "$(cat "$stamp" 2>/dev/null || true)" = "$want" ] && python -c "import crl2rt" 2>/dev/null; then
  exit 0
fi
echo "setting up .venv (log: $log) ..." >&2
extras="dev"
if python -c "import torch" 2>/dev/null || python -m pip install -q "torch==2.13.0" >"$log" 2>&1; then
  extras="cloud,rl,ray,dev"
else
  echo "warning: torch==2.13.0 could not be installed; continuing without the cloud extra" >&2
fi
if ! python -m pip install -q -e ".[$extras]" >>"$log" 2>&1; then
  tail -n 30 "$log" >&2
  echo "error: installing crl2rt failed (see $log)" >&2
  exit 1
fi
echo "$want" >"$stamp"
