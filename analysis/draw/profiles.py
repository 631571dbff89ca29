"""Performance profiles as a figure: one axis per panel, the share of seeds above tau with its
band (the table of :func:`analysis.studies.profiles.profile_table`)."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure

from analysis.draw.figures import ALGORITHM_COLORS, ALGORITHM_LINESTYLES
from candere.environments.domains import get_domain
from tune_configs.figures import ALGORITHM_LABELS, Figure


def plot_profiles(table: pd.DataFrame, figure: Figure,
                  note: str | None = None) -> tuple[MplFigure, np.ndarray]:
    """Draw :func:`analysis.studies.profiles.profile_table`'s rows (the profiles of
    ``figure``'s panels, by ``panel`` number), one axis per panel of ``figure`` that the table
    holds (every panel for an empty table; its layout and
    titles): x = tau (final return), y = share of seeds with a final return above tau, one
    step line per algorithm with its 95 % band, a dashed line at the domain's success return
    (Lunar Lander 200); legend: name and ``n``. Returns ``(fig,
    axes)``, ``axes`` flat, one per panel. ``note``: written across the figure (smoke runs)."""
    held = sorted(set(table["panel"])) if len(table) else range(len(figure.panels))
    panels = [figure.panels[i] for i in held]
    columns = min(3, len(panels))
    rows_n = math.ceil(len(panels) / columns)
    fig = MplFigure(figsize=(4.6 * columns, 3.5 * rows_n + 1.0))
    axes = fig.subplots(rows_n, columns, squeeze=False).ravel()
    for index, ax, panel in zip(held, axes, panels, strict=False):
        data = table[table["panel"] == index] if len(table) else table
        for algorithm in panel.hue_values:
            curve = data[data["algorithm"] == algorithm] if len(data) else data
            color = ALGORITHM_COLORS.get(algorithm, (0.3, 0.3, 0.3))
            name = ALGORITHM_LABELS.get(algorithm, algorithm)
            if curve.empty:
                ax.plot([], [], color=color, linestyle=":", label=f"{name}: no results")
                continue
            n = int(curve["n_seeds"].iloc[0])
            ax.step(curve["tau"], curve["share"], where="post", color=color, linewidth=1.6,
                    linestyle=ALGORITHM_LINESTYLES.get(algorithm, "-"),
                    label=f"{name} (n={n})" if n > 1 else f"{name} (n = 1: no band)")
            if np.isfinite(curve["share_low"]).any():
                ax.fill_between(curve["tau"], curve["share_low"], curve["share_high"],
                                step="post", color=color, alpha=0.18, linewidth=0)
        if data.empty:
            ax.text(0.5, 0.5, "no results", transform=ax.transAxes, ha="center", va="center",
                    fontsize=14, color="0.45")
        success = get_domain(panel.fixed["domain"]).success_return
        if success is not None:
            ax.axvline(success, color="0.35", linewidth=0.9, linestyle=(0, (4, 3)), zorder=0.5)
        ax.set_title("\n".join(textwrap.wrap(panel.title, 50)), fontsize=10)
        ax.set_xlabel("tau (final return)")
        ax.set_ylabel("share of seeds with final > tau")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(True, alpha=0.3)
        ax.legend(title="Algorithm: share of n seeds", fontsize=7, title_fontsize=8,
                  loc="best", framealpha=0.8)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    lines = [f"{figure.label} performance profiles: share of seeds whose final return (last 10% of "
             "its steps) exceeds tau; band: 95% bootstrap CI over seeds (none for n = 1)"]
    if note:
        lines.append(note)
        fig.text(0.5, 0.45, "SMOKE RUN: NOT A RESULT" if "smoke" in note.lower() else note,
                 ha="center", va="center", rotation=20, fontsize=30, color="firebrick",
                 alpha=0.13, weight="bold", zorder=10)
    fig.suptitle("\n".join(textwrap.wrap(" ".join(lines), int(11 * 4.6 * columns))),
                 fontsize=11, color="firebrick" if note else "black")
    fig.tight_layout()
    return fig, axes[:len(panels)]
