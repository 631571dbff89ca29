"""Performance profiles of fig:all_plot's final returns: the share of seeds above tau.

For each fig:all_plot panel (domain x noise) and algorithm, the profile is ``F(tau)`` = the
share of seeds whose final return (:func:`analysis.scores.per_seed.final_performance`, the last 10 % of
the seed's steps) exceeds ``tau``, over a grid of ``tau`` (:func:`tau_grid`), with a 95 %
bootstrap band from resampling that algorithm's seeds with replacement (rliable's performance
profile with its stratified bootstrap; one task, so the strata are the algorithms). With
bimodal finals the profile shows what a mean hides: how many seeds solve the task.

:func:`profile_table` computes (``performance_profiles.csv``);
:func:`analysis.draw.profiles.plot_profiles` draws from that table and returns ``(fig, axes)``.
"""

from __future__ import annotations

import math
import warnings as _warnings

import numpy as np
import pandas as pd
from scipy import stats

from analysis.load.results import select_condition
from tune_configs.figures import FIGURES, RETURN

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


