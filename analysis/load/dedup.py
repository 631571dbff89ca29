"""Deduplication rules 2 and 3 of :mod:`analysis.load.results` and the warnings that compare copies.

Rule 2: one ``trial_id`` in several trial folders is counted once. Rule 3: one condition + seed
+ planned horizon in several experiments is counted once, and where the copies differ at the
steps both reported a warning says so. Also: an experiment whose trials ran more than one
commit.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.load.columns import STEP
from candere.metrics import METRICS
from tune_configs.figures import CONDITION_KEYS


def mixed_commit_warnings(trials: pd.DataFrame) -> list[str]:
    """One warning per experiment whose trials ran more than one commit of the code.

    ``trials`` has columns ``experiment`` and ``commits`` (each a list of the commits seen in
    one trial's rows; empty for results written before commits were recorded)."""
    out = []
    for experiment, group in trials.groupby("experiment", sort=True):
        seen = sorted({c for commits in group["commits"] for c in commits})
        if len(seen) > 1:
            out.append(f"experiment {experiment} mixes {len(seen)} versions of the code "
                       f"({', '.join(c[:12] for c in seen)}): a resumed grid ran changed code")
    return out


def mark_duplicates(trials: pd.DataFrame, warnings: list[str]) -> None:
    """Apply dedup rules 2 and 3 in place on ``trials['status']``."""
    used = trials["status"] == "used"
    ranked = trials[used].assign(path_key=trials["path"]).sort_values(
        ["rows", "last_step", "path_key"], ascending=[False, False, False]
    )
    for trial_id, group in ranked.groupby("trial_id", sort=False):
        for index in group.index[1:]:
            trials.loc[index, "status"] = "duplicate trial"
            warnings.append(
                f"{trials.loc[index, 'path']}: trial {trial_id} also in "
                f"{trials.loc[group.index[0], 'path']} (more iterations); this copy ignored"
            )
    used = trials["status"] == "used"
    # A trial planned for another horizon (another preset's steps) is another run, not a
    # longer copy: a 30k-step seed must not replace the same seed's 15k-step trial.
    key_cols = [*CONDITION_KEYS, "seed", "target_steps"]
    ranked = trials[used].sort_values(
        ["last_step", "rows", "experiment"], ascending=[False, False, True]
    )
    keyed = pd.Series([repr(tuple(row)) for row in ranked[key_cols].itertuples(index=False)],
                      index=ranked.index)
    trials["duplicate_of"] = -1
    for _, group in ranked.groupby(keyed, sort=False):
        best = group.index[0]
        for index in group.index[1:]:
            trials.loc[index, "status"] = "duplicate seed"
            trials.loc[index, "duplicate_of"] = best
            warnings.append(
                f"{trials.loc[index, 'path']}: same condition and seed as "
                f"{trials.loc[best, 'path']} (more env steps); counted once"
            )


def disagreeing_duplicate_warnings(trials: pd.DataFrame, frames: list[pd.DataFrame]) -> list[str]:
    """One warning per ``duplicate seed`` trial whose reports differ from the counted copy's
    at the environment steps both reported (every metric of :data:`METRICS` but ``time/*``,
    NaN equal to NaN). ``trials``: after :func:`mark_duplicates` (``duplicate_of``: the
    index of the counted copy); ``frames``: each trial's report frame, by ``trials['order']``."""
    out = []
    for index in trials.index[trials["status"] == "duplicate seed"]:
        best = trials.loc[index, "duplicate_of"]
        mine = frames[int(trials.loc[index, "order"])]
        kept = frames[int(trials.loc[best, "order"])]
        metrics = [m for m in METRICS if m != STEP and not m.startswith("time/")
                   and m in mine.columns and m in kept.columns]
        both = mine[[STEP, *metrics]].merge(kept[[STEP, *metrics]], on=STEP, suffixes=("", "@kept"))
        if both.empty:
            continue
        differ = []
        for metric in metrics:
            a, b = both[metric].to_numpy(float), both[f"{metric}@kept"].to_numpy(float)
            rows = np.flatnonzero(~((a == b) | (np.isnan(a) & np.isnan(b))))
            differ += [(both[STEP].iloc[r], metric, a[r], b[r]) for r in rows]
        if differ:
            step, metric, a, b = min(differ, key=lambda d: d[0])
            out.append(
                f"{trials.loc[index, 'path']}: same condition and seed as "
                f"{trials.loc[best, 'path']}, but {len(differ)} of {len(both) * len(metrics)} "
                f"values at their {len(both)} common steps differ (first: {metric} at step "
                f"{int(step)}: {a:.6g} here, {b:.6g} counted); different code or settings?"
            )
    return out
