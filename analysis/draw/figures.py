"""The paper's figures from aggregated curves, one entry point per LaTeX label.

Every figure is drawn from its definition in :data:`tune_configs.figures.FIGURES`: each
:class:`~tune_configs.figures.Panel` becomes one axis whose curves are the rows of the curve
frame (:func:`analysis.scores.curves.aggregate_curves`) matching ``panel.conditions()``; x is
environment steps, y is ``panel.metric``, hue is ``panel.hue``. Lines are the across-seed
mean (or IQM) and the shaded band its 95% bootstrap CI.

Colours are colour-blind-safe and fixed: every algorithm has the same distinct hue in every
figure (:data:`ALGORITHM_COLORS`, seaborn's ``colorblind`` palette); ordered conditions (noise,
budget, pretraining size) take an ordered palette (:data:`ORDERED_CMAP`, dark blue to orange:
hue and lightness both change) and a marker, both indexed by the value's place among every
value that hue takes in :data:`tune_configs.figures.FIGURES`, so 20 % noise has one colour and
one marker in every figure.

Return axes span the domain's return range (:func:`return_range`: 0 to the maximum where the
domain has one, CartPole 1000 and DoorKey 1; LunarLander's success line at 200 is drawn and
kept in view) unless ``y_range="data"``. A curve of one seed has no band and says so in the
legend; curves that coincide exactly are named on the panel; ``note`` (e.g. for smoke runs) is
written across the figure. Plot functions take data and return ``(fig, axes)``; they compute
nothing beyond selecting rows.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure as MplFigure
from matplotlib.ticker import FuncFormatter

from analysis.draw.labels import figure_filename, panels_with_results, paper_figure_labels
from analysis.load.results import select_condition
from candere.algorithms import ALGORITHM_COLORS
from tune_configs.figures import (
    ALGORITHM_LABELS,
    FIGURES,
    PURE_RATIO,
    RETURN,
    Figure,
    Panel,
)

ALGORITHM_LINESTYLES: dict[str, str | tuple] = {
    "deep_coach": "--", "deep_coach_preload": "-.", "deep_tamer": "--",
    "deep_tamer_preload": "-.", "classifier_policy": (0, (1, 1)), "behaviour_cloning": (0, (1, 1)),
}
"""Baselines are dashed (a second cue besides colour), the references without feedback densely
dotted; CANDERE variants and the other learners solid."""

METRIC_LABELS = {RETURN: "Evaluation return", PURE_RATIO: "Pure ratio"}
HUE_NAMES = {"algorithm": "Algorithm", "noise": "Noise", "budget": "Budget",
             "pretrain_size": "Pretrain size"}


def hue_label(hue: str, value: str | float | None) -> str:
    """Legend text of one hue value: paper names for algorithms, ``"30%"`` for noise rates,
    ``"unlimited"`` for a ``None`` budget."""
    if hue == "algorithm":
        return ALGORITHM_LABELS.get(value, str(value))
    if hue in ("noise", "pretrain_noise"):
        return f"{value:.0%}"
    if hue == "budget":
        return "unlimited" if value is None else f"{value:g}"
    return str(value)


ORDERED_CMAP = "plasma"
"""The ordered palette: matplotlib's ``plasma`` between :data:`ORDERED_SPAN` (dark blue,
purple, magenta, salmon, orange), perceptually ordered and with a change of hue between
neighbours, unlike ``viridis`` whose low end (0 / 10 / 20 %) is three similar dark blues."""
ORDERED_SPAN = (0.0, 0.82)
"""The part of :data:`ORDERED_CMAP` used (its pale yellow end is hard to see on white)."""
ORDERED_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
"""A second cue besides colour for ordered conditions: one marker per value, by its place in
:func:`ordered_values` (so also fixed across figures)."""


def _order_key(value) -> tuple:
    return (1, 0.0) if value is None else (0, float(value))


def ordered_values(hue: str) -> list:
    """Every value the ordered condition ``hue`` takes in any panel of
    :data:`tune_configs.figures.FIGURES`, ascending (an unlimited ``None`` budget last)."""
    values = {v for figure in FIGURES.values() for panel in figure.panels if panel.hue == hue
              for v in panel.hue_values}
    return sorted(values, key=_order_key)


def ordered_color(hue: str, value: float | None) -> tuple:
    """The colour of ``value`` of the ordered condition ``hue``: the same in every figure."""
    import matplotlib

    values = ordered_values(hue)
    if value not in values:
        values = sorted([*values, value], key=_order_key)
    low, high = ORDERED_SPAN
    position = values.index(value) / max(1, len(values) - 1)
    return tuple(matplotlib.colormaps[ORDERED_CMAP](low + (high - low) * position))


def ordered_marker(hue: str, value: float | None) -> str:
    """The marker of ``value`` of the ordered condition ``hue`` (same in every figure)."""
    values = ordered_values(hue)
    index = values.index(value) if value in values else len(values)
    return ORDERED_MARKERS[index % len(ORDERED_MARKERS)]


def hue_colors(panel: Panel) -> list:
    """Colours of the panel's curves, in ``panel.hue_values`` order."""
    if panel.hue == "algorithm":
        return [ALGORITHM_COLORS.get(v, (0.3, 0.3, 0.3)) for v in panel.hue_values]
    return [ordered_color(panel.hue, v) for v in panel.hue_values]


