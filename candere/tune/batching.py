"""Seed groups: one Tune trial runs several seeds of one condition as one batched run.

:func:`group_seeds` turns the per-seed trial list of a grid (after ``--seeds`` and ``--only``)
into trials of up to ``per_trial`` seeds each: consecutive seeds of the same condition (every
config key but ``seed`` equal) share a trial, whose config keeps the first seed as ``seed``
and lists all of them under ``lane_seeds`` (an orchestration key of
:mod:`candere.tune.trainable`, which then builds a :class:`candere.batched.BatchedRun`). A group of
one seed stays a plain single-seed trial, so ``per_trial=1`` is exactly the per-seed grid.
Each iteration of a batched trial reports every seed's metrics under ``lanes/<seed>``;
``analysis.load`` splits them into one per-seed trial each (docs/orchestration.md).
"""

from __future__ import annotations

import json

LANE_SEEDS = "lane_seeds"
"""Tune config key listing the seeds of a batched trial (the first is also ``seed``)."""
LANES = "lanes"
"""Result key of a batched trial: ``{str(seed): that seed's metrics}``."""


def condition_key(config: dict) -> str:
    """Everything of a trial config but its seed(s), as a canonical string."""
    return json.dumps({k: v for k, v in config.items() if k not in ("seed", LANE_SEEDS)},
                      sort_keys=True)


def group_seeds(trials: list[dict], per_trial: int) -> list[dict]:
    """Trials of up to ``per_trial`` seeds of one condition each, in the order of first
    appearance; ``per_trial`` < 1 is a ``ValueError``."""
    if int(per_trial) != per_trial or per_trial < 1:
        raise ValueError(f"seeds per trial must be an integer >= 1, got {per_trial}")
    if per_trial == 1:
        return [dict(t) for t in trials]
    by_condition: dict[str, list[dict]] = {}
    for config in trials:
        by_condition.setdefault(condition_key(config), []).append(config)
    grouped = []
    for configs in by_condition.values():
        for start in range(0, len(configs), per_trial):
            chunk = configs[start:start + per_trial]
            config = dict(chunk[0])
            if len(chunk) > 1:
                config[LANE_SEEDS] = [int(c["seed"]) for c in chunk]
            grouped.append(config)
    return grouped


def trial_seeds(config: dict) -> list[int]:
    """The seeds a trial config runs: its ``lane_seeds``, or its one ``seed``."""
    if config.get(LANE_SEEDS):
        return [int(s) for s in config[LANE_SEEDS]]
    return [int(config.get("seed", 0))]
