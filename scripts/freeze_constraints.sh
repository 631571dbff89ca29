#!/usr/bin/env bash
# Write constraints.txt, the tested stack, from the versions installed in an environment
# (docs/install.md, "Refreshing the tested stack"):
#
#   bash scripts/freeze_constraints.sh [VENV]     # default: $CANDERE_VENV or .venv
#
# Every installed distribution but the editable candere itself, as `name==version`. torch is
# written without its local label (`torch==2.13.0`, not `2.13.0+cpu`), so the CPU build and a
# CUDA build of that release both satisfy it.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${1:-${CANDERE_VENV:-.venv}}
py="$venv/bin/python"
[[ -x "$py" ]] || { echo "freeze_constraints.sh: no Python at $py" >&2; exit 2; }
version=$("$py" -c 'import platform; print(platform.python_version())')
{
  cat <<HEADER
# The tested stack: the versions the default suite (bash scripts/test.sh) passed with.
# scripts/setup.sh installs with these pins (pip's -c); CANDERE_CONSTRAINTS=none installs what
# the registry serves instead (a cluster's own stack). torch is installed first at the pin
# below; the package is then installed without the torch pin and without torch's own
# requirements, so an environment's own torch build is kept. Python $version, Linux x86-64.
# Written by scripts/freeze_constraints.sh; to refresh: docs/install.md.
HEADER
  "$py" -m pip freeze --exclude-editable | grep -v '^#' | sed -E 's/^(torch==[^+]+)\+.*$/\1/'
} > constraints.txt
echo "constraints.txt: $(grep -vc '^#' constraints.txt) pins from $venv (Python $version)"
