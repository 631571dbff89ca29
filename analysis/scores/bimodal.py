"""Statistics for bimodal finals, beside the package's Welch rule (they decide nothing).

CartPole's final returns are bimodal (a seed ends near 1000 or below 250), so a mean over
seeds mostly counts the seeds that balance. Beside the one-sided Welch t-test that decides a
claim (:mod:`analysis.scores.stats`), each compared pair of per-seed scores gets:

- :func:`iqm`'s interquartile mean of each group with a bootstrap interval
  (:func:`iqm_interval`; rliable's ``metrics.aggregate_iqm``: ``trim_mean(x, 0.25)``);
- the probability of improvement P(X > Y) (:func:`probability_of_improvement`; rliable's
  ``metrics.probability_of_improvement``: the Mann-Whitney U over ``n m``, ties count a half)
  with a stratified bootstrap interval (:func:`poi_interval`);
- the minimum detectable difference of the one-sided Welch test at ``alpha`` and power 0.8
  with the measured spreads (:func:`min_detectable_difference`; noncentral t, exact for the
  t statistic given the standard deviations; :func:`min_detectable_difference_normal` is the
  normal approximation).

*Stratified bootstrap* (rliable's ``StratifiedBootstrap`` with one task): resample the seeds of
each group separately, with replacement, as :func:`scipy.stats.bootstrap` with several samples
and ``paired=False`` does; intervals are percentile intervals, ``rng`` seeded (reproducible).
"""

from __future__ import annotations

import math
import warnings as _warnings
from collections.abc import Callable, Sequence

import numpy as np
from scipy import optimize, stats

from analysis.scores.stats import iqm

POWER = 0.8
"""Power at which :func:`min_detectable_difference` is computed."""
DIRECTIONS = ("higher", "lower", "neither")
"""What a one-sided test (or interval) says of X against Y: significantly higher, lower, or
neither."""


def _check_level(name: str, value: float) -> None:
    if not 0.0 < value < 1.0:
        raise ValueError(f"{name} {value!r}: expected a number in (0, 1)")


def _as_scores(name: str, values: Sequence[float] | np.ndarray) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1 or not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: expected a 1-D array of finite per-seed scores, got shape "
                         f"{array.shape} with {int(np.sum(~np.isfinite(array)))} non-finite")
    return array


def probability_of_improvement(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray | float:
    """P(X > Y) = mean over all pairs (i, j) of ``[x_i > y_j] + 0.5 [x_i == y_j]``.

    ``x``: shape ``(..., n)``, ``y``: ``(..., m)`` along ``axis`` (leading axes broadcast, as
    :func:`scipy.stats.bootstrap` passes batches). Equals ``U / (n m)`` with U the
    Mann-Whitney statistic of ``x`` (rliable's definition). Returns a float for 1-D input.
    """
    x = np.moveaxis(np.asarray(x, dtype=float), axis, -1)
    y = np.moveaxis(np.asarray(y, dtype=float), axis, -1)
    greater = (x[..., :, None] > y[..., None, :]).mean(axis=(-2, -1))
    ties = (x[..., :, None] == y[..., None, :]).mean(axis=(-2, -1))
    out = greater + 0.5 * ties
    return float(out) if np.ndim(out) == 0 else out


def stratified_bootstrap(samples: Sequence[np.ndarray], statistic: Callable[..., np.ndarray],
                         confidence: float = 0.95, n_resamples: int = 2000,
                         seed: int = 0) -> tuple[float, float, float]:
    """``(point, low, high)`` of ``statistic(*samples)`` with a percentile interval at
    ``confidence`` from resampling each sample's seeds separately, with replacement
    (:func:`scipy.stats.bootstrap`, ``paired=False``, ``rng=default_rng(seed)``).

    ``samples``: 1-D arrays of per-seed scores (one per group); ``statistic`` takes them with
    an ``axis`` keyword (vectorised). A group with fewer than 2 seeds gives a NaN interval.
    """
    _check_level("confidence", confidence)
    if n_resamples < 1:
        raise ValueError(f"n_resamples {n_resamples!r}: expected an integer >= 1")
    arrays = [_as_scores(f"sample {i}", s) for i, s in enumerate(samples)]
    point = float(statistic(*arrays, axis=-1))
    if min(a.size for a in arrays) < 2:
        return point, math.nan, math.nan
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore")  # a degenerate bootstrap distribution warns
        result = stats.bootstrap(arrays, statistic, n_resamples=n_resamples, paired=False,
                                 vectorized=True, confidence_level=confidence,
                                 method="percentile", axis=-1, rng=np.random.default_rng(seed))
    low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    if not (math.isfinite(low) and math.isfinite(high)):  # every resample equal to the point
        low = high = point
    return point, low, high


def iqm_interval(values: np.ndarray, confidence: float = 0.95, n_resamples: int = 2000,
                 seed: int = 0) -> tuple[float, float, float]:
    """Interquartile mean of ``values`` (shape ``(n,)``, score units) and its bootstrap
    interval: ``(iqm, low, high)``."""
    return stratified_bootstrap([values], iqm, confidence, n_resamples, seed)


def poi_interval(x: np.ndarray, y: np.ndarray, confidence: float = 0.90, n_resamples: int = 2000,
                 seed: int = 0) -> tuple[float, float, float]:
    """P(X > Y) of per-seed scores ``x`` ``(n,)`` and ``y`` ``(m,)`` with its stratified
    bootstrap interval at ``confidence``: ``(poi, low, high)``, each in [0, 1]. The default
    0.90 puts 5 % on each side, matching a one-sided test at 0.05."""
    return stratified_bootstrap([x, y], probability_of_improvement, confidence, n_resamples, seed)


def interval_direction(low: float, high: float, null: float) -> str:
    """:data:`DIRECTIONS` entry of an interval against ``null``: ``"higher"`` if ``low >
    null``, ``"lower"`` if ``high < null``, else (or NaN bounds) ``"neither"``."""
    if low > null:
        return "higher"
    if high < null:
        return "lower"
    return "neither"


def p_direction(p: float, p_reverse: float, alpha: float) -> str:
    """:data:`DIRECTIONS` entry of a pair of one-sided p-values: ``"higher"`` if ``p <
    alpha``, ``"lower"`` if ``p_reverse < alpha``, else (or NaN) ``"neither"``."""
    if p < alpha:
        return "higher"
    if p_reverse < alpha:
        return "lower"
    return "neither"


def welch_df(sd_a: float, n_a: int, sd_b: float, n_b: int) -> float:
    """Welch-Satterthwaite degrees of freedom of two groups (sample SDs ``sd_*``, sizes
    ``n_*`` >= 2); NaN when both SDs are 0."""
    va, vb = sd_a**2 / n_a, sd_b**2 / n_b
    if va + vb == 0:
        return math.nan
    return (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))


