"""Where a grid's hours went: the trials' ``time/*`` seconds summed per experiment and algorithm.

Each report of a run carries the seconds its window spent per part (candere.metrics:
``time/setup_seconds``, ``time/env_seconds``, ``time/update_seconds``, ``time/filter_seconds``,
``time/eval_seconds``, ``time/report_seconds`` and the window's whole ``time/window_seconds``);
a seed of a batched trial reports its share, so sums over the per-seed rows are trial
seconds. Results written before the split existed have none of these columns and give an
empty table.
"""

from __future__ import annotations

import pandas as pd

from analysis.report.markdown import number
from analysis.report.markdown import table as markdown_table

PARTS = {"setup": "time/setup_seconds", "env steps": "time/env_seconds",
         "update": "time/update_seconds", "filter": "time/filter_seconds",
         "evaluation": "time/eval_seconds", "reporting": "time/report_seconds"}
"""Table column -> metric summed."""
WINDOW = "time/window_seconds"


def time_split(wide: pd.DataFrame) -> pd.DataFrame:
    """Hours per part, per experiment and algorithm, from the wide frame of
    :func:`analysis.load.results.load_results` (one row per trial and report).

    Columns: ``experiment``, ``algorithm``, ``hours`` (setup + windows + reporting: the time
    the trials measured, in trial-hours, i.e. CPU-hours at one thread per trial), then one
    column per :data:`PARTS` key and ``other`` (the windows' untimed rest), each as a share of
    ``hours``. Rows with no time metrics are left out; no rows: an empty frame.
    """
    columns = ["experiment", "algorithm", "hours", *PARTS, "other"]
    if WINDOW not in wide.columns or wide[WINDOW].isna().all():
        return pd.DataFrame(columns=columns)
    timed = wide[wide[WINDOW].notna()]
    sums = timed.groupby(["experiment", "algorithm"])[[*PARTS.values(), WINDOW]].sum(min_count=1)
    sums = sums.fillna(0.0)
    window_parts = [PARTS[p] for p in ("env steps", "update", "filter", "evaluation")]
    total = sums[PARTS["setup"]] + sums[WINDOW] + sums[PARTS["reporting"]]
    out = pd.DataFrame({"hours": total / 3600.0})
    for name, metric in PARTS.items():
        out[name] = sums[metric] / total
    out["other"] = (sums[WINDOW] - sums[window_parts].sum(axis=1)) / total
    return out.reset_index()[columns]


def time_split_markdown(table: pd.DataFrame) -> str:
    """:func:`time_split` as a Markdown table (hours by :func:`analysis.report.markdown.number`,
    shares in percent); a line saying so when it is empty."""
    if table.empty:
        return "No time split in these results (written before the `time/*` seconds existed).\n"
    header = ["experiment", "algorithm", "trial-hours", *PARTS, "other"]
    rows = [[row["experiment"], row["algorithm"], number(row["hours"]),
             *(f"{row[name]:.0%}" for name in (*PARTS, "other"))] for _, row in table.iterrows()]
    return markdown_table(header, rows)
