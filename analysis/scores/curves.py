"""Across-seed statistics over the wide per-report frame of :mod:`analysis.load.results`.

Curves: per condition (the keys of :data:`tune_configs.figures.CONDITION_KEYS`) and per
``step`` (environment steps; seeds are aligned on equal ``step`` values, so a step reported by
only some seeds has fewer seeds), the mean and the interquartile mean (IQM, the mean of the
middle 50%) over seeds, each with a 95% percentile-bootstrap confidence interval
(:func:`analysis.scores.stats.bootstrap_ci`, a fixed seed). One seed gives CI = NaN; constant data
gives CI = the point.

Smoothing is **off by default** (``smooth=1``); ``smooth=k`` replaces each trial's metric by
the trailing rolling mean over its last ``k`` reports (``min_periods=1``) before the
statistics across seeds.

Per-seed scores (final, area, ...) are in :mod:`analysis.scores.per_seed`, the bootstrap and the tests
in :mod:`analysis.scores.stats`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from analysis.scores.stats import bootstrap_ci
from tune_configs.figures import CONDITION_KEYS

CURVE_COLUMNS = ("step", "n_seeds", "mean", "mean_low", "mean_high", "iqm", "iqm_low",
                 "iqm_high")
"""Columns of :func:`aggregate_curves` besides the condition keys and ``metric``."""


def smooth_trials(wide: pd.DataFrame, metrics: Sequence[str], window: int) -> pd.DataFrame:
    """Per trial, the trailing rolling mean over ``window`` reports of each metric
    (``min_periods=1``; NaN ignored). ``window <= 1`` returns ``wide`` unchanged."""
    if window <= 1:
        return wide
    out = wide.sort_values(["trial_id", "step"]).copy()
    grouped = out.groupby("trial_id", sort=False)[list(metrics)]
    out[list(metrics)] = grouped.transform(
        lambda s: s.rolling(window, min_periods=1).mean()
    )
    return out


def aggregate_curves(
    wide: pd.DataFrame,
    metrics: Sequence[str] = ("eval/return_mean",),
    smooth: int = 1,
    n_resamples: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> pd.DataFrame:
    """Mean and IQM across seeds with bootstrap CIs, per condition, metric and step.

    ``wide``: the frame of :class:`analysis.load.results.Results` (one row per trial and report).
    Returns one row per (condition, metric, step) with columns :data:`CONDITION_KEYS`,
    ``metric`` and :data:`CURVE_COLUMNS` (``n_seeds``: seeds with a finite value at that
    step). Units are those of the metric; ``step`` is environment steps.
    """
    metrics = [m for m in metrics if m in wide.columns]
    frame = smooth_trials(wide, metrics, smooth)
    parts = []
    for metric in metrics:
        values = frame[[*CONDITION_KEYS, "seed", "step", metric]].dropna(subset=[metric])
        values = values[np.isfinite(values[metric])]
        if values.empty:
            continue
        for condition, group in values.groupby(list(CONDITION_KEYS), dropna=False, sort=True):
            pivot = group.pivot_table(index="step", columns="seed", values=metric,
                                      aggfunc="mean")
            part = _curve_stats(pivot, n_resamples, confidence, seed)
            for key, value in zip(CONDITION_KEYS, condition, strict=True):
                part[key] = value
            part["metric"] = metric
            parts.append(part)
    columns = [*CONDITION_KEYS, "metric", *CURVE_COLUMNS]
    if not parts:
        return pd.DataFrame(columns=columns)
    return pd.concat(parts, ignore_index=True)[columns]


def _curve_stats(pivot: pd.DataFrame, n_resamples: int, confidence: float,
                 seed: int) -> pd.DataFrame:
    """Statistics of each row of a (steps x seeds) table; rows grouped by seed count so that
    each group is one vectorised bootstrap call."""
    data = pivot.to_numpy(dtype=float)
    counts = np.isfinite(data).sum(axis=1)
    out = pd.DataFrame({"step": pivot.index.to_numpy(dtype="int64"), "n_seeds": counts})
    for name in CURVE_COLUMNS[2:]:
        out[name] = math.nan
    for count in np.unique(counts):
        if count == 0:
            continue
        rows = np.flatnonzero(counts == count)
        block = np.stack([data[r][np.isfinite(data[r])] for r in rows])
        for statistic in ("mean", "iqm"):
            point, low, high = bootstrap_ci(block, statistic, confidence, n_resamples, seed)
            out.loc[rows, statistic] = point
            out.loc[rows, f"{statistic}_low"] = low
            out.loc[rows, f"{statistic}_high"] = high
    return out


def coverage(trials: pd.DataFrame) -> pd.DataFrame:
    """What was found per condition and planned horizon: seeds found vs expected, environment
    steps reached.

    ``trials``: :attr:`analysis.load.results.Results.trials`. *Expected* seeds are the seeds of any
    trial folder in the experiments holding that condition (a grid runs every condition over
    the same seeds). A condition run at two horizons (the config's ``steps``) gets a row for
    each. Returns one row per condition and horizon: ``experiments`` (text), ``seeds_found``
    (seeds with a used trial), ``seeds_expected``, ``missing_seeds`` (text),
    ``min_last_step`` / ``max_last_step`` (environment steps of the used trials) and
    ``target_steps`` (the config's ``steps``; NaN if not set).
    """
    rows = []
    known = trials[trials["status"] != "bad config"]
    if known.empty:
        return pd.DataFrame()
    known = known.assign(target_steps=pd.to_numeric(known["target_steps"], errors="coerce"))
    seeds_by_experiment = known.groupby("experiment")["seed"].agg(lambda s: set(s.astype(int)))
    for (*condition, target), group in known.groupby([*CONDITION_KEYS, "target_steps"],
                                                     dropna=False, sort=True):
        experiments = sorted(set(group["experiment"]))
        expected = sorted(set().union(*(seeds_by_experiment[e] for e in experiments)))
        used = group[group["status"] == "used"]
        found = sorted(set(used["seed"].astype(int)))
        rows.append({
            **dict(zip(CONDITION_KEYS, condition, strict=True)),
            "experiments": ", ".join(experiments),
            "seeds_found": len(found),
            "seeds_expected": len(expected),
            "missing_seeds": ", ".join(str(s) for s in expected if s not in found),
            "min_last_step": used["last_step"].min() if len(used) else math.nan,
            "max_last_step": used["last_step"].max() if len(used) else math.nan,
            "target_steps": target,
        })
    return pd.DataFrame(rows)
