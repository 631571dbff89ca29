"""Return against teacher bits as a figure (the table of
:func:`analysis.studies.information.information_table`)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, LogFormatter

from analysis.draw.figures import ordered_marker
from candere.algorithms import ALGORITHM_COLORS, ALGORITHM_LABELS
from candere.environments.domains import get_domain

DODGE = 1.03
"""The largest sideways spread (a factor on the bits axis) of points that share their bits."""


def plot_information(table: pd.DataFrame, note: str | None = None) -> tuple[MplFigure, np.ndarray]:
    """The teacher-information table (:func:`analysis.studies.information.information_table`):
    final return (left) and area under the curve (right) against teacher bits (log axis),
    one row of panels per domain, one point per condition with its 95 % CI; colour = algorithm
    (:data:`candere.algorithms.ALGORITHM_COLORS`), marker = noise rate; points of equal bits are
    spread sideways by at most :data:`DODGE` (a display offset, not data). Returns ``(fig,
    axes)`` (``axes`` shape ``(domains, 2)``)."""
    domains = sorted(table["domain"].unique()) if len(table) else []
    present = [a for a in ALGORITHM_LABELS if a in set(table.get("algorithm", ()))]
    # points at the same bits (e.g. every filter of one condition) are spread sideways by a
    # fixed factor per algorithm, at most DODGE either way, so that none hides another
    dodge = {a: DODGE ** ((2 * i - (len(present) - 1)) / max(1, len(present) - 1))
             for i, a in enumerate(present)}
    fig = MplFigure(figsize=(11.0, 3.6 * max(1, len(domains)) + 1.0))
    axes = fig.subplots(max(1, len(domains)), 2, squeeze=False)
    for row, domain in zip(axes, domains, strict=False):
        data = table[table["domain"] == domain]
        for ax, score in zip(row, ("final", "area"), strict=True):
            for _, point in data.iterrows():
                if not np.isfinite(point[score]):
                    continue
                low = point[score] - point[f"{score}_low"]
                high = point[f"{score}_high"] - point[score]
                ax.errorbar(point["teacher_bits"] * dodge.get(point["algorithm"], 1.0), point[score],
                            yerr=[[np.nan_to_num(low)], [np.nan_to_num(high)]],
                            fmt=ordered_marker("noise", point["noise"]), ms=5, capsize=2,
                            color=ALGORITHM_COLORS.get(point["algorithm"], "0.3"))
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
            # within a decade only minor ticks fall in range: label them too, plainly
            ax.xaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.4)))
            ax.set_xlabel("Teacher bits (pretraining + clean labels + noisy labels' capacity)")
            ax.set_ylabel(f"{'Final return' if score == 'final' else 'Area under the curve (mean return)'}")
            what = "final return" if score == "final" else "area under the curve"
            ax.set_title(f"{get_domain(domain).label}: {what} against teacher bits", fontsize=10)
            ax.grid(True, alpha=0.3, which="both")
    noises = sorted(set(table.get("noise", ())))
    handles = [Line2D([], [], color=ALGORITHM_COLORS[a], marker="o", linestyle="", label=ALGORITHM_LABELS[a])
               for a in present]
    handles += [Line2D([], [], color="0.3", marker=ordered_marker("noise", n), linestyle="",
                       label=f"{n:.0%} noise") for n in noises]
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=7, frameon=False)
    title = "Return against the information the teacher gave (docs/analysis.md, teacher information)"
    fig.suptitle(title + (f"\n{note}" if note else ""), fontsize=11,
                 color="firebrick" if note else "black")
    fig.tight_layout(rect=(0, 0.04 + 0.018 * math.ceil(len(handles) / 4), 1, 1))
    return fig, axes
