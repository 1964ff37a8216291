#!/usr/bin/env bash
# Idempotent set-up on a fresh machine: .venv with crl2rt, its dependencies and the extras in
# CRL2RT_EXTRAS (default cloud,dev: torch and lion-pytorch for the learner, pytest and ruff).
# More for the paper's full matrix: CRL2RT_EXTRAS=cloud,rl,ray,dev bash scripts/setup.sh
# (rl: stable-baselines3 for the TD3/SAC cells; ray: `crl2rt experiment --ray`; about 1.1 GB).
# torch is installed as the pinned CPU build (torch==2.13.0) before an extra that needs it
# (cloud, rl), so pip never resolves a multi-GB CUDA build; an installed torch is kept as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
log=.venv-setup.log
norm() { tr ',' '\n' | { grep -v -x -e '' "$@" || true; } | sort -u | paste -sd, -; }  # sorted, unique
extras=$(echo "${CRL2RT_EXTRAS:-cloud,dev}" | norm)
for e in ${extras//,/ }; do
  case $e in cloud|rl|ray|dev) ;; *) echo "error: CRL2RT_EXTRAS: unknown extra '$e'; valid: cloud, rl, ray, dev" >&2; exit 2 ;; esac
done
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# shellcheck disable=SC1091
. .venv/bin/activate
stamp=.venv/.crl2rt-setup  # "<hash of pyproject.toml and this script> <extras installed>"
want=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -c1-16)
read -r had_hash had_extras 2>/dev/null <"$stamp" || true
if [ "${had_hash:-}" = "$want" ]; then
  missing=""
  for e in ${extras//,/ }; do
    case ",${had_extras:-}," in *",$e,"*) ;; *) missing="$missing $e" ;; esac
  done
  if [ -z "$missing" ] && python -c "import crl2rt" 2>/dev/null; then
    exit 0
  fi
  extras=$(echo "${had_extras:-},$extras" | norm)  # keep what was installed: the stamp stays true
fi
echo "setting up .venv with crl2rt[$extras] (log: $log) ..." >&2
: >"$log"
case ",$extras," in
  *,cloud,*|*,rl,*)
    if ! python -c "import torch" 2>/dev/null && ! python -m pip install -q "torch==2.13.0" >>"$log" 2>&1; then
      echo "warning: torch==2.13.0 could not be installed; continuing without the cloud and rl extras" >&2
      extras=$(echo "$extras" | norm -e cloud -e rl)
    fi ;;
esac
if ! python -m pip install -q -e ".${extras:+[$extras]}" >>"$log" 2>&1; then
  tail -n 30 "$log" >&2
  echo "error: installing crl2rt failed (see $log)" >&2
  exit 1
fi
echo "$want $extras" >"$stamp"
