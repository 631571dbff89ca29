"""Seed groups: one Tune trial runs several seeds of one condition as one batched run.

:func:`group_seeds` turns the per-seed trial list of a grid (after ``--seeds`` and ``--only``)
into trials of up to ``per_trial`` seeds each: consecutive seeds of the same condition (every
config key but ``seed`` equal) share a trial, whose config keeps the first seed as ``seed``
and lists all of them under ``lane_seeds`` (an orchestration key of
:mod:`candere.tune.trainable`, which then builds a :class:`candere.runs.batched.BatchedRun`). A group of
one seed stays a plain single-seed trial, so ``per_trial=1`` runs the per-seed grid. Trials are
handed out seed round by seed round across conditions, so a grid stopped part way has run the
same seeds of every condition.
Each iteration of a batched trial reports every seed's metrics under ``lanes/<seed>``;
``analysis.load.results`` splits them into one per-seed trial each (docs/orchestration.md).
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
    """Trials of up to ``per_trial`` seeds of one condition each, handed out in rounds: the
    first group of every condition (conditions in the order of first appearance), then the
    second group of every condition, and so on; ``per_trial`` < 1 is a ``ValueError``.

    The rounds make every prefix of the list a balanced design: a grid of one seed per trial
    (the paper's widths) that is stopped part way has run the same seeds of every condition,
    so what it finished can be compared, instead of all seeds of the first algorithm and none
    of the last."""
    if int(per_trial) != per_trial or per_trial < 1:
        raise ValueError(f"seeds per trial must be an integer >= 1, got {per_trial}")
    by_condition: dict[str, list[dict]] = {}
    for config in trials:
        by_condition.setdefault(condition_key(config), []).append(config)
    groups_by_condition = []
    for configs in by_condition.values():
        groups = []
        for start in range(0, len(configs), per_trial):
            chunk = configs[start:start + per_trial]
            config = dict(chunk[0])
            if len(chunk) > 1:
                config[LANE_SEEDS] = [int(c["seed"]) for c in chunk]
            groups.append(config)
        groups_by_condition.append(groups)
    rounds = max((len(groups) for groups in groups_by_condition), default=0)
    return [groups[index] for index in range(rounds) for groups in groups_by_condition
            if index < len(groups)]


def trial_seeds(config: dict) -> list[int]:
    """The seeds a trial config runs: its ``lane_seeds``, or its one ``seed``."""
    if config.get(LANE_SEEDS):
        return [int(s) for s in config[LANE_SEEDS]]
    return [int(config.get("seed", 0))]
