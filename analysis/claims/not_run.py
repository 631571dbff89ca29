"""Claims whose conditions were not run: which, and the command that runs them.

A claim is *not run* when its check is ``missing`` only because conditions it reads have no
trial at all in the loaded results (:attr:`analysis.claims.checks.ClaimResult.absent`), not
because a condition has too few seeds. ``claims.csv`` keeps the check's ``missing`` status and
evidence; the report shows such a claim as ``not run`` with the ``python -m candere.tune``
command of its figure, filtered with ``--only`` to the absent conditions.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import pandas as pd

from analysis.claims.checks import Claim, ClaimData, run_checks
from tune_configs.figures import CONDITION_KEYS, FIGURES


def _value_text(value: object) -> str:
    """A condition value as ``--only`` takes it: ``none`` for an unlimited budget, numbers
    without a trailing ``.0``."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "none"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _key(condition: dict) -> tuple[str, ...]:
    return tuple(_value_text(condition.get(key)) for key in CONDITION_KEYS)


def only_filters(source: str, absent: Sequence[dict]) -> list[str]:
    """``--only KEY=V1,V2`` filters that narrow figure ``source``'s conditions down to those
    of ``absent``: condition keys in :data:`~tune_configs.figures.CONDITION_KEYS` order, each
    added while the conditions left hold one that is not absent and the key's absent values
    are fewer than theirs; values in the figure's order."""
    left = FIGURES[source].conditions() if source in FIGURES else list(absent)
    wanted_keys = {_key(c) for c in absent}
    filters = []
    for key in CONDITION_KEYS:
        if all(_key(c) in wanted_keys for c in left):
            break
        every = list(dict.fromkeys(_value_text(c.get(key)) for c in left))
        wanted = {_value_text(c.get(key)) for c in absent}
        if wanted and len(wanted) < len(every):
            filters.append(f"{key}={','.join(v for v in every if v in wanted)}")
            left = [c for c in left if _value_text(c.get(key)) in wanted]
    return filters


def run_command(source: str, absent: Sequence[dict], preset: str | None = None) -> str:
    """``python -m candere.tune <source> [--preset P] --only ...``: the grid of figure
    ``source`` restricted to the ``absent`` conditions."""
    parts = ["python -m candere.tune", source]
    if preset:
        parts += ["--preset", preset]
    parts += [f"--only {f}" for f in only_filters(source, absent)]
    return " ".join(parts)


def experiments_preset(trials: pd.DataFrame) -> str | None:
    """The one preset the used experiments were run at (their folder names,
    ``<grid>-<preset>[-...]``); ``None`` when they name none or several."""
    from tune_configs.presets import presets

    if trials.empty or "experiment" not in trials:
        return None
    names = trials[trials["status"] == "used"]["experiment"].dropna().astype(str).unique()
    pattern = re.compile(r"-(" + "|".join(map(re.escape, presets())) + r")(?:-|$)")
    found = {m.group(1) for m in map(pattern.search, names) if m}
    return found.pop() if len(found) == 1 else None


def not_run_commands(claims: Sequence[Claim], data: ClaimData,
                     preset: str | None = None) -> dict[str, str]:
    """``{claim id: command}`` of the claims of ``claims`` that are not run on ``data``
    (their check is missing and every short condition has no trial), each with
    :func:`run_command` for its absent conditions."""
    out = {}
    for claim, result in zip(claims, run_checks(claims, data), strict=True):
        if result.status == "missing" and result.absent:
            absent = list({tuple(sorted(c.items(), key=str)): c for c in result.absent}.values())
            out[claim.id] = run_command(claim.source, absent, preset)
    return out
