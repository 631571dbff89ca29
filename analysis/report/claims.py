"""The claims as report text: the tests behind them (the report's "Beside the rule"), from
the frames of :mod:`analysis.claims.beside`."""

from __future__ import annotations

import math

import pandas as pd

from analysis.report.markdown import MISSING, interval, number, table

TESTS_HEADER = ("claim", "A", "B", "n (A/B)", "mean (A/B)", "IQM A [95%]", "IQM B [95%]",
                "P(A>B) [90%]", "Welch says", "P(A>B) says", "observed diff", "MDD (0.05, 0.8)")


def tests_markdown(tests: pd.DataFrame) -> str:
    """``claim_tests.csv`` as a Markdown table: groups, n, mean, IQM [95 %], P(X > Y) [90 %],
    what Welch and P(X > Y) say, and the MDD against the observed difference (score units)."""
    if tests.empty:
        return "No claim ran a test.\n"
    rows = []
    for _, r in tests.iterrows():
        flag = " ⚠" if r["agree"] is False or r["agree"] == 0.0 else ""
        rows.append([r["claim"], r["a"], r["b"], f"{r['n_a']}/{r['n_b']}",
                     f"{number(r['mean_a'])}/{number(r['mean_b'])}",
                     interval(r["iqm_a"], r["iqm_a_low"], r["iqm_a_high"]),
                     interval(r["iqm_b"], r["iqm_b_low"], r["iqm_b_high"]),
                     interval(r["poi"], r["poi_low"], r["poi_high"]), r["welch"],
                     f"{r['poi_says'] or MISSING}{flag}", number(r["diff"]), number(r["mdd"])])
    return table(TESTS_HEADER, rows)


def beside_text(row: dict) -> str:
    """The claims table's "beside the rule" cell of one ``claims.csv`` row: ``"MDD 312
    (observed 150)"`` or the reason there is none, and a warning where Welch and P(X > Y)
    disagree; empty for a row without those columns."""
    if "mdd" not in row:
        return ""
    mdd = row["mdd"]
    if isinstance(mdd, float) and math.isfinite(mdd):
        text = f"MDD {number(mdd)} (observed {number(row['observed_diff'])})"
    else:
        text = f"no MDD: {row['mdd_note']}"
    if row.get("welch_vs_poi") == "disagree":
        text += "; ⚠ Welch and P(X>Y) disagree"
    return text
