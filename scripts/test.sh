#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the default test suite; extra arguments go to pytest
# (e.g. `-m slow` for the statistical learning tests).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec "${CANDERE_VENV:-.venv}/bin/python" -m pytest -q "$@"