def return_range(domain: str | None) -> tuple[float | None, float | None, float | None]:
    """``(low, high, success)`` of the return axis of ``domain``: 0 to the domain's maximum
    return where it has one (CartPole 1000, DoorKey 1); for a domain without one (Lunar
    Lander) no bounds but its success return (200), which the axis keeps in view."""
    from candere.environments.domains import domain_names, get_domain

    if domain not in domain_names():
        return None, None, None
    spec = get_domain(domain)
    if spec.max_return is not None:
        return 0.0, float(spec.max_return), spec.success_return
    return None, None, spec.success_return


def _steps_text(value: float, _position: int) -> str:
    """Tick text for environment steps: 500, 5k, 1.5M."""
    if abs(value) >= 1e6:
        return f"{value / 1e6:g}M"
    if abs(value) >= 1e3:
        return f"{value / 1e3:g}k"
    return f"{value:g}"


def plot_panel(ax: Axes, panel: Panel, curves: pd.DataFrame, stat: str = "mean",
               y_range: str = "domain") -> int:
    """Draw one panel on ``ax`` from the curve frame; returns the number of curves drawn.

    ``curves``: rows of :func:`analysis.scores.curves.aggregate_curves`. Conditions without rows
    appear in the legend as "no results"; an entirely empty panel is annotated. A curve of
    one seed is labelled "n = 1: no band"; curves that coincide are named on the panel.
    ``y_range``: ``"domain"`` (return panels span :func:`return_range`) or ``"data"``
    (matplotlib's autoscaling).
    """
    if y_range not in ("domain", "data"):
        raise ValueError(f"y_range must be 'domain' or 'data', got {y_range!r}")
    rows = curves[curves["metric"] == panel.metric] if len(curves) else curves
    drawn = 0
    series: dict[tuple, list[str]] = {}
    for condition, value, color in zip(panel.conditions(), panel.hue_values, hue_colors(panel),
                                       strict=True):
        name = hue_label(panel.hue, value)
        data = select_condition(rows, condition).sort_values("step") if len(rows) else rows
        if data.empty:
            ax.plot([], [], color=color, linestyle=":", label=f"{name}: no results")
            continue
        seeds = int(data["n_seeds"].max())
        style = ALGORITHM_LINESTYLES.get(value, "-") if panel.hue == "algorithm" else "-"
        label = f"{name} (n = 1: no band)" if seeds < 2 else f"{name} (n={seeds})"
        marks = {} if panel.hue == "algorithm" else {
            "marker": ordered_marker(panel.hue, value), "markersize": 3.5,
            "markevery": max(1, len(data) // 8)}
        ax.plot(data["step"], data[stat], color=color, linewidth=1.6, linestyle=style,
                label=label, **marks)
        low, high = data[f"{stat}_low"], data[f"{stat}_high"]
        if np.isfinite(low).any():
            ax.fill_between(data["step"], low, high, color=color, alpha=0.2, linewidth=0)
        key = tuple(zip(data["step"].tolist(), np.round(data[stat].to_numpy(float), 9).tolist(),
                        strict=True))
        series.setdefault(key, []).append(name)
        drawn += 1
    if drawn == 0:
        ax.text(0.5, 0.5, "no results", transform=ax.transAxes, ha="center", va="center",
                fontsize=14, color="0.45")
        ax.set_xticks([])
        ax.set_yticks([])
    same = [names for names in series.values() if len(names) > 1]
    if same:
        text = "; ".join(f"{', '.join(names)}: identical curves (drawn on top of each other)"
                         for names in same)
        ax.text(0.02, 0.97, "\n".join(textwrap.wrap(text, 48)), transform=ax.transAxes,
                ha="left", va="top", fontsize=7.5, color="0.2",
                bbox={"facecolor": "white", "edgecolor": "0.7", "alpha": 0.85})
    ax.set_title("\n".join(textwrap.wrap(panel.title, 50)), fontsize=10)
    ax.set_xlabel("Environment steps")
    ax.set_ylabel(METRIC_LABELS.get(panel.metric, panel.metric))
    if panel.metric == PURE_RATIO and drawn:
        ax.set_ylim(max(0.0, min(0.5, ax.get_ylim()[0])), 1.01)
    if panel.metric == RETURN and drawn and y_range == "domain":
        _domain_ylim(ax, panel.fixed.get("domain"))
    ax.grid(True, alpha=0.3)
    ax.xaxis.set_major_formatter(FuncFormatter(_steps_text))
    ax.legend(title=legend_title(panel.hue, stat), fontsize=7, title_fontsize=8,
              loc="best", framealpha=0.8)
    return drawn


def legend_title(hue: str, stat: str = "mean") -> str:
    """A panel's legend title, naming the statistic drawn (each entry names its ``n``):
    ``"Algorithm: mean of n seeds, 95% CI band"`` (``stat`` ``"mean"`` or ``"iqm"``)."""
    if stat not in ("mean", "iqm"):
        raise ValueError(f"stat must be 'mean' or 'iqm', got {stat!r}")
    what = "mean" if stat == "mean" else "IQM"
    return f"{HUE_NAMES.get(hue, hue)}: {what} of n seeds, 95% CI band"


def _domain_ylim(ax: Axes, domain: str | None) -> None:
    """Span the domain's return range (:func:`return_range`); draw its success line."""
    low, high, success = return_range(domain)
    if high is not None:
        margin = 0.03 * (high - low)
        ax.set_ylim(low - margin, high + margin)
    if success is not None:
        ax.axhline(success, color="0.35", linewidth=0.9, linestyle=(0, (4, 3)), zorder=0.5)
        ax.annotate(f"success {success:g}", xy=(1.0, success), xycoords=("axes fraction", "data"),
                    xytext=(-3, 3), textcoords="offset points", ha="right", va="bottom",
                    fontsize=7, color="0.35")
        if high is None:
            bottom, top = ax.get_ylim()
            ax.set_ylim(min(bottom, success), max(top, success + 0.08 * abs(top - bottom)))


def plot_figure(figure: Figure, curves: pd.DataFrame, stat: str = "mean",
                max_columns: int = 3, y_range: str = "domain",
                note: str | None = None,
                panels: Sequence[Panel] | None = None) -> tuple[MplFigure, np.ndarray]:
    """Draw ``panels`` of ``figure`` (a :class:`~tune_configs.figures.Figure`; default: every
    panel; :func:`analysis.draw.labels.panels_with_results` chooses those the curves hold).

    Returns ``(fig, axes)`` with ``axes`` a flat array of one axis per panel drawn.
    ``stat``: ``"mean"`` or ``"iqm"`` (the line; the band is its 95% CI). ``y_range``: see
    :func:`plot_panel`. ``note``: a warning written across the figure (e.g. that smoke runs
    are not results); ``None`` for none.
    """
    panels = list(figure.panels if panels is None else panels)
    n = len(panels)
    columns = 2 if n == 4 else min(n, max_columns)
    rows = math.ceil(n / columns)
    fig = MplFigure(figsize=(4.6 * columns, 3.7 * rows + (1.2 if note else 0.8)))
    axes = fig.subplots(rows, columns, squeeze=False)
    flat = axes.ravel()
    for ax, panel in zip(flat, panels, strict=False):
        plot_panel(ax, panel, curves, stat, y_range)
    for ax in flat[n:]:
        ax.set_visible(False)
    _share_y(flat[:n], panels)
    what = "mean" if stat == "mean" else "IQM"
    width = int(11 * 4.6 * columns)
    lines = textwrap.wrap(f"{figure.label}: {figure.caption}", width)
    if note:
        lines += textwrap.wrap(note, width)
    fig.suptitle("\n".join(lines), fontsize=11, color="firebrick" if note else "black")
    if note:
        fig.text(0.5, 0.45, "SMOKE RUN: NOT A RESULT" if "smoke" in note.lower() else note,
                 ha="center", va="center", rotation=20, fontsize=30, color="firebrick",
                 alpha=0.13, weight="bold", zorder=10)
    fig.text(0.99, 0.005, f"line: {what} over seeds; band: 95% bootstrap CI (none for n = 1)",
             ha="right", va="bottom", fontsize=7, color="0.4")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    return fig, flat[:n]


def _share_y(axes: Sequence[Axes], panels: Sequence[Panel]) -> None:
    """One y range for the drawn panels of the same metric and domain (comparable heights)."""
    groups: dict[tuple, list[Axes]] = {}
    for ax, panel in zip(axes, panels, strict=True):
        if ax.get_lines() and any(len(line.get_xdata()) for line in ax.get_lines()):
            groups.setdefault((panel.metric, panel.fixed.get("domain")), []).append(ax)
    for members in groups.values():
        if len(members) > 1:
            low = min(ax.get_ylim()[0] for ax in members)
            high = max(ax.get_ylim()[1] for ax in members)
            for ax in members:
                ax.set_ylim(low, high)


def save_figure(fig: MplFigure, out_dir: str | Path, label: str,
                formats: Sequence[str] = ("png", "pdf"), dpi: int = 120) -> list[Path]:
    """Write ``fig`` as ``<out_dir>/<fig_label>.<format>`` for each format; returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out_dir / f"{figure_filename(label)}.{fmt}"
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths


def _entry(label: str) -> Callable[..., tuple[MplFigure, np.ndarray]]:
    def draw(curves: pd.DataFrame, stat: str = "mean", **options) -> tuple[MplFigure, np.ndarray]:
        return plot_figure(FIGURES[label], curves, stat, **options)

    draw.__name__ = figure_filename(label)
    draw.__doc__ = f"Draw {label} ({FIGURES[label].caption}). Returns ``(fig, axes)``."
    return draw


FIGURE_FUNCTIONS: dict[str, Callable[..., tuple[MplFigure, np.ndarray]]] = {
    label: _entry(label) for label in paper_figure_labels()}
"""Entry point of each figure label of :data:`tune_configs.figures.FIGURES` (tables excluded):
``FIGURE_FUNCTIONS["fig:exp1"](curves, stat="mean", **options)`` is
``plot_figure(FIGURES["fig:exp1"], curves, stat, **options)``, named ``fig_exp1``."""


def draw_all(curves: pd.DataFrame, out_dir: str | Path, stat: str = "mean",
             formats: Sequence[str] = ("png", "pdf"), labels: Sequence[str] | None = None,
             dpi: int = 120, y_range: str = "domain",
             note: str | None = None) -> dict[str, list[Path]]:
    """Draw and save the figures ``labels`` (default: every paper figure), each with the
    panels the curves hold (:func:`analysis.draw.labels.panels_with_results`); returns
    ``{label: [written paths]}``. ``y_range`` and ``note``: see :func:`plot_figure`."""
    written = {}
    for label in paper_figure_labels() if labels is None else labels:
        fig, _ = plot_figure(FIGURES[label], curves, stat, y_range=y_range, note=note,
                             panels=panels_with_results(FIGURES[label], curves))
        written[label] = save_figure(fig, out_dir, label, formats, dpi)
    return written
