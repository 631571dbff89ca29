"""The reading study: which of the paper's open points decide fig:all_plot's CartPole result.

The ``reading_study`` grid (``tune_configs/grids.py``) runs fig:all_plot's CartPole conditions
under the defaults (variant ``default``) and under one-at-a-time switches of the paper's open
points (``tune_configs/variants.py``). A variant changes only the algorithms it lists, so the
*view* of a variant is its own trials plus the default trials of the algorithms it leaves
alone, relabelled as the defaults: the figure's claims and scores then read it exactly as
they read the defaults.

For each variant present: per algorithm and noise, the final return (mean of the last 10 % of
the steps) and the area under the curve (mean over every evaluation) with percentile-bootstrap
95 % intervals over seeds; and the verdict of each fig:all_plot CartPole claim with its
one-sided Welch p-values. Compute never plots, plotting never computes.
"""

from __future__ import annotations

import pandas as pd

from analysis.claims.checks import ClaimData, check_claims
from analysis.claims.paper import paper_claims
from analysis.load.results import select_condition
from analysis.report.markdown import interval, number, table
from analysis.scores.per_seed import FINAL_FRAC, seed_scores
from analysis.scores.stats import interval_columns, welch_two_sided
from tune_configs.figures import ALGORITHM_LABELS, FIGURES, RETURN
from tune_configs.variants import DEFAULT_VARIANT, VARIANTS

READING_CLAIMS = ("cp30_candere", "cp30_no_ar", "cp40_ar")
"""The claims of fig:all_plot's CartPole panels (``analysis.claims.paper.paper_claims`` ids)."""
EFFECT_COLUMNS = ("variant", "noise", "algorithm", "n_variant", "n_default", "variant_final",
                  "default_final", "delta", "p")
SCORE_COLUMNS = ("variant", "noise", "algorithm", "n_seeds", "final", "final_low", "final_high",
                 "area", "area_low", "area_high")


def study_conditions() -> list[dict]:
    """fig:all_plot's CartPole conditions under the defaults (what each variant switches from)."""
    return [c for c in FIGURES["fig:all_plot"].conditions() if c["domain"] == "cartpole"]


def variants_present(wide: pd.DataFrame) -> list[str]:
    """The variants with rows in ``wide``, in :data:`VARIANTS` order (unknown names last)."""
    present = set(wide["variant"].unique()) if "variant" in wide.columns else {DEFAULT_VARIANT}
    return [v for v in VARIANTS if v in present] + sorted(present - set(VARIANTS))


def variant_view(wide: pd.DataFrame, variant: str) -> pd.DataFrame:
    """The rows that make up ``variant``: its own, plus the defaults' rows of the algorithms it
    does not change; every row labelled ``default`` so the claim checks read them."""
    if variant == DEFAULT_VARIANT:
        return wide[wide["variant"] == DEFAULT_VARIANT]
    spec = VARIANTS.get(variant)
    own = wide[wide["variant"] == variant]
    parts = [own]
    if spec is not None and spec.algorithms is not None:
        unchanged = (wide["variant"] == DEFAULT_VARIANT) & ~wide["algorithm"].isin(spec.algorithms)
        parts.append(wide[unchanged])
    return pd.concat(parts).assign(variant=DEFAULT_VARIANT)


def variant_scores(wide: pd.DataFrame, last_frac: float = FINAL_FRAC, n_resamples: int = 2000,
                   seed: int = 0) -> pd.DataFrame:
    """One row per (variant, noise, algorithm) with columns :data:`SCORE_COLUMNS`: final return
    and area under the curve (return units), point and 95 % bootstrap bounds over seeds."""
    rows = []
    for variant in variants_present(wide):
        view = variant_view(wide, variant)
        for condition in study_conditions():
            record = {"variant": variant, "noise": condition["noise"], "algorithm": condition["algorithm"]}
            reports = select_condition(view, condition)
            for kind, key in (("final", "final"), ("area", "area")):
                scores = seed_scores(reports, RETURN, kind, last_frac)
                record["n_seeds"] = scores.size
                record.update(interval_columns(key, scores, n_resamples, seed))
            rows.append(record)
    return pd.DataFrame(rows, columns=list(SCORE_COLUMNS))


