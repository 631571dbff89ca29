"""Across-seed statistics: point estimates with bootstrap intervals, and the tests.

Inputs are per-seed scores (:mod:`analysis.scores.per_seed`) or per-step values across seeds, never
curves. Every test is one-sided and returns NaN where it is undefined (e.g. fewer than two
values, or no variance and no difference); SciPy's warnings about that are silenced, since
callers treat NaN as "not significant".

- :func:`iqm`: the interquartile mean, ``scipy.stats.trim_mean(x, 0.25)`` as rliable defines it;
- :func:`bootstrap_ci`: mean or IQM with a 95 % percentile-bootstrap interval
  (:func:`scipy.stats.bootstrap`, fixed seed);
- :func:`welch_greater`: Welch's t-test that one group's mean is above another's;
- :func:`one_sample_p`: one-sample t-test of a mean against 0 (paired differences);
- :func:`spearman`: Spearman's rank correlation with a one-sided p-value.
"""

from __future__ import annotations

import math
import warnings as _warnings
from collections.abc import Sequence

import numpy as np
from scipy import stats


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray | float:
    """Interquartile mean along ``axis``: ``trim_mean(values, 0.25)`` (cuts ``floor(n/4)``
    values at each end; for n < 4 this is the plain mean)."""
    return stats.trim_mean(values, 0.25, axis=axis)


def _mean(values: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(values, axis=axis)


def bootstrap_ci(
    samples: np.ndarray,
    statistic: str = "mean",
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Point estimate and percentile-bootstrap CI of each row of ``samples``.

    ``samples``: shape ``(k, n)``, k independent rows of n seeds each (no NaN).
    ``statistic``: ``"mean"`` or ``"iqm"``. Returns ``(point, low, high)``, each shape ``(k,)``.
    Rows with n < 2 get a NaN interval; constant rows get the point as both bounds.
    """
    samples = np.asarray(samples, dtype=float)
    function = {"mean": _mean, "iqm": iqm}[statistic]
    point = np.asarray(function(samples, axis=-1), dtype=float).reshape(samples.shape[0])
    low = np.full_like(point, math.nan)
    high = np.full_like(point, math.nan)
    if samples.shape[0] == 0 or samples.shape[1] < 2:
        return point, low, high
    constant = np.all(samples == samples[:, :1], axis=1)
    low[constant] = point[constant]
    high[constant] = point[constant]
    varying = ~constant
    if varying.any():
        with _warnings.catch_warnings():
            _warnings.simplefilter("ignore")
            result = stats.bootstrap(
                (samples[varying],), function, n_resamples=n_resamples,
                confidence_level=confidence, method="percentile", axis=-1, vectorized=True,
                rng=np.random.default_rng(seed),
            )
        low[varying] = result.confidence_interval.low
        high[varying] = result.confidence_interval.high
    return point, low, high


def welch_greater(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """One-sided Welch t-test that mean(a) > mean(b) (``scipy.stats.ttest_ind(a, b,
    equal_var=False, alternative="greater")``); returns ``(t, p)`` (NaN if undefined)."""
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore")
        result = stats.ttest_ind(a, b, equal_var=False, alternative="greater")
    return float(result.statistic), float(result.pvalue)


def welch_two_sided(a: np.ndarray, b: np.ndarray) -> float:
    """p-value of the two-sided Welch t-test that mean(a) != mean(b) (``scipy.stats.ttest_ind(a,
    b, equal_var=False)``); NaN if undefined (fewer than two values in a group, or no spread)."""
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore")
        return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def one_sample_p(values: np.ndarray, alternative: str) -> float:
    """p-value of the one-sample t-test that the mean of ``values`` is ``"greater"`` or
    ``"less"`` than 0 (``scipy.stats.ttest_1samp``); NaN if undefined."""
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore")
        return float(stats.ttest_1samp(values, 0.0, alternative=alternative).pvalue)


def spearman(x: Sequence[float], y: Sequence[float], alternative: str) -> tuple[float, float]:
    """Spearman's rho of ``y`` against ``x`` and its one-sided p-value (``alternative``:
    ``"less"`` for a falling, ``"greater"`` for a rising relation); NaN where undefined
    (e.g. constant ``y``)."""
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore")
        result = stats.spearmanr(x, y, alternative=alternative)
    return float(result.statistic), float(result.pvalue)


def interval_columns(name: str, scores: np.ndarray, n_resamples: int = 2000, seed: int = 0) -> dict:
    """``{name, name_low, name_high}``: the mean of ``scores`` ``(n,)`` (finite values) and its
    95 % percentile-bootstrap interval (:func:`bootstrap_ci`); all NaN for no scores."""
    if not np.size(scores):
        return {name: math.nan, f"{name}_low": math.nan, f"{name}_high": math.nan}
    point, low, high = bootstrap_ci(np.asarray(scores, dtype=float)[None, :],
                                    n_resamples=n_resamples, seed=seed)
    return {name: point[0], f"{name}_low": low[0], f"{name}_high": high[0]}
