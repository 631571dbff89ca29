"""Performance profiles of fig:all_plot's final returns: the share of seeds above tau.

For each fig:all_plot panel (domain x noise) and algorithm, the profile is ``F(tau)`` = the
share of seeds whose final return (:func:`analysis.scores.per_seed.final_performance`, the last 10 % of
the seed's steps) exceeds ``tau``, over a grid of ``tau`` (:func:`tau_grid`), with a 95 %
bootstrap band from resampling that algorithm's seeds with replacement (rliable's performance
profile with its stratified bootstrap; one task, so the strata are the algorithms). With
bimodal finals the profile shows what a mean hides: how many seeds solve the task.

:func:`profile_table` computes (``performance_profiles.csv``), :func:`plot_profiles` draws from
that table and returns ``(fig, axes)``, :func:`write_profiles` does both for the pipeline.
"""

from __future__ import annotations

import math
import textwrap
import warnings as _warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure
from scipy import stats

from analysis.load.results import select_condition
from tune_configs.figures import ALGORITHM_LABELS, FIGURES, RETURN

LABEL = "fig:all_plot"
"""The figure whose panels get a profile."""
TAU_POINTS = 101
"""Points of the tau grid."""
PROFILE_STEM = "fig_all_plot_profiles"
"""File stem of the profile figure, written beside ``fig_all_plot.<format>``."""


def tau_grid(domain: str, finals: np.ndarray, points: int = TAU_POINTS) -> np.ndarray:
    """``points`` thresholds (return units), ascending: 0 to the domain's maximum return where
    it has one (CartPole 1000, DoorKey 1), else from the lowest to the highest of ``finals``
    (shape ``(n,)``), widened to hold the success return (Lunar Lander 200)."""
    from candere.environments.domains import get_domain

    if points < 2:
        raise ValueError(f"points {points!r}: expected an integer >= 2")
    spec = get_domain(domain)
    if spec.max_return is not None:
        return np.linspace(0.0, float(spec.max_return), points)
    values = np.asarray(finals, dtype=float)
    values = values[np.isfinite(values)]
    marks = [*values, *([spec.success_return] if spec.success_return is not None else [])]
    low, high = (min(marks), max(marks)) if marks else (0.0, 1.0)
    if low == high:
        low, high = low - 1.0, high + 1.0
    return np.linspace(low, high, points)


