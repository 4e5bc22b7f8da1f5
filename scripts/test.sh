#!/usr/bin/env bash
# The whole test suite: set up, then pytest (slow system tests included; `-m "not slow"` to skip).
set -euo pipefail
# one BLAS thread per process: the FE and modal solves are small, threads only contend
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
cd "$(dirname "$0")/.."
bash scripts/setup.sh test
exec .venv/bin/python -m pytest "$@"
