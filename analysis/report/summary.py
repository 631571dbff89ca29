"""tab:summary as text: the Markdown table (``summary.md``), the LaTeX ``tabular``
(``summary.tex``) and the tests behind it (the report's "tab:summary's tests"), from the frames
of :mod:`analysis.claims.summary`."""

from __future__ import annotations

import pandas as pd

from analysis.report.markdown import number, table
from tune_configs.figures import ALGORITHM_LABELS, DOMAIN_LABELS, SUMMARY_VARIANTS


def _row_label(domain: str, noise: float) -> str:
    return f"{DOMAIN_LABELS.get(domain, domain)}, {noise:.0%}"


def summary_markdown(cells: pd.DataFrame) -> str:
    """:func:`analysis.claims.summary.summary_table` as Markdown: per variant our cell (marked
    agree / differ) and the paper's, then how many compared cells agree."""
    header = ["Domain & noise"]
    for variant in SUMMARY_VARIANTS:
        header += [f"{ALGORITHM_LABELS[variant]}: ours", "paper"]
    rows = []
    for (domain, noise), group in cells.groupby(["domain", "noise"], sort=False):
        row_cells = [_row_label(domain, noise)]
        for variant in SUMMARY_VARIANTS:
            row = group[group["variant"] == variant].iloc[0]
            mark = ("⬜ not compared" if row["ours"] == "missing" else
                    "✅ agrees" if row["agrees"] else "❌ differs")
            note = f" ({row['note']})" if row["note"] else ""
            row_cells += [f"{row['ours']}{note} {mark}", row["paper"]]
        rows.append(row_cells)
    agree = int(cells["agrees"].sum())
    compared = int((cells["ours"] != "missing").sum())
    return (table(header, rows) + "\n"
            f"{agree} of {compared} compared cells agree with the paper "
            f"({len(cells) - compared} of {len(cells)} not compared: no data).\n")


def _latex_escape(text: str) -> str:
    return text.replace("%", r"\%").replace("&", r"\&").replace("_", r"\_")


def summary_latex(cells: pd.DataFrame) -> str:
    """:func:`analysis.claims.summary.summary_table` as a LaTeX ``tabular``: per row, our
    cells then the paper's; agreeing cells carry ``\\checkmark``."""
    names = " & ".join(_latex_escape(ALGORITHM_LABELS[v]) for v in SUMMARY_VARIANTS)
    lines = [
        r"\begin{tabular}{|l|l|c|c|c|}",
        r"\hline",
        rf"Domain \& noise & & {names} \\",
        r"\hline",
    ]
    for (domain, noise), group in cells.groupby(["domain", "noise"], sort=False):
        ours, paper = [], []
        for variant in SUMMARY_VARIANTS:
            row = group[group["variant"] == variant].iloc[0]
            mark = r" \checkmark" if row["agrees"] else ""
            ours.append(_latex_escape(row["ours"]) + mark)
            paper.append(_latex_escape(row["paper"]))
        label = _latex_escape(_row_label(domain, noise))
        lines.append(rf"{label} & ours & " + " & ".join(ours) + r" \\")
        lines.append(r" & paper & " + " & ".join(paper) + r" \\")
        lines.append(r"\hline")
    lines.append(r"\end{tabular}")
    return "\n".join(lines) + "\n"


def comparisons_markdown(comparisons: pd.DataFrame) -> str:
    """:func:`analysis.claims.summary.summary_comparisons` as a Markdown table (means in return
    units, p one-sided)."""
    if comparisons.empty:
        return "No tests could be run.\n"
    header = ["domain", "noise", "size", "variant", "baseline", "n (var/base)",
              "final mean (var/base)", "Welch t", "p", "outcome"]
    rows = [[DOMAIN_LABELS.get(r["domain"], r["domain"]), f"{r['noise']:.0%}", r["pretrain_size"],
             ALGORITHM_LABELS[r["variant"]], ALGORITHM_LABELS[r["baseline"]],
             f"{r['n_variant']}/{r['n_baseline']}",
             f"{number(r['mean_variant'])}/{number(r['mean_baseline'])}", number(r["t"]),
             number(r["p"]), r["outcome"]] for _, r in comparisons.iterrows()]
    return table(header, rows)
