#!/usr/bin/env bash
# The main job: set up, then the paper's table 5 (`vbi study --quick`: service years 1-20,
# traffic growth alpha 0, 3, 5 %, median traffic rho = 0.15, three replicates each with its own
# road and traffic, 40 s of traffic per case on the fleet path), ending with
# results/quick/report.html and results/quick/tables/table5.csv. The README gives its wall
# time. Finished cases are reused by a later run. Extra arguments go to `vbi study`.
set -euo pipefail
# one BLAS thread per process: the FE and modal solves are small, threads only contend
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/vbi study --quick "$@"
