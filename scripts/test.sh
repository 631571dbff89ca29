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
# The tests run in CANDERE_TEST_WORKERS pytest-xdist worker processes (default 3), integration
# tests first (tests/conftest.py) and balanced by work stealing: on 2 idle cores the default
# suite took 327 s of pytest with 3 workers, 436 s with 2 (docs/performance.md; the Ray tests
# wait on trials and start-ups, so a third worker fills the cores); CANDERE_TEST_WORKERS=1 runs
# them in one process.
# e.g. `bash scripts/test.sh --quick -x tests/test_noise.py`.
set -euo pipefail
cd "$(dirname "$0")/.."
args=()
quick=0
for arg in "$@"; do
  if [[ "$arg" == --quick ]]; then quick=1; else args+=("$arg"); fi
done
workers=${CANDERE_TEST_WORKERS:-3}
if ! [[ "$workers" =~ ^[1-9][0-9]*$ ]]; then
  echo "test.sh: CANDERE_TEST_WORKERS=$workers: expected a whole number of worker processes >= 1" >&2
  exit 2
fi
bash scripts/setup.sh
parallel=()
(( workers > 1 )) && parallel=(-n "$workers" --dist worksteal)
if (( quick )); then
  exec "${CANDERE_VENV:-.venv}/bin/python" -m pytest -q ${parallel[@]+"${parallel[@]}"} \
    -m "not slow and not integration" ${args[@]+"${args[@]}"}
fi
exec "${CANDERE_VENV:-.venv}/bin/python" -m pytest -q ${parallel[@]+"${parallel[@]}"} ${args[@]+"${args[@]}"}
