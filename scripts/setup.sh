#!/usr/bin/env bash
# Set up candere on a fresh machine: a virtual environment with torch and the package.
#
#   CANDERE_VENV   where the environment lives (default: .venv in the checkout)
#   CANDERE_TORCH  the torch requirement installed before the package (default: torch==2.13.0;
#                  on the development machines this is a CPU wheel on disk, elsewhere PyPI's
#                  default Linux wheel, the CUDA build). Skipped when the environment already
#                  imports torch, so CANDERE_VENV=<an env with its own torch> keeps that torch.
#   CANDERE_TORCH_INDEX  a pip index for the torch install only, e.g.
#                  https://download.pytorch.org/whl/cpu for the CPU build on any Linux machine
# Re-running is cheap: the package is reinstalled only when pyproject.toml changes. The extras:
# test, cluster (ray[default]), teach (the teaching page) and track (tensorboard, mlflow, wandb
# for --logger: about 40 s and 310 MB more on a fresh environment) and search (optuna, for
# python -m candere.tune search).
# The browser test of the teaching page needs Debian's chromium (/usr/bin/chromium): as root it
# is installed with apt-get when missing (Playwright drives it; `playwright install` cannot
# download browsers here).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${CANDERE_VENV:-.venv}
[[ -x "$venv/bin/python" ]] || python3 -m venv "$venv"
py="$venv/bin/python"
if ! "$py" -c "import torch" 2>/dev/null; then
  "$py" -m pip install -q ${CANDERE_TORCH_INDEX:+--index-url "$CANDERE_TORCH_INDEX"} \
    "${CANDERE_TORCH:-torch==2.13.0}"
fi
stamp="$venv/.candere-installed"
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]]; then
  "$py" -m pip install -q -e ".[test,cluster,teach,track,search]"
  echo "$want" > "$stamp"
fi
if [[ ! -x /usr/bin/chromium && $(id -u) == 0 ]] && command -v apt-get >/dev/null; then
  (apt-get install -y -q chromium >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q chromium >/dev/null; }) \
    || echo "setup.sh: could not install chromium; the browser test will be skipped" >&2
fi
