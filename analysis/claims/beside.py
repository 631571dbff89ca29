"""The bimodal statistics beside each claim's rule: IQM, P(X > Y), detectable differences.

A claim is decided by its check (:mod:`analysis.claims.checks`: one-sided Welch at p < 0.05, etc.);
nothing here changes a status. For every test a check ran (:class:`analysis.claims.checks.TTest`)
:func:`ttest_rows` gives one row of ``claim_tests.csv``: the groups' means, SDs and IQMs (95 %
bootstrap intervals), P(X > Y) with its stratified bootstrap interval at ``1 - 2 alpha`` (90 %:
5 % on each side, the level of the one-sided Welch test), what each of Welch and P(X > Y) says
(:data:`analysis.scores.bimodal.DIRECTIONS`), and the minimum detectable difference (MDD) at ``alpha``
and power 0.8. :func:`claim_columns` sums these up per claim for ``claims.csv``: the largest
MDD of the claim's tests (a claim needs every test, so its least powered one bounds what it can
detect) and whether Welch and P(X > Y) disagree on any pair.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from analysis.claims.checks import Claim, ClaimData, ClaimResult, TTest, claims_frame, run_checks
from analysis.scores import bimodal
from analysis.scores.stats import welch_greater

CLAIM_COLUMNS = ("tests", "mdd", "mdd_test", "observed_diff", "mdd_note", "welch_vs_poi",
                 "disagreement")
"""Columns :func:`claim_columns` adds to ``claims.csv`` (``docs/analysis.md``)."""


TEST_COLUMNS = ("claim", "a", "b", "units", "n_a", "n_b", "mean_a", "mean_b", "sd_a", "sd_b",
                "iqm_a", "iqm_a_low", "iqm_a_high", "p", "p_reverse", "welch", "diff", "iqm_b",
                "iqm_b_low", "iqm_b_high", "poi", "poi_low", "poi_high", "poi_says", "agree",
                "poi_confidence", "mdd", "mdd_normal", "mdd_note")
"""Columns of ``claim_tests.csv`` (:func:`ttest_rows`), also when no claim ran a test."""


def _sd(values: np.ndarray) -> float:
    return float(np.std(values, ddof=1)) if values.size >= 2 else math.nan


def pair_statistics(a: np.ndarray, b: np.ndarray | None, p: float, p_reverse: float,
                    alpha: float = 0.05, n_resamples: int = 2000, seed: int = 0) -> dict:
    """The statistics beside one test of per-seed scores ``a`` ``(n,)`` against ``b``
    ``(m,)`` (``None``: a one-sample test of ``a`` against 0) whose one-sided p-values are
    ``p`` and ``p_reverse``: the columns of ``claim_tests.csv`` after the names (``docs/
    analysis.md``, "Beside the rule"). Means, SDs, IQMs, ``diff`` and MDDs are in the scores'
    units, P(X > Y) in [0, 1]; a group of fewer than 2 seeds gives NaN intervals and MDD."""
    a = np.asarray(a, dtype=float)
    b = None if b is None else np.asarray(b, dtype=float)
    confidence = 1.0 - 2.0 * alpha
    iqm_a = bimodal.iqm_interval(a, 0.95, n_resamples, seed)
    row = {"n_a": int(a.size), "n_b": 0 if b is None else int(b.size),
           "mean_a": float(a.mean()), "mean_b": 0.0 if b is None else float(b.mean()),
           "sd_a": _sd(a), "sd_b": math.nan if b is None else _sd(b),
           "iqm_a": iqm_a[0], "iqm_a_low": iqm_a[1], "iqm_a_high": iqm_a[2],
           "p": p, "p_reverse": p_reverse, "welch": bimodal.p_direction(p, p_reverse, alpha)}
    row["diff"] = row["mean_a"] - row["mean_b"]
    if b is None:
        row.update(iqm_b=math.nan, iqm_b_low=math.nan, iqm_b_high=math.nan, poi=math.nan,
                   poi_low=math.nan, poi_high=math.nan, poi_says="", agree=math.nan)
    else:
        iqm_b = bimodal.iqm_interval(b, 0.95, n_resamples, seed)
        poi = bimodal.poi_interval(a, b, confidence, n_resamples, seed)
        says = bimodal.interval_direction(poi[1], poi[2], 0.5)
        row.update(iqm_b=iqm_b[0], iqm_b_low=iqm_b[1], iqm_b_high=iqm_b[2], poi=poi[0],
                   poi_low=poi[1], poi_high=poi[2], poi_says=says, agree=says == row["welch"])
    row["poi_confidence"] = confidence
    if a.size < 2 or (b is not None and b.size < 2):
        row.update(mdd=math.nan, mdd_normal=math.nan, mdd_note="fewer than 2 seeds in a group")
        return row
    sds = (row["sd_a"], row["n_a"]) + (() if b is None else (row["sd_b"], row["n_b"]))
    row["mdd"] = bimodal.min_detectable_difference(*sds, alpha=alpha)
    row["mdd_normal"] = bimodal.min_detectable_difference_normal(*sds, alpha=alpha)
    row["mdd_note"] = "" if math.isfinite(row["mdd"]) else "no spread in any group: t undefined"
    return row


def ttest_rows(claim_id: str, tests: Sequence[TTest], alpha: float = 0.05,
               n_resamples: int = 2000, seed: int = 0) -> list[dict]:
    """One row per test of a claim: ``claim``, ``a``, ``b`` (the groups' names; ``b`` =
    ``"0 (one-sample)"`` for a one-sample test), ``units`` (the metric), then
    :func:`pair_statistics`."""
    return [{"claim": claim_id, "a": test.a_name, "b": test.b_name or "0 (one-sample)",
             "units": test.units,
             **pair_statistics(test.a, test.b, test.p, test.p_reverse, alpha, n_resamples, seed)}
            for test in tests]


SUMMARY_COLUMNS = ("iqm_variant", "iqm_baseline", "p_reverse", "poi", "poi_low", "poi_high",
                   "welch", "poi_says", "agree", "mdd")
"""Columns :func:`summary_beside` adds to ``summary_tests.csv``."""


def summary_beside(comparisons: pd.DataFrame, finals: pd.DataFrame, alpha: float = 0.05,
                   n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """``comparisons`` (:func:`analysis.claims.summary.summary_comparisons`, one row per variant,
    size and baseline) with :data:`SUMMARY_COLUMNS` from the same per-seed finals
    (:func:`analysis.scores.per_seed.final_performance`): the IQMs, P(variant > baseline) with its
    ``1 - 2 alpha`` interval, what Welch and P say, whether they agree, and the MDD (return
    units); ``p_reverse`` is the one-sided Welch p that the baseline is higher. Rows with a
    group of fewer than 2 seeds get NaN (``agree`` NaN)."""
    from analysis.load.results import select_condition
    from tune_configs.figures import FIGURES

    conditions = {(p.fixed["domain"], p.fixed["noise"], p.fixed["pretrain_size"]):
                  {c["algorithm"]: c for c in p.conditions()} for p in FIGURES["tab:summary"].panels}
    extra = []
    for _, row in comparisons.iterrows():
        by_algorithm = conditions[(row["domain"], row["noise"], row["pretrain_size"])]
        groups = []
        for algorithm in (row["variant"], row["baseline"]):
            values = select_condition(finals, by_algorithm[algorithm])["final"].to_numpy(float)
            groups.append(values[np.isfinite(values)])
        if min(g.size for g in groups) < 2:
            extra.append({k: math.nan for k in SUMMARY_COLUMNS})
            continue
        _, p_reverse = welch_greater(groups[1], groups[0])
        stats_ = pair_statistics(groups[0], groups[1], row["p"], p_reverse, alpha, n_resamples, seed)
        extra.append({"iqm_variant": stats_["iqm_a"], "iqm_baseline": stats_["iqm_b"],
                      **{k: stats_[k] for k in SUMMARY_COLUMNS[2:]}})
    frame = pd.DataFrame(extra, columns=list(SUMMARY_COLUMNS), index=comparisons.index)
    return pd.concat([comparisons, frame], axis=1)


def summary_disagreements(beside: pd.DataFrame) -> list[str]:
    """One line per tab:summary test of :func:`summary_beside` where Welch and P(variant >
    baseline) disagree: ``"doorkey 30% N=12 candere_coach vs deep_coach: Welch higher
    (p=0.01), P neither (0.7 [0.45, 0.9])"``."""
    if beside.empty or "agree" not in beside:
        return []
    rows = beside[beside["agree"].map(lambda v: v is False or v is np.False_)]
    return [f"{r['domain']} {r['noise']:.0%} N={r['pretrain_size']} {r['variant']} vs "
            f"{r['baseline']}: Welch {r['welch']} (p={_number(r['p'])}, reverse p="
            f"{_number(r['p_reverse'])}), P(X>Y) {r['poi_says']} "
            f"({_number(r['poi'])} [{_number(r['poi_low'])}, {_number(r['poi_high'])}])"
            for _, r in rows.iterrows()]


