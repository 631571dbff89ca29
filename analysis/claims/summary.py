"""The summary table (tab:summary): does each CANDERE variant outperform the baselines?

Rule (also in ``docs/analysis.md``). For one domain, noise rate (30%, 40%), variant of
:data:`~tune_configs.figures.SUMMARY_VARIANTS` and pretraining size N of
:data:`~tune_configs.figures.SUMMARY_PRETRAIN_SIZES`, the conditions are those of the
``tab:summary`` panels (domain default budget, noise-free pretraining). Each seed's score is its
*final return*: the mean of ``eval/return_mean`` over the last 10% of its steps
(:func:`analysis.scores.per_seed.final_performance`). The variant **outperforms at N** when, against
EACH baseline of :data:`~tune_configs.figures.SUMMARY_BASELINES` at the same N, a one-sided
Welch t-test (``scipy.stats.ttest_ind(variant, baseline, equal_var=False,
alternative="greater")``) gives p < ``alpha`` (0.05), and, where the domain names a success
return (LunarLander: 200), the variant's mean final return reaches it. Fewer than 2 seeds in
any of the groups makes that size *missing*; a NaN p-value (e.g. both groups constant) counts
as not significant.

The cell, worded as the paper's: "Outperform with pretrain size N" for the smallest N at which
the variant outperforms; else "Fail with pretrain size N_max" if every size was tested; else
"missing".
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from analysis.load.results import select_condition
from analysis.scores.stats import welch_greater
from candere.environments.domains import get_domain
from tune_configs.figures import (
    FIGURES,
    PAPER_SUMMARY,
    SUMMARY_BASELINES,
    SUMMARY_PRETRAIN_SIZES,
    SUMMARY_VARIANTS,
)

SUMMARY_NOISES = (0.3, 0.4)


def success_returns(domains: Sequence[str]) -> dict[str, float | None]:
    """Each domain's success return (:attr:`candere.environments.domains.Domain.success_return`, LunarLander
    200; ``None`` where the paper names none)."""
    return {domain: get_domain(domain).success_return for domain in domains}


def summary_comparisons(finals: pd.DataFrame, alpha: float = 0.05,
                        min_seeds: int = 2) -> pd.DataFrame:
    """Every (domain, noise, variant, size, baseline) test of the table.

    ``finals``: :func:`analysis.scores.per_seed.final_performance` of ``eval/return_mean``.
    Returns one row per test: ``domain``, ``noise``, ``pretrain_size``, ``variant``,
    ``baseline``, ``n_variant``, ``n_baseline``, ``mean_variant``, ``mean_baseline``
    (return units), ``t``, ``p``, ``significant``, ``success_return``, ``reaches_success``
    and ``outcome`` of the (variant, size): ``"outperform"``, ``"fail"`` or ``"missing"``
    (repeated on each baseline row of that variant and size).
    """
    panels = FIGURES["tab:summary"].panels
    success = success_returns(sorted({p.fixed["domain"] for p in panels}))
    rows = []
    for panel in panels:
        by_algorithm = {c["algorithm"]: c for c in panel.conditions()}
        domain, noise, size = (panel.fixed[k] for k in ("domain", "noise", "pretrain_size"))
        if noise not in SUMMARY_NOISES:
            continue

        def scores(algorithm: str, by_algorithm: dict = by_algorithm) -> np.ndarray:
            values = select_condition(finals, by_algorithm[algorithm])["final"]
            values = values.to_numpy(dtype=float)
            return values[np.isfinite(values)]

        for variant in SUMMARY_VARIANTS:
            ours = scores(variant)
            target = success[domain]
            mean_ours = float(ours.mean()) if ours.size else math.nan
            reaches = True if target is None else bool(mean_ours >= target)
            group = []
            for baseline in SUMMARY_BASELINES:
                theirs = scores(baseline)
                t, p = (welch_greater(ours, theirs) if min(ours.size, theirs.size) >= min_seeds
                        else (math.nan, math.nan))
                group.append({
                    "domain": domain, "noise": noise, "pretrain_size": size,
                    "variant": variant, "baseline": baseline,
                    "n_variant": int(ours.size), "n_baseline": int(theirs.size),
                    "mean_variant": mean_ours,
                    "mean_baseline": float(theirs.mean()) if theirs.size else math.nan,
                    "t": t, "p": p, "significant": bool(p < alpha),
                    "success_return": target, "reaches_success": reaches,
                })
            if any(min(g["n_variant"], g["n_baseline"]) < min_seeds for g in group):
                outcome = "missing"
            elif all(g["significant"] for g in group) and reaches:
                outcome = "outperform"
            else:
                outcome = "fail"
            for g in group:
                g["outcome"] = outcome
            rows.extend(group)
    return pd.DataFrame(rows)


def verdict(outcomes: dict[int, str]) -> tuple[str, str]:
    """The paper-worded cell from ``{pretrain_size: outcome}``; returns ``(cell, note)``.

    Smallest size that outperforms -> "Outperform with pretrain size N"; all sizes fail ->
    "Fail with pretrain size <largest>"; otherwise "missing". ``note`` names missing sizes.
    """
    sizes = sorted(outcomes)
    missing = [s for s in sizes if outcomes[s] == "missing"]
    note = f"no data for size {', '.join(map(str, missing))}" if missing else ""
    wins = [s for s in sizes if outcomes[s] == "outperform"]
    if wins:
        return f"Outperform with pretrain size {wins[0]}", note
    if sizes and not missing:
        return f"Fail with pretrain size {sizes[-1]}", note
    return "missing", note


def summary_table(comparisons: pd.DataFrame) -> pd.DataFrame:
    """The table, one row per (domain, noise) of :data:`PAPER_SUMMARY` and variant.

    Columns: ``domain``, ``noise``, ``variant``, ``ours`` (cell), ``note``, ``paper`` (the
    paper's cell) and ``agrees`` (bool).
    """
    rows = []
    for (domain, noise), paper_cells in PAPER_SUMMARY.items():
        for variant, paper in zip(SUMMARY_VARIANTS, paper_cells, strict=True):
            outcomes = {}
            for size in SUMMARY_PRETRAIN_SIZES[domain]:
                match = comparisons[
                    (comparisons["domain"] == domain) & np.isclose(comparisons["noise"], noise)
                    & (comparisons["variant"] == variant)
                    & (comparisons["pretrain_size"] == size)
                ] if len(comparisons) else comparisons
                outcomes[size] = match["outcome"].iloc[0] if len(match) else "missing"
            ours, note = verdict(outcomes)
            rows.append({"domain": domain, "noise": noise, "variant": variant, "ours": ours,
                         "note": note, "paper": paper, "agrees": ours == paper})
    return pd.DataFrame(rows)
