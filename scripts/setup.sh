#!/usr/bin/env bash
# Set up candere on a fresh machine: a virtual environment with torch and the package, at the
# versions of the tested stack (constraints.txt).
#
#   CANDERE_VENV   where the environment lives (default: .venv in the checkout)
#   CANDERE_CONSTRAINTS  the pip constraints file of the install (default: constraints.txt, the
#                  versions the default suite passed with); `none` installs whatever versions
#                  the registry serves within pyproject.toml's ranges (a cluster's own stack)
#   CANDERE_TORCH  the torch requirement installed before the package (default: constraints.txt's
#                  torch pin, torch==2.13.0; on the development machines this is a CPU wheel on
#                  disk, elsewhere PyPI's default Linux wheel, the CUDA build). Skipped when the
#                  environment already imports torch, so CANDERE_VENV=<an env with its own torch>
#                  keeps that torch. The default torch is installed with the constraints (its
#                  requirements pinned too); a torch named here, or from CANDERE_TORCH_INDEX,
#                  with the requirements it asks for.
#   CANDERE_TORCH_INDEX  a pip index for the torch install only, e.g.
#                  https://download.pytorch.org/whl/cpu for the CPU build on any Linux machine
# The package is installed with the constraints minus torch and torch's own requirements
# (scripts/package_constraints.py), so pip never replaces the environment's torch.
# Re-running is cheap: the package is reinstalled only when pyproject.toml, the constraints or
# CANDERE_CONSTRAINTS change. The extras:
# test, cluster (ray[default]), teach (the teaching page) and track (tensorboard, mlflow, wandb
# for --logger: about 40 s and 310 MB more on a fresh environment) and search (optuna, for
# python -m candere.tune search) and bench (pyinstrument, for bench/bench_whole_trial.py --profile).
# The browser test of the teaching page needs Debian's chromium (/usr/bin/chromium): as root it
# is installed with apt-get when missing (Playwright drives it; `playwright install` cannot
# download browsers here).
set -euo pipefail
constraints=${CANDERE_CONSTRAINTS:-}
# A constraints file given relative to where the command runs; the default is the checkout's.
[[ -n "$constraints" && "$constraints" != none && "$constraints" != /* ]] && constraints="$PWD/$constraints"
cd "$(dirname "$0")/.."
venv=${CANDERE_VENV:-.venv}
constraints=${constraints:-constraints.txt}
if [[ "$constraints" != none && ! -f "$constraints" ]]; then
  echo "setup.sh: CANDERE_CONSTRAINTS=$constraints is not a file; give a pip constraints file," \
    "or none for the registry's versions" >&2
  exit 2
fi
default_torch=$(grep -m1 -i '^torch==' constraints.txt)
[[ -x "$venv/bin/python" ]] || python3 -m venv "$venv"
py="$venv/bin/python"
if ! "$py" -c "import torch" 2>/dev/null; then
  pins=()
  if [[ "$constraints" != none && -z "${CANDERE_TORCH:-}${CANDERE_TORCH_INDEX:-}" ]]; then
    pins=(-c "$constraints")
  fi
  "$py" -m pip install -q ${CANDERE_TORCH_INDEX:+--index-url "$CANDERE_TORCH_INDEX"} \
    "${CANDERE_TORCH:-$default_torch}" ${pins[@]+"${pins[@]}"}
fi
stamp="$venv/.candere-installed"
want=$(cat pyproject.toml <([[ "$constraints" == none ]] && echo none || cat "$constraints") \
  | sha256sum | cut -d' ' -f1)
if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]]; then
  pins=()
  if [[ "$constraints" != none ]]; then
    "$py" scripts/package_constraints.py "$constraints" "$venv/.candere-constraints.txt"
    pins=(-c "$venv/.candere-constraints.txt")
  fi
  "$py" -m pip install -q -e ".[test,cluster,teach,track,search,bench]" ${pins[@]+"${pins[@]}"}
  echo "$want" > "$stamp"
fi
if [[ ! -x /usr/bin/chromium && $(id -u) == 0 ]] && command -v apt-get >/dev/null; then
  (apt-get install -y -q chromium >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q chromium >/dev/null; }) \
    || echo "setup.sh: could not install chromium; the browser test will be skipped" >&2
fi
