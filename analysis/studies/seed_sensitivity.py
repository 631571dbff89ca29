"""Which verdicts change between a subset of the seeds and all stored seeds.

``python -m analysis ... --compare-seeds 0-9`` decides every claim (:mod:`analysis.claims.checks`,
the same rule) and every tab:summary cell (:mod:`analysis.claims.summary`) twice: on the trials of the
named seeds only and on every stored seed, and writes ``seed_sensitivity.csv`` (one row per
claim and cell, both verdicts and both sets of numbers) and ``seed_sensitivity.md`` (the rows
whose verdict changes; if none does, it says so).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.claims.checks import Claim, ClaimData, check_claims
from analysis.claims.summary import summary_comparisons, summary_table
from analysis.load.columns import ID_COLUMNS
from analysis.report.markdown import table as markdown_table
from analysis.scores.per_seed import final_performance
from tune_configs.figures import ALGORITHM_LABELS, DOMAIN_LABELS, RETURN

COLUMNS = ("kind", "id", "text", "verdict_subset", "verdict_all", "changed", "seeds_subset",
           "seeds_all", "evidence_subset", "evidence_all")
"""Columns of ``seed_sensitivity.csv``."""


def parse_seeds(spec: str) -> tuple[int, ...]:
    """Seeds from ``"0-9"``, ``"0-4,7,10-12"`` (ranges inclusive), sorted and unique.
    ``ValueError`` naming the spec for anything else (empty, negative, a reversed range)."""
    seeds: set[int] = set()
    for part in spec.split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match:
            raise ValueError(f"seeds {spec!r}: expected integers >= 0 and ranges such as "
                             "'0-9' or '0-4,7', comma-separated")
        low = int(match.group(1))
        high = int(match.group(2)) if match.group(2) is not None else low
        if high < low:
            raise ValueError(f"seeds {spec!r}: range {low}-{high} runs backwards")
        seeds.update(range(low, high + 1))
    return tuple(sorted(seeds))


def seeds_text(seeds: Sequence[int]) -> str:
    """``"0-9, 12"``: sorted seeds with consecutive runs written as ranges."""
    values = sorted(set(int(s) for s in seeds))
    runs: list[list[int]] = []
    for value in values:
        if runs and value == runs[-1][-1] + 1:
            runs[-1].append(value)
        else:
            runs.append([value])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else f"{r[0]}" for r in runs) or "none"


def _cell_evidence(tests: pd.DataFrame, domain: str, noise: float, variant: str) -> str:
    rows = tests[(tests["domain"] == domain) & np.isclose(tests["noise"], noise)
                 & (tests["variant"] == variant)] if len(tests) else tests
    return "; ".join(
        f"N={r['pretrain_size']} vs {ALGORITHM_LABELS[r['baseline']]}: "
        f"{r['mean_variant']:.3g} (n={r['n_variant']}) / {r['mean_baseline']:.3g} "
        f"(n={r['n_baseline']}), p={r['p']:.3g}" for _, r in rows.iterrows()) or "no tests"


def _decide(wide: pd.DataFrame, claims: Sequence[Claim], last_frac: float, alpha: float
            ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    checked = check_claims(claims, ClaimData(wide, last_frac, alpha))
    finals = final_performance(wide, RETURN, last_frac)
    if finals.empty:  # no trial of these seeds: every cell missing
        finals = pd.DataFrame(columns=[*ID_COLUMNS, "last_step", "reports", "final"])
    tests = summary_comparisons(finals, alpha)
    return checked, tests, summary_table(tests)


def seed_sensitivity(wide: pd.DataFrame, claims: Sequence[Claim], seeds: Sequence[int],
                     last_frac: float = 0.1, alpha: float = 0.05) -> pd.DataFrame:
    """One row per claim and tab:summary cell (:data:`COLUMNS`): its verdict (claim status,
    or the cell's text) and evidence on the trials of ``seeds`` and on every row of ``wide``
    (the wide per-report frame), ``changed`` when the two verdicts differ, and the seeds each
    side used. ``ValueError`` when ``seeds`` is empty."""
    if not len(seeds):
        raise ValueError("seeds: expected at least one seed to compare with all stored seeds")
    subset = wide[wide["seed"].isin(list(seeds))]
    sides = [_decide(subset, claims, last_frac, alpha), _decide(wide, claims, last_frac, alpha)]
    used = [seeds_text(subset["seed"].unique()), seeds_text(wide["seed"].unique())]
    rows = []
    (claims_s, tests_s, table_s), (claims_a, tests_a, table_a) = sides
    for (_, s), (_, a) in zip(claims_s.iterrows(), claims_a.iterrows(), strict=True):
        rows.append({"kind": "claim", "id": s["id"], "text": s["text"],
                     "verdict_subset": s["status"], "verdict_all": a["status"],
                     "evidence_subset": s["evidence"], "evidence_all": a["evidence"]})
    for (_, s), (_, a) in zip(table_s.iterrows(), table_a.iterrows(), strict=True):
        key = (s["domain"], s["noise"], s["variant"])
        rows.append({"kind": "tab:summary", "id": f"{s['domain']} {s['noise']:.0%} {s['variant']}",
                     "text": f"tab:summary {DOMAIN_LABELS.get(key[0], key[0])}, {key[1]:.0%}, "
                             f"{ALGORITHM_LABELS[key[2]]}",
                     "verdict_subset": s["ours"], "verdict_all": a["ours"],
                     "evidence_subset": _cell_evidence(tests_s, *key),
                     "evidence_all": _cell_evidence(tests_a, *key)})
    frame = pd.DataFrame(rows)
    if frame.empty:
        return pd.DataFrame(columns=list(COLUMNS))
    frame["changed"] = frame["verdict_subset"] != frame["verdict_all"]
    frame["seeds_subset"], frame["seeds_all"] = used
    return frame[list(COLUMNS)]


def sensitivity_markdown(table: pd.DataFrame, seeds: Sequence[int]) -> str:
    """``seed_sensitivity.md``: the rows of :func:`seed_sensitivity` whose verdict changes,
    with both verdicts and both sets of numbers; a line saying so when none changes."""
    subset = table["seeds_subset"].iloc[0] if len(table) else seeds_text(seeds)
    every = table["seeds_all"].iloc[0] if len(table) else "none"
    claims = int((table["kind"] == "claim").sum()) if len(table) else 0
    cells = len(table) - claims
    lines = ["# Seed sensitivity", "",
             f"Verdicts on seeds {seeds_text(seeds)} (found: {subset}) against all stored seeds "
             f"({every}); {claims} claims and {cells} tab:summary cells, decided by the same "
             "rules (one-sided Welch at p < 0.05; docs/analysis.md). seed_sensitivity.csv has "
             "every row.", ""]
    changed = table[table["changed"]] if len(table) else table
    if changed.empty:
        lines.append(f"No verdict changes between seeds {seeds_text(seeds)} and all stored seeds.")
        return "\n".join(lines) + "\n"
    lines += [f"{len(changed)} verdicts change:", ""]
    header = ["what", f"verdict on seeds {seeds_text(seeds)}", "verdict on all seeds",
              f"numbers on seeds {seeds_text(seeds)}", "numbers on all seeds"]
    rows = [[f"{r['id']}: {r['text']}", r["verdict_subset"], r["verdict_all"], r["evidence_subset"],
             r["evidence_all"]] for _, r in changed.iterrows()]
    return "\n".join(lines) + "\n" + markdown_table(header, rows)


def write_seed_sensitivity(wide: pd.DataFrame, claims: Sequence[Claim], seeds: Sequence[int],
                           out_dir: str | Path, last_frac: float = 0.1,
                           alpha: float = 0.05) -> tuple[list[Path], pd.DataFrame]:
    """Write ``seed_sensitivity.csv`` and ``.md`` into ``out_dir``; returns their paths and
    the table."""
    table = seed_sensitivity(wide, claims, seeds, last_frac, alpha)
    out_dir = Path(out_dir)
    paths = [out_dir / "seed_sensitivity.csv", out_dir / "seed_sensitivity.md"]
    table.to_csv(paths[0], index=False)
    paths[1].write_text(sensitivity_markdown(table, seeds), encoding="utf-8")
    return paths, table