def _noncentrality(df: float, alpha: float, power: float) -> float:
    """The noncentrality ``lam`` at which a one-sided t-test at ``alpha`` with ``df`` degrees
    of freedom has ``power``: ``1 - nct.cdf(t_(1-alpha, df), df, lam) = power``."""
    critical = stats.t.ppf(1.0 - alpha, df)
    return optimize.brentq(lambda lam: stats.nct.sf(critical, df, lam) - power,
                           0.0, critical + 10.0 * (1.0 + stats.norm.ppf(power)) + 10.0)


def _check_groups(sd_a: float, n_a: int, sd_b: float | None, n_b: int | None) -> None:
    if n_a < 2 or (n_b is not None and n_b < 2):
        raise ValueError(f"seed counts {n_a}, {n_b}: a t-test needs >= 2 seeds per group")
    if sd_a < 0 or (sd_b is not None and sd_b < 0) or not math.isfinite(sd_a):
        raise ValueError(f"standard deviations {sd_a}, {sd_b}: expected finite values >= 0")


def min_detectable_difference(sd_a: float, n_a: int, sd_b: float | None = None,
                              n_b: int | None = None, alpha: float = 0.05,
                              power: float = POWER) -> float:
    """The smallest true difference of means (score units) that the one-sided Welch t-test at
    ``alpha`` detects with probability ``power``, taking the measured sample SDs as the true
    ones: ``lam * se``, ``se = sqrt(sd_a^2/n_a + sd_b^2/n_b)``, ``lam`` the noncentrality
    of the noncentral t (Welch-Satterthwaite ``df``) at which the power is reached
    (:func:`scipy.stats.nct`, :func:`scipy.optimize.brentq`).

    One group (``sd_b``, ``n_b`` None): the one-sample t-test's analogue, ``se = sd_a /
    sqrt(n_a)``, ``df = n_a - 1`` (a paired difference against 0). NaN when every SD is 0 (the
    test is undefined). ``ValueError`` for fewer than 2 seeds, a negative SD or a level
    outside (0, 1).
    """
    _check_level("alpha", alpha)
    _check_level("power", power)
    _check_groups(sd_a, n_a, sd_b, n_b)
    if sd_b is None or n_b is None:
        se, df = sd_a / math.sqrt(n_a), n_a - 1.0
    else:
        se, df = math.sqrt(sd_a**2 / n_a + sd_b**2 / n_b), welch_df(sd_a, n_a, sd_b, n_b)
    if se == 0:
        return math.nan
    return float(_noncentrality(df, alpha, power) * se)


def min_detectable_difference_normal(sd_a: float, n_a: int, sd_b: float | None = None,
                                     n_b: int | None = None, alpha: float = 0.05,
                                     power: float = POWER) -> float:
    """The normal approximation of :func:`min_detectable_difference`: ``(z_(1-alpha) +
    z_power) * se`` (2.486 se at 0.05 and 0.8); smaller than the t version, most at few
    seeds."""
    _check_level("alpha", alpha)
    _check_level("power", power)
    _check_groups(sd_a, n_a, sd_b, n_b)
    variance = sd_a**2 / n_a + (0.0 if sd_b is None or n_b is None else sd_b**2 / n_b)
    if variance == 0:
        return math.nan
    return float((stats.norm.ppf(1 - alpha) + stats.norm.ppf(power)) * math.sqrt(variance))
