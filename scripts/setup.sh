#!/usr/bin/env bash
# Set-up shared by the README's commands: virtual environment, the package, built FMUs.
#   bash scripts/setup.sh        the package and what it runs on (the main job)
#   bash scripts/setup.sh test   the same with the test tools (pytest, pycba, libcosimpy, ...)
# Idempotent: re-running skips what is already done (pip install only when pyproject changes,
# FMU builds only when their sources change).
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
  echo "setup: Python >= 3.11 is needed ($PYTHON is $("$PYTHON" --version 2>&1))" >&2
  exit 2
fi
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
digest=$(sha256sum pyproject.toml | cut -c1-16)
with_tests=".venv/.installed-test-$digest"
if [ "${1:-}" = test ]; then
  spec=".[test]" stamp="$with_tests"
else
  spec="." stamp=".venv/.installed-$digest"
fi
if [ ! -f "$stamp" ] && [ ! -f "$with_tests" ]; then
  # uv (from PyPI) installs the same packages as pip, in parallel (README, "Dependencies and
  # why"); pip does it if uv cannot be had. Both compile the packages' bytecode at install:
  # where PYTHONDONTWRITEBYTECODE is set, every process would otherwise compile pandas,
  # scipy and matplotlib from source again (seconds per process)
  if .venv/bin/python -m pip install --quiet uv; then
    .venv/bin/python -m uv pip install --quiet --compile-bytecode --python .venv/bin/python -e "$spec"
  else
    .venv/bin/python -m pip install --quiet -e "$spec"
  fi
  touch "$stamp"
fi
.venv/bin/vbi build