def variant_claims(wide: pd.DataFrame, last_frac: float = FINAL_FRAC,
                   alpha: float = 0.05) -> pd.DataFrame:
    """The verdict of each claim of :data:`READING_CLAIMS` under each variant present: columns
    ``variant``, ``id``, ``text``, ``status``, ``evidence`` (with the tests' p-values)."""
    claims = [c for c in paper_claims() if c.id in READING_CLAIMS]
    parts = []
    for variant in variants_present(wide):
        checked = check_claims(claims, ClaimData(variant_view(wide, variant), last_frac, alpha))
        parts.append(checked.drop(columns="source").assign(variant=variant))
    if not parts:
        return pd.DataFrame(columns=["variant", "id", "text", "status", "evidence"])
    return pd.concat(parts, ignore_index=True)[["variant", "id", "text", "status", "evidence"]]


def variant_effects(wide: pd.DataFrame, last_frac: float = FINAL_FRAC) -> pd.DataFrame:
    """How far each variant moves each algorithm it changes from the defaults: one row per
    (variant other than ``default``, noise, changed algorithm) with columns
    :data:`EFFECT_COLUMNS`: mean final return of the variant's and of the defaults' seeds
    (return units), their difference ``delta`` and the two-sided Welch p of that difference."""
    default = variant_view(wide, DEFAULT_VARIANT)
    rows = []
    for variant in variants_present(wide):
        if variant == DEFAULT_VARIANT:
            continue
        spec = VARIANTS.get(variant)
        view = variant_view(wide, variant)
        for condition in study_conditions():
            changed = spec is None or spec.algorithms is None or condition["algorithm"] in spec.algorithms
            if not changed:
                continue
            ours = seed_scores(select_condition(view, condition), RETURN, "final", last_frac)
            base = seed_scores(select_condition(default, condition), RETURN, "final", last_frac)
            if not (ours.size and base.size):
                continue
            rows.append({"variant": variant, "noise": condition["noise"],
                         "algorithm": condition["algorithm"], "n_variant": ours.size,
                         "n_default": base.size, "variant_final": ours.mean(),
                         "default_final": base.mean(), "delta": ours.mean() - base.mean(),
                         "p": welch_two_sided(ours, base)})
    return pd.DataFrame(rows, columns=list(EFFECT_COLUMNS))


def reading_study_markdown(scores: pd.DataFrame, claims: pd.DataFrame,
                           effects: pd.DataFrame | None = None) -> str:
    """Markdown tables: scores per variant (final and area, 95 % CI), claim verdicts and, if
    given, each variant's effect on the final return against the defaults."""
    text = table(["variant", "noise", "algorithm", "seeds", "final [95 % CI]", "area [95 % CI]"],
                 [[row.variant, f"{row.noise:.0%}", ALGORITHM_LABELS.get(row.algorithm, row.algorithm),
                   row.n_seeds, interval(row.final, row.final_low, row.final_high),
                   interval(row.area, row.area_low, row.area_high)]
                  for row in scores.itertuples(index=False)])
    text += "\n" + table(["variant", "claim", "verdict", "evidence"],
                         [[row.variant, row.id, row.status, row.evidence]
                          for row in claims.itertuples(index=False)])
    if effects is not None and not effects.empty:
        text += "\n" + table(
            ["variant", "noise", "algorithm", "final, variant", "final, defaults", "change",
             "p (two-sided Welch)"],
            [[row.variant, f"{row.noise:.0%}", ALGORITHM_LABELS.get(row.algorithm, row.algorithm),
              number(row.variant_final), number(row.default_final), number(row.delta, signed=True),
              number(row.p)]
             for row in effects.itertuples(index=False)])
    return text


