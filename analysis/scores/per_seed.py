"""Per-seed scores: one number per seed (trial) from its learning curve.

The one home of the scoring rules (``docs/analysis.md``, "Per-seed scores"). A curve is one
trial's reports: ``steps`` (environment steps, shape ``(n,)``) and ``values`` (the metric at
those steps, shape ``(n,)``, NaN where it was not measured). Every score ignores NaN values;
a score with no finite value in its window is NaN.

- *final* (:func:`final_score`): mean over the final window, the reports whose step lies in the
  last ``last_frac`` (default :data:`FINAL_FRAC`, 10 %) of the steps, always with the last
  report (:func:`final_window`);
- *area* (:func:`area_score`): mean over every report (the area under the curve per report:
  learning speed and level together);
- *early* / *late* (:func:`early_score`, :func:`late_score`): mean over the first / last
  ``frac`` (default :data:`TREND_FRAC`, 25 %) of the step span (trend checks);
- *best* (:func:`best_window_score`): the best mean over any run of consecutive reports as
  long as the final window's (unlearning checks);
- *early* / *late by reports* (:func:`early_reports_score`, :func:`late_reports_score`): mean
  over the first / last ``ceil(frac * n)`` reports (default :data:`LOG_PHASE_FRAC`, 30 %;
  ``python -m analysis.studies.run_logs``).

Frame-level helpers apply them per trial: :func:`seed_scores` (an array, as the claim checks and
the reading study take them) and :func:`final_performance` (a frame, as ``final_returns.csv``
and tab:summary take them). Across-seed statistics are in :mod:`analysis.scores.stats`.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from analysis.load.results import ID_COLUMNS

FINAL_FRAC = 0.1
"""Default width of the final window: the last 10 % of a seed's steps (``--last-frac``)."""
TREND_FRAC = 0.25
"""Default width of the early / late windows of the trend checks: 25 % of the step span."""
LOG_PHASE_FRAC = 0.3
"""Default width of the early / late phases of ``analysis.studies.run_logs``: 30 % of the reports."""
SCORE_KINDS = ("final", "area", "early", "late", "best")
"""The ``kind`` values of :func:`score` and :func:`seed_scores`."""