def performance_profile(scores: np.ndarray, taus: np.ndarray, confidence: float = 0.95,
                        n_resamples: int = 2000, seed: int = 0
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(share, low, high)``, each shape ``taus.shape``: the share of ``scores`` (shape
    ``(n,)``, one per seed) strictly above each tau, and its percentile bootstrap interval
    (seeds resampled with replacement, :func:`scipy.stats.bootstrap`, ``rng =
    default_rng(seed)``). Fewer than 2 scores: NaN band. ``ValueError`` for non-finite
    scores or an empty ``taus``."""
    scores = np.asarray(scores, dtype=float)
    taus = np.asarray(taus, dtype=float)
    if scores.ndim != 1 or not np.all(np.isfinite(scores)):
        raise ValueError(f"scores: expected a 1-D array of finite values, got shape "
                         f"{scores.shape}")
    if taus.ndim != 1 or taus.size == 0:
        raise ValueError(f"taus: expected a non-empty 1-D grid, got shape {taus.shape}")

    def share(values: np.ndarray, axis: int = -1) -> np.ndarray:
        values = np.moveaxis(values, axis, -1)
        return np.moveaxis((values[..., None, :] > taus[:, None]).mean(axis=-1), -1, 0)

    point = share(scores) if scores.size else np.full(taus.shape, math.nan)
    if scores.size < 2:
        return point, np.full(taus.shape, math.nan), np.full(taus.shape, math.nan)
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore")
        result = stats.bootstrap((scores,), share, n_resamples=n_resamples, vectorized=True,
                                 confidence_level=confidence, method="percentile", axis=-1,
                                 rng=np.random.default_rng(seed))
    low = np.where(np.isfinite(result.confidence_interval.low), result.confidence_interval.low,
                   point)
    high = np.where(np.isfinite(result.confidence_interval.high),
                    result.confidence_interval.high, point)
    return point, low, high


def profile_table(finals: pd.DataFrame, n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Every fig:all_plot panel's profiles from per-seed finals
    (:func:`analysis.scores.per_seed.final_performance` of ``eval/return_mean``): one row per
    (panel, algorithm, tau) with ``panel`` (its index), ``title``, ``domain``, ``noise``,
    ``algorithm``, ``n_seeds``, ``tau``, ``share``, ``share_low``, ``share_high``.
    Algorithms without finals have no rows."""
    columns = ["panel", "title", "domain", "noise", "algorithm", "n_seeds", "tau", "share",
               "share_low", "share_high"]
    rows = []
    for index, panel in enumerate(FIGURES[LABEL].panels):
        if panel.metric != RETURN:
            continue
        groups = {}
        for condition in panel.conditions():
            values = (select_condition(finals, condition)["final"].to_numpy(float)
                      if len(finals) else np.empty(0))
            groups[condition["algorithm"]] = values[np.isfinite(values)]
        pooled = np.concatenate([*groups.values(), np.empty(0)])
        taus = tau_grid(panel.fixed["domain"], pooled)
        for algorithm, values in groups.items():
            if not values.size:
                continue
            share, low, high = performance_profile(values, taus, n_resamples=n_resamples,
                                                   seed=seed)
            rows += [{"panel": index, "title": panel.title, "domain": panel.fixed["domain"],
                      "noise": panel.fixed["noise"], "algorithm": algorithm,
                      "n_seeds": int(values.size), "tau": t, "share": s, "share_low": lo,
                      "share_high": hi} for t, s, lo, hi in zip(taus, share, low, high, strict=True)]
    return pd.DataFrame(rows, columns=columns)


def plot_profiles(table: pd.DataFrame, note: str | None = None) -> tuple[MplFigure, np.ndarray]:
    """Draw :func:`profile_table`'s rows, one axis per fig:all_plot panel (its layout and
    titles): x = tau (final return), y = share of seeds with a final return above tau, one
    step line per algorithm with its 95 % band, a dashed line at the domain's success return
    (Lunar Lander 200); legend: name and ``n``. Returns ``(fig,
    axes)``, ``axes`` flat, one per panel. ``note``: written across the figure (smoke runs)."""
    from analysis.draw.figures import ALGORITHM_COLORS, ALGORITHM_LINESTYLES
    from candere.environments.domains import get_domain

    panels = FIGURES[LABEL].panels
    columns = min(3, len(panels))
    rows_n = math.ceil(len(panels) / columns)
    fig = MplFigure(figsize=(4.6 * columns, 3.5 * rows_n + 1.0))
    axes = fig.subplots(rows_n, columns, squeeze=False).ravel()
    for index, (ax, panel) in enumerate(zip(axes, panels, strict=False)):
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
    lines = [f"{LABEL} performance profiles: share of seeds whose final return (last 10% of "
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


def write_profiles(finals: pd.DataFrame, out_dir: str | Path, formats: Sequence[str] = ("png",),
                   dpi: int = 120, n_resamples: int = 2000, seed: int = 0,
                   note: str | None = None) -> list[Path]:
    """Write ``performance_profiles.csv`` and ``fig_all_plot_profiles.<format>`` into
    ``out_dir`` when fig:all_plot has any final; returns the written paths (none otherwise)."""
    table = profile_table(finals, n_resamples, seed)
    if table.empty:
        return []
    out_dir = Path(out_dir)
    paths = [out_dir / "performance_profiles.csv"]
    table.to_csv(paths[0], index=False)
    fig, _ = plot_profiles(table, note)
    for fmt in formats:
        paths.append(out_dir / f"{PROFILE_STEM}.{fmt}")
        fig.savefig(paths[-1], dpi=dpi)
    return paths
