#!/usr/bin/env bash
# Run the test suite: sets up the environment if needed (tools/setup.sh), then
#   1. the MPI session on 2 ranks:   mpirun -n 2 python -m pytest tests
#   2. the serial-only tests (command line, subprocesses) on 1 rank: python -m pytest -m serial tests
# Extra arguments go to both pytest calls (e.g. -k hydrostatic).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/tools/setup.sh"
PY="$ROOT/.venv/bin/python"
cd "$ROOT"
export PYTHONDONTWRITEBYTECODE=1 OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1
NP="${ISPH_TEST_RANKS:-2}"
MPIRUN="$(command -v mpirun.mpich || command -v mpirun)"  # the MPICH the wheels were built with
echo "[test] MPI session on $NP ranks"
timeout 3000 "$MPIRUN" -n "$NP" "$PY" -m pytest -p no:cacheprovider -q -m "not serial" tests "$@"
echo "[test] serial session (command line)"
timeout 1200 "$PY" -m pytest -p no:cacheprovider -q -m serial tests "$@"
echo "[test] all passed"
