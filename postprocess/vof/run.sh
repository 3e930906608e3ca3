#!/bin/bash
# Make, run and analyse one VOF reference case, serially (one process, no decomposePar).
#
#   postprocess/vof/run.sh CASE CASE_DIR SIZE_OPTION [make_case.py options]
#   postprocess/vof/run.sh column_1x2m /work/vof_runs/column_2cm --cell-m 0.02
#   postprocess/vof/run.sh buchner /work/vof_runs/buchner_H60 --cells-per-H 60
#
# Writes the case with make_case.py, then blockMesh, setFields and interFoam (logs in the case
# folder: log.blockMesh, log.setFields, log.interFoam), then analyse.py into postprocess/vof/data.
# Needs OpenFOAM v1912 (Debian's openfoam: /usr/share/openfoam/etc/bashrc). Set ANALYSE=0 to skip
# the analysis, PYTHON to choose the Python (default: the repository's .venv).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
py="${PYTHON:-$root/.venv/bin/python}"
[ $# -ge 3 ] || { sed -n '2,12p' "$0"; exit 2; }
case_name="$1"; dir="$2"; shift 2
"$py" "$here/make_case.py" "$case_name" "$dir" "$@"
set +u
# shellcheck disable=SC1091
source /usr/share/openfoam/etc/bashrc >/dev/null 2>&1 || true
set -u
cd "$dir"
blockMesh > log.blockMesh 2>&1
setFields > log.setFields 2>&1
start=$(date +%s)
interFoam > log.interFoam 2>&1
echo "interFoam: $(( $(date +%s) - start )) s wall" | tee log.wallclock
if [ "${ANALYSE:-1}" != 0 ]; then
    "$py" "$here/analyse.py" "$dir"
fi
