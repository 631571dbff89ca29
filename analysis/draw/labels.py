"""Which figures and panels to draw: figure labels as typed, their file names, and the
figures and panels the loaded curves hold. Selects rows only (no matplotlib)."""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from analysis.load.results import select_condition
from tune_configs.figures import FIGURES, Figure, Panel


def figure_filename(label: str) -> str:
    """File stem of a figure: ``"fig:exp1"`` -> ``"fig_exp1"``."""
    return label.replace(":", "_")


def paper_figure_labels() -> list[str]:
    """Labels of every figure (not table) in :data:`tune_configs.figures.FIGURES`."""
    return [label for label, fig in FIGURES.items() if "table" not in fig.tags]


def panel_has_results(panel: Panel, curves: pd.DataFrame) -> bool:
    """Whether ``curves`` (:func:`analysis.scores.curves.aggregate_curves`) holds a curve of
    at least one of ``panel``'s conditions in its metric."""
    if curves.empty:
        return False
    rows = curves[curves["metric"] == panel.metric]
    return any(not select_condition(rows, c).empty for c in panel.conditions())


def panels_with_results(figure: Figure, curves: pd.DataFrame) -> list[Panel]:
    """The panels of ``figure`` that ``curves`` holds (:func:`panel_has_results`), in the
    figure's order; every panel when it holds none (a figure asked for by name is drawn
    whole, its panels saying "no results")."""
    held = [panel for panel in figure.panels if panel_has_results(panel, curves)]
    return held or list(figure.panels)


def labels_with_results(curves: pd.DataFrame) -> list[str]:
    """The figure labels (:func:`paper_figure_labels` order) with at least one condition that
    has a curve in ``curves``: what the results can show."""
    if curves.empty:
        return []
    found = []
    for label in paper_figure_labels():
        if any(panel_has_results(panel, curves) for panel in FIGURES[label].panels):
            found.append(label)
    return found


def resolve_labels(names: Sequence[str]) -> list[str]:
    """Figure labels from names as typed: ``fig:exp1`` or ``fig_exp1``; ``all`` for every
    figure. ``ValueError`` naming the unknown name and listing the known labels."""
    known = paper_figure_labels()
    by_stem = {figure_filename(label): label for label in known}
    out: list[str] = []
    for name in names:
        if name == "all":
            out.extend(known)
            continue
        label = name if name in known else by_stem.get(name)
        if label is None:
            raise ValueError(f"unknown figure label {name!r}; known: all, {', '.join(known)}")
        out.append(label)
    return list(dict.fromkeys(out))
