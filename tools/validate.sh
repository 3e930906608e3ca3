#!/usr/bin/env bash
# Write the validation report docs/validation.md (sets the environment up first).
# Usage: tools/validate.sh [--quick|--full] [--out DIR] [--only ITEM ...]   (python -m isph_mpi validate --help)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/tools/setup.sh"
cd "$ROOT"
exec "$ROOT/.venv/bin/python" -m isph_mpi validate "$@"
