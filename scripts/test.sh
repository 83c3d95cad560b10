#!/usr/bin/env bash
# Set up a virtual environment in .venv (if needed), install the package with its development
# tools, check lint and formatting, and run the test suite. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[dev]"
# the CFF 1.2.0 schema that tests/test_packaging.py validates CITATION.cff against (cffconvert's
# own dependency pins, jsonschema < 4, conflict with Ray's: its files only)
.venv/bin/python -m pip install --quiet --no-deps "cffconvert==2.0.0"
.venv/bin/ruff check src tests benchmarks examples scripts
.venv/bin/ruff format --check src tests benchmarks examples scripts
# one pytest worker per core (pytest-xdist; each worker builds the session fixtures it needs):
# RC_TEST_WORKERS=0 runs them in this process
.venv/bin/python -m pytest -n "${RC_TEST_WORKERS:-auto}" --dist worksteal --durations=25 "$@"
