"""The size ladder as a figure: mean final return per rung, noise rate and algorithm."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure

from tune_configs.figures import ALGORITHM_LABELS


def plot_ladder(table: pd.DataFrame, noises: Sequence[float], algorithms: Sequence[str],
                colors: dict[str, str]) -> tuple[MplFigure, np.ndarray]:
    """The size ladder (:func:`analysis.studies.size_ladder.ladder_table`): one panel per
    noise rate of ``noises``, rungs on x, mean final return with its interval per algorithm of
    ``algorithms`` present (offset sideways so the intervals do not hide each other), the seed
    count at the bottom. Returns ``(fig, axes)``, one axis per noise rate."""
    rungs = list(dict.fromkeys(table["rung"]))
    fig = MplFigure(figsize=(5.2 * len(noises), 3.8))
    axes = fig.subplots(1, len(noises), sharey=True, squeeze=False)
    algorithms = [a for a in algorithms if a in set(table["algorithm"])]
    width = 0.8 / max(1, len(algorithms))
    for ax, noise in zip(axes[0], noises, strict=True):
        part = table[np.isclose(table["noise"], noise)]
        for i, algorithm in enumerate(algorithms):
            rows = part[part["algorithm"] == algorithm]
            x = np.array([rungs.index(r) for r in rows["rung"]]) + (i - (len(algorithms) - 1) / 2) * width
            errors = [rows["mean"] - rows["mean_low"], rows["mean_high"] - rows["mean"]]
            ax.errorbar(x, rows["mean"], yerr=errors,
                        fmt="o", capsize=3, color=colors.get(algorithm),
                        label=ALGORITHM_LABELS.get(algorithm, algorithm))
            for xi, n in zip(x, rows["n_seeds"], strict=True):
                ax.annotate(f"{n}", (xi, 0), xytext=(0, 2), textcoords="offset points",
                            ha="center", fontsize=6, color="0.4")
        ax.set_xticks(range(len(rungs)), rungs, rotation=20, ha="right", fontsize=8)
        ax.set_title(f"CartPole, {noise:.0%} noise (N = 30, budget 1000)")
        ax.set_ylim(0, 1050)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("Final return (mean, 95% CI)")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    fig.suptitle("Size ladder: actor / minibatch / horizon (numbers at the bottom: seeds)", fontsize=9)
    fig.tight_layout()
    return fig, axes[0]
