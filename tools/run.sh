#!/usr/bin/env bash
# Run a case on 2 ranks (default: the main case, runs/heinrich1992.toml if present, else the dam break),
# setting the environment up first. Usage: tools/run.sh [CASE.toml] [options for python -m isph_mpi]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/tools/setup.sh"
CASE="${1:-}"
if [[ -z "$CASE" || "$CASE" == -* ]]; then
    if [[ -f "$ROOT/runs/heinrich1992.toml" ]]; then CASE="$ROOT/runs/heinrich1992.toml"; else CASE="$ROOT/runs/dambreak.toml"; fi
else
    shift
fi
MPIRUN="$(command -v mpirun.mpich || command -v mpirun)"
exec "$MPIRUN" -n "${ISPH_RANKS:-2}" "$ROOT/.venv/bin/python" -m isph_mpi "$CASE" "$@"
