#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run a tier of the test suite; other arguments go to pytest.
#
#   bash scripts/test.sh            the default suite (what .ci/run calls): every test not
#                                   marked slow
#   bash scripts/test.sh --quick    the unit and bad-input tests: no Ray trial, learning run,
#                                   subprocess of the package or browser (tests marked
#                                   integration are left out)
#   bash scripts/test.sh -m slow    the statistical and long learning tests
#
# e.g. `bash scripts/test.sh --quick -x tests/test_noise.py`.
set -euo pipefail
cd "$(dirname "$0")/.."
args=()
quick=0
for arg in "$@"; do
  if [[ "$arg" == --quick ]]; then quick=1; else args+=("$arg"); fi
done
bash scripts/setup.sh
if (( quick )); then
  exec "${CANDERE_VENV:-.venv}/bin/python" -m pytest -q -m "not slow and not integration" ${args[@]+"${args[@]}"}
fi
exec "${CANDERE_VENV:-.venv}/bin/python" -m pytest -q ${args[@]+"${args[@]}"}
