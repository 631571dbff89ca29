"""``python -m analysis.run_logs FILE... [--csv OUT]``: summarise runs of ``python -m candere.run``.

Diagnostic runs outside a Tune grid (a setting no figure varies, such as
``--set pretrain_sampler=mixed_policy``) write one JSON line per report with ``--out``. Files
named ``<condition>_s<seed>.jsonl`` are grouped by ``<condition>``; each group gets one row:
the final return of every seed (mean ``eval/return_mean`` over the last 10 % of its reports,
the rule of ``docs/analysis.md``), their mean, the area (mean over all reports), and the mean
of a few filter metrics over the first and the last 30 % of the reports.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

TRACKED = ("filter/pure_ratio", "filter/classifier_accuracy", "filter/pure_ratio_true_positive",
           "filter/pure_ratio_true_negative")
"""Filter metrics shown early and late (NaN where a run did not record them)."""

_SEED = re.compile(r"^(?P<condition>.+)_s(?P<seed>\d+)$")


def read_run_log(path: str | Path) -> pd.DataFrame:
    """One run's JSON lines as a frame, one row per report, in step order."""
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    if not rows:
        raise ValueError(f"{path}: no report lines")
    return pd.DataFrame(rows).sort_values("env/steps").reset_index(drop=True)


def summarise(paths: list[str | Path], last_frac: float = 0.1, phase_frac: float = 0.3) -> pd.DataFrame:
    """One row per condition; see the module docstring for the columns."""
    groups: dict[str, dict[int, pd.DataFrame]] = {}
    for path in paths:
        match = _SEED.match(Path(path).stem)
        if match is None:
            raise ValueError(f"{path}: expected a name <condition>_s<seed>.jsonl")
        groups.setdefault(match["condition"], {})[int(match["seed"])] = read_run_log(path)
    rows = []
    for condition, runs in sorted(groups.items()):
        finals, areas = [], []
        early = {key: [] for key in TRACKED}
        late = {key: [] for key in TRACKED}
        for seed in sorted(runs):
            frame = runs[seed]
            returns = frame["eval/return_mean"].to_numpy(dtype=float)
            n_last = max(1, int(np.ceil(last_frac * len(returns))))
            finals.append(float(np.nanmean(returns[-n_last:])))
            areas.append(float(np.nanmean(returns)))
            n_phase = max(1, int(np.ceil(phase_frac * len(frame))))
            for key in TRACKED:
                values = frame[key].to_numpy(dtype=float) if key in frame else np.full(len(frame), np.nan)
                early[key].append(np.nanmean(values[:n_phase]) if np.isfinite(values[:n_phase]).any()
                                  else np.nan)
                late[key].append(np.nanmean(values[-n_phase:]) if np.isfinite(values[-n_phase:]).any()
                                 else np.nan)
        row = {"condition": condition, "seeds": len(runs),
               "final_per_seed": " / ".join(f"{v:.0f}" for v in finals),
               "final_mean": float(np.mean(finals)), "area_mean": float(np.mean(areas))}
        for key in TRACKED:
            short = key.removeprefix("filter/")
            row[f"{short}_early"] = float(np.mean(early[key]))
            row[f"{short}_late"] = float(np.mean(late[key]))
        rows.append(row)
    return pd.DataFrame(rows)


def markdown(table: pd.DataFrame) -> str:
    """The table as a markdown pipe table, numbers to three significant digits."""
    def cell(value) -> str:
        return f"{value:.3g}" if isinstance(value, float) else str(value)

    lines = ["| " + " | ".join(table.columns) + " |", "|" + " --- |" * len(table.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the summary as markdown; ``--csv`` also writes it."""
    parser = argparse.ArgumentParser(prog="python -m analysis.run_logs", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("files", nargs="+")
    parser.add_argument("--csv", default=None, help="also write the table here")
    args = parser.parse_args(argv)
    try:
        table = summarise(args.files)
    except (ValueError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.csv:
        table.to_csv(args.csv, index=False, float_format="%.4g")
    print(markdown(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