def _number(value: float) -> str:
    """A p-value or P(X > Y) (both in [0, 1]) in the ``disagreement`` text: 3 significant
    digits, ``-`` when missing (:func:`analysis.report.markdown.number` agrees below 10)."""
    return f"{value:.3g}" if isinstance(value, float) and math.isfinite(value) else "-"


def disagreement_text(row: dict) -> str:
    """One pair's disagreement: ``"A vs B: Welch higher (p=0.01), P(X>Y) neither (0.71 [0.45,
    0.93])"``."""
    return (f"{row['a']} vs {row['b']}: Welch {row['welch']} (p={_number(row['p'])}, reverse "
            f"p={_number(row['p_reverse'])}), P(X>Y) {row['poi_says']} ({_number(row['poi'])} "
            f"[{_number(row['poi_low'])}, {_number(row['poi_high'])}])")


def claim_columns(result: ClaimResult, rows: Sequence[dict]) -> dict:
    """The :data:`CLAIM_COLUMNS` of one claim from its check's result and :func:`ttest_rows`:
    ``tests`` (how many), ``mdd`` (the largest MDD of its tests, score units), ``mdd_test``
    (which), ``observed_diff`` (that test's observed difference of means), ``mdd_note`` (why
    ``mdd`` is NaN, or which parts have no test), ``welch_vs_poi`` (``agree`` / ``disagree``
    over its two-group tests; empty without one) and ``disagreement`` (the pairs that do)."""
    out = {"tests": len(rows), "mdd": math.nan, "mdd_test": "", "observed_diff": math.nan,
           "mdd_note": "", "welch_vs_poi": "", "disagreement": ""}
    finite = [r for r in rows if math.isfinite(r["mdd"])]
    if finite:
        worst = max(finite, key=lambda r: r["mdd"])
        out.update(mdd=worst["mdd"], mdd_test=f"{worst['a']} vs {worst['b']}",
                   observed_diff=worst["diff"])
    notes = list(result.untested)
    if not rows:
        notes = (["claim missing: no test ran (too few seeds or no results)"]
                 if result.status == "missing" else notes or ["no test"])
    elif not finite:
        notes = ["no spread in any group: t undefined", *notes]
    out["mdd_note"] = "; ".join(notes)
    paired = [r for r in rows if r["poi_says"]]
    if paired:
        against = [r for r in paired if not r["agree"]]
        out["welch_vs_poi"] = "disagree" if against else "agree"
        out["disagreement"] = " | ".join(disagreement_text(r) for r in against)
    return out


def check_claims_beside(claims: Sequence[Claim], data: ClaimData, n_resamples: int = 2000,
                        seed: int = 0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run every check once; returns ``(claims, tests)``: the claims frame of
    :func:`analysis.claims.checks.check_claims` with :data:`CLAIM_COLUMNS` added, and one row per
    test (:func:`ttest_rows`, ``claim_tests.csv``)."""
    results = run_checks(claims, data)
    frame = claims_frame(claims, results)
    extra, all_rows = [], []
    for claim, result in zip(claims, results, strict=True):
        rows = ttest_rows(claim.id, result.tests, data.alpha, n_resamples, seed)
        extra.append(claim_columns(result, rows))
        all_rows += rows
    frame = pd.concat([frame, pd.DataFrame(extra, columns=list(CLAIM_COLUMNS))], axis=1)
    return frame, pd.DataFrame(all_rows, columns=list(TEST_COLUMNS))
