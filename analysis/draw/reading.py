"""The reading study as a figure: each variant's score per algorithm and noise level."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure

from tune_configs.figures import ALGORITHM_LABELS


def plot_reading_study(scores: pd.DataFrame, colors: dict[str, str] | None = None,
                       metric: str = "final") -> tuple[MplFigure, np.ndarray]:
    """The reading study's scores (:func:`analysis.studies.reading.variant_scores`), one panel
    per noise level: ``metric`` (``final`` or ``area``) per variant (rows) and
    algorithm (colour), with the 95 % bootstrap interval as a bar. Returns ``(fig, axes)``."""
    noises = sorted(scores["noise"].unique())
    variants = list(dict.fromkeys(scores["variant"]))
    algorithms = list(dict.fromkeys(scores["algorithm"]))
    fig = MplFigure(figsize=(6.0 * max(1, len(noises)), 0.45 * len(variants) + 1.6))
    axes = fig.subplots(1, max(1, len(noises)), sharey=True, squeeze=False)
    offsets = np.linspace(-0.25, 0.25, len(algorithms)) if len(algorithms) > 1 else np.zeros(1)
    for ax, noise in zip(axes[0], noises, strict=False):
        panel = scores[np.isclose(scores["noise"], noise)]
        for offset, algorithm in zip(offsets, algorithms, strict=True):
            rows = panel[panel["algorithm"] == algorithm].set_index("variant").reindex(variants)
            y = np.arange(len(variants)) + offset
            point = rows[metric].to_numpy(float)
            low = point - rows[f"{metric}_low"].to_numpy(float)
            high = rows[f"{metric}_high"].to_numpy(float) - point
            ax.errorbar(point, y, xerr=np.vstack([np.nan_to_num(low), np.nan_to_num(high)]), fmt="o",
                        ms=4, capsize=2, label=ALGORITHM_LABELS.get(algorithm, algorithm),
                        color=(colors or {}).get(algorithm))
        ax.set_yticks(np.arange(len(variants)), variants)
        ax.set_ylim(len(variants) - 0.5, -0.5)  # first variant on top, each row's band whole
        ax.set_xlim(0, 1000)
        ax.set_xlabel(f"{metric} return (CartPole, max 1000), mean and 95 % CI over seeds")
        ax.set_title(f"CartPole, {noise:.0%} noise, N = 30, budget 1000")
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    return fig, axes[0]
