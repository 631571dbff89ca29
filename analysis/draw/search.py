"""A stored search as a figure: each trial's score against each sampled knob."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure


def plot_knobs(table: pd.DataFrame, prefix: str, title: str = "") -> tuple[MplFigure, np.ndarray]:
    """A search table (:func:`analysis.studies.search.search_table`): every trial's score
    against each knob (the columns starting with ``prefix``), one row per algorithm, one
    column per knob of any algorithm (log x for knobs whose sampled values span over a factor
    of 20 and are positive); returns ``(fig, axes)`` (axes shape ``(algorithms, knobs)``)."""
    knobs = [c for c in table.columns if c.startswith(prefix)]
    algorithms = list(dict.fromkeys(table["algorithm"]))
    if not knobs or not algorithms:
        raise ValueError("the search table holds no trial with sampled knobs")
    fig = MplFigure(figsize=(2.6 * len(knobs), 2.2 * len(algorithms)))
    axes = fig.subplots(len(algorithms), len(knobs), squeeze=False, sharey=True)
    for i, algorithm in enumerate(algorithms):
        rows = table[table["algorithm"] == algorithm]
        for j, knob in enumerate(knobs):
            ax = axes[i][j]
            values = rows[knob]
            ok = values.notna() & np.isfinite(rows["score"])
            if not ok.any():
                ax.set_visible(False)
                continue
            x = values[ok]
            numeric = pd.api.types.is_numeric_dtype(x)
            if numeric:
                ax.scatter(x.astype(float), rows["score"][ok], s=12,
                           c=np.where(rows["finished"][ok], "C0", "C7"))
                positive = x.astype(float) > 0
                if positive.all() and x.max() / max(x.min(), 1e-300) > 20:
                    ax.set_xscale("log")
            else:
                labels = sorted(x.astype(str).unique())
                ax.scatter([labels.index(v) for v in x.astype(str)], rows["score"][ok], s=12)
                ax.set_xticks(range(len(labels)), labels)
            ax.set_xlabel(knob[len(prefix):], fontsize=8)
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_ylabel(f"{algorithm}\nmean final return")
    fig.suptitle(title or "each trial's mean final return over its tuning seeds "
                 "(grey: stopped early)", fontsize=9)
    fig.tight_layout()
    return fig, axes
