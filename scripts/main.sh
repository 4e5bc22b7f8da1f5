#!/usr/bin/env bash
# The main job: set up, then the quick service-year impact-factor study (years 1, 4, 7, 10;
# alpha 0; median traffic rho = 0.15; two traffic seeds on one road; EDWL path), ending with
# results/quick/report.html. The README gives the measured wall time; most of it builds the
# EDWL database once (build/edwl/, reused by later runs). Extra arguments go to `vbi study`.
set -euo pipefail
# one BLAS thread per process: the FE and modal solves are small, threads only contend
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/vbi study --quick "$@"
