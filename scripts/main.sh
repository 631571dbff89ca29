#!/usr/bin/env bash
# Set up (scripts/setup.sh), run the main job, and show its result:
#   one grid of the paper on an embedded local Ray, then its figure from the stored results.
#
#   GRID     the grid to run (default fig:exp1; `python -m candere.tune list` shows all)
#   PRESET   smoke | local | paper (default local: fig:exp1 is 0.22 CPU-hours by the cost model)
#   STORAGE  where results go (default ./results); rerunning resumes an interrupted grid
#   OUT      where the figures, table and report go (default ./figures)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
py="${CANDERE_VENV:-.venv}/bin/python"
grid=${GRID:-fig:exp1}
preset=${PRESET:-local}
storage=${STORAGE:-results}
"$py" -m candere.tune "$grid" --preset "$preset" --storage "$storage"
experiment="$storage/${grid//:/_}-$preset"
figures="${OUT:-figures}/${grid//:/_}-$preset"
# A figure's grid draws that figure only; other grids draw what their results hold.
labels=()
case "$grid" in fig:*|fig_*) labels=(--labels "$grid") ;; esac
"$py" -m analysis "$experiment" --out "$figures" ${labels[@]+"${labels[@]}"}
echo
case "$grid" in
  fig:*|fig_*) echo "figure: $figures/${grid//:/_}.png" ;;
  *) echo "figures: $figures/" ;;
esac
echo "report: $figures/report.md"