def _finite_mean(values: np.ndarray) -> float:
    """Mean of the finite entries of ``values``; NaN if there are none."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan


def final_window(steps: np.ndarray, last_frac: float = FINAL_FRAC) -> np.ndarray:
    """Boolean mask, shape ``steps.shape``: the reports with ``step > last - last_frac * last``
    (``last`` = the largest step), and always the last report.

    Written ``last - last_frac * last`` rather than ``(1 - last_frac) * last``: for integer
    steps the first form is exact at fractions such as 0.3, where the second gives
    ``(1 - 0.3) * 90 = 62.99999999999999`` and so takes step 63 in."""
    steps = np.asarray(steps)
    last = steps.max()
    return (steps > last - last_frac * last) | (steps == last)


def final_score(steps: np.ndarray, values: np.ndarray, last_frac: float = FINAL_FRAC) -> float:
    """Mean of ``values`` over :func:`final_window` of ``steps`` (metric units; NaN values
    ignored, NaN if none is finite). The window is set by every step given, measured or not."""
    values = np.asarray(values, dtype=float)
    return _finite_mean(values[final_window(steps, last_frac)])


def area_score(values: np.ndarray) -> float:
    """Mean of ``values`` over every report (metric units; NaN ignored)."""
    return _finite_mean(np.asarray(values, dtype=float))


def _span(steps: np.ndarray) -> tuple[float, float, float]:
    first, last = steps.min(), steps.max()
    return first, last, max(last - first, 1.0)


def early_score(steps: np.ndarray, values: np.ndarray, frac: float = TREND_FRAC) -> float:
    """Mean of ``values`` over the reports with ``step <= first + frac * span`` (``span`` = last
    minus first step, at least 1): the first ``frac`` of the step span."""
    steps, values = np.asarray(steps, dtype=float), np.asarray(values, dtype=float)
    first, _, span = _span(steps)
    return _finite_mean(values[steps <= first + frac * span])


def late_score(steps: np.ndarray, values: np.ndarray, frac: float = TREND_FRAC) -> float:
    """Mean of ``values`` over the reports with ``step >= last - frac * span``: the last
    ``frac`` of the step span (see :func:`early_score`)."""
    steps, values = np.asarray(steps, dtype=float), np.asarray(values, dtype=float)
    _, last, span = _span(steps)
    return _finite_mean(values[steps >= last - frac * span])


def best_window_score(steps: np.ndarray, values: np.ndarray,
                      last_frac: float = FINAL_FRAC) -> float:
    """The largest mean of ``values`` over ``k`` consecutive reports, ``k`` = the number of
    reports in :func:`final_window` (metric units; NaN values ignored): the best stretch as
    wide as the final window, which is one of the candidates. Reports in step order.

    Counted in reports so that every candidate holds as many reports as the final window: a
    window of ``last_frac * last`` steps starting at a report holds one report more than the
    half-open final window on a regular grid, and near the end fewer (the last report alone),
    which let one high last report count as the best window."""
    steps, values = np.asarray(steps, dtype=float), np.asarray(values, dtype=float)
    values = values[np.argsort(steps, kind="stable")]
    k = int(final_window(steps, last_frac).sum())
    return max(_finite_mean(values[start:start + k]) for start in range(len(values) - k + 1))


def _phase_length(n_reports: int, frac: float) -> int:
    return max(1, int(np.ceil(frac * n_reports)))


def early_reports_score(values: np.ndarray, frac: float = LOG_PHASE_FRAC) -> float:
    """Mean of the finite ``values`` among the first ``max(1, ceil(frac * n))`` reports (``n``
    = every report, measured or not; ``values`` in step order)."""
    values = np.asarray(values, dtype=float)
    return _finite_mean(values[:_phase_length(len(values), frac)])


def late_reports_score(values: np.ndarray, frac: float = LOG_PHASE_FRAC) -> float:
    """Mean of the finite ``values`` among the last ``max(1, ceil(frac * n))`` reports (see
    :func:`early_reports_score`)."""
    values = np.asarray(values, dtype=float)
    return _finite_mean(values[-_phase_length(len(values), frac):])


def score(steps: np.ndarray, values: np.ndarray, kind: str = "final",
          last_frac: float = FINAL_FRAC) -> float:
    """One curve's score of ``kind`` (:data:`SCORE_KINDS`): ``final`` and ``best`` use
    ``last_frac``, ``early`` and ``late`` :data:`TREND_FRAC`. ``ValueError`` for another
    kind."""
    if kind == "final":
        return final_score(steps, values, last_frac)
    if kind == "area":
        return area_score(values)
    if kind == "early":
        return early_score(steps, values)
    if kind == "late":
        return late_score(steps, values)
    if kind == "best":
        return best_window_score(steps, values, last_frac)
    raise ValueError(f"unknown score kind {kind!r}")


def seed_scores(frame: pd.DataFrame, metric: str, kind: str = "final",
                last_frac: float = FINAL_FRAC) -> np.ndarray:
    """:func:`score` of every trial in ``frame`` on its reports where ``metric`` is finite,
    shape ``(n_trials with a value,)``, in ``trial_id`` order.

    ``frame``: rows of the wide per-report frame (:class:`analysis.load.results.Results`), usually
    one condition's (:func:`analysis.load.results.select_condition`). Trials without a finite value
    are left out; an absent ``metric`` gives an empty array. Since the curve is the measured
    reports only, the windows are set by the steps where the metric has a value.
    """
    if frame.empty or metric not in frame.columns:
        return np.empty(0)
    out = []
    for _, trial in frame.groupby("trial_id"):
        trial = trial.sort_values("step")
        trial = trial[np.isfinite(trial[metric].astype(float))]
        if trial.empty:
            continue
        out.append(score(trial["step"].to_numpy(float), trial[metric].to_numpy(float), kind,
                         last_frac))
    return np.asarray(out, dtype=float)


def final_performance(wide: pd.DataFrame, metric: str = "eval/return_mean",
                      last_frac: float = FINAL_FRAC) -> pd.DataFrame:
    """Per trial, :func:`final_score` of ``metric`` over all its reports.

    ``wide``: the wide per-report frame. Returns one row per trial (in order of appearance):
    the id columns, ``last_step`` (environment steps), ``reports`` (rows in the final window)
    and ``final`` (metric units; NaN if the metric is NaN throughout the window). Unlike
    :func:`seed_scores`, the window is set by every report of the trial, measured or not.
    """
    if metric not in wide.columns:
        return pd.DataFrame(columns=[*ID_COLUMNS, "last_step", "reports", "final"])
    rows = []
    for _, group in wide.groupby("trial_id", sort=False):
        steps = group["step"].to_numpy()
        values = group[metric].to_numpy(dtype=float)
        record = {key: group[key].iloc[0] for key in ID_COLUMNS}
        record.update(last_step=int(steps.max()), reports=int(final_window(steps, last_frac).sum()),
                      final=final_score(steps, values, last_frac))
        rows.append(record)
    return pd.DataFrame(rows)
