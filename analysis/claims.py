"""The paper's claims as data, each with a check over the stored results.

A :class:`Claim` has the paper's words (``text``), where they are made (``source``: a figure
label or section) and a ``check`` function from :class:`ClaimData` to a :class:`ClaimResult`
whose ``status`` is ``"supported"``, ``"contradicted"``, ``"inconclusive"`` (a test that is
significant in neither direction: the seeds cannot tell) or ``"missing"`` (too few seeds) and
whose ``evidence`` gives the numbers. Conditions are taken from
:data:`tune_configs.figures.FIGURES` (:func:`condition`), never retyped.

Scores per seed (see ``docs/analysis.md``): *final* = mean of the metric over the last
``last_frac`` (10%) of the seed's steps; *area* = mean over all its reports (used where the paper
speaks of learning speed); *early*/*late* = mean over the first/last 25% of the steps that have
a finite value (pure-ratio trends). Comparisons are one-sided Welch t-tests at ``alpha`` = 0.05;
"reaches x" compares the across-seed mean of the final scores with x.
"""

from __future__ import annotations

import warnings as _warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats

from analysis.load import select_condition
from analysis.summary import welch_greater
from tune_configs.figures import ALGORITHM_LABELS, FIGURES, PURE_RATIO, RETURN

MIN_SEEDS = 2
STATUSES = ("supported", "contradicted", "inconclusive", "missing")
"""Check outcomes. A one-sided test that is significant in the claim's direction supports it,
significant in the other direction contradicts it, and otherwise is inconclusive: with three
seeds a real but small effect and no effect look the same, and calling that "contradicted"
would overstate what was measured."""


def _decide(supports: bool, contradicts: bool) -> str:
    return "supported" if supports else "contradicted" if contradicts else "inconclusive"
UNLEARN_MIN_DROP = {"cartpole": 100.0, "doorkey": 0.1, "lunarlander": 50.0}
"""Smallest drop (return units) from the best window to the final window called unlearning."""


@dataclass
class ClaimData:
    """What checks read: the wide per-report frame of :class:`analysis.load.Results`."""

    wide: pd.DataFrame
    last_frac: float = 0.1
    alpha: float = 0.05


@dataclass(frozen=True)
class ClaimResult:
    """Outcome of one check: ``status`` in :data:`STATUSES`."""

    status: str
    evidence: str


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and the check that decides it."""

    id: str
    text: str
    source: str
    check: Callable[[ClaimData], ClaimResult] = field(compare=False)


def condition(label: str, panel: int, hue_value) -> dict:
    """The condition of figure ``label``'s panel number ``panel`` whose hue equals
    ``hue_value`` (from :data:`tune_configs.figures.FIGURES`)."""
    spec = FIGURES[label].panels[panel]
    index = list(spec.hue_values).index(hue_value)
    return spec.conditions()[index]


def describe(cond: dict) -> str:
    """Short text of a condition for evidence lines."""
    budget = "unlimited" if cond["budget"] is None else f"{cond['budget']:g}"
    return (f"{ALGORITHM_LABELS.get(cond['algorithm'], cond['algorithm'])} "
            f"[{cond['domain']}, noise {cond['noise']:.0%}, budget {budget}, "
            f"size {cond['pretrain_size']}]")


# --- per-seed scores -------------------------------------------------------------------------


def seed_scores(data: ClaimData, cond: dict, metric: str = RETURN,
                kind: str = "final") -> np.ndarray:
    """Per-seed scores of one condition, shape ``(n_seeds,)`` (finite values only).

    ``kind``: ``"final"`` (last ``last_frac`` of steps), ``"area"`` (all reports),
    ``"early"`` / ``"late"`` (first / last 25% of the steps with a finite value),
    ``"best"`` (the best mean over any window of ``last_frac`` of the steps).
    """
    rows = select_condition(data.wide, cond)
    if rows.empty or metric not in rows.columns:
        return np.empty(0)
    out = []
    for _, trial in rows.groupby("trial_id"):
        trial = trial.sort_values("step")
        trial = trial[np.isfinite(trial[metric].astype(float))]
        if trial.empty:
            continue
        steps, values = trial["step"].to_numpy(float), trial[metric].to_numpy(float)
        first, last = steps.min(), steps.max()
        span = max(last - first, 1.0)
        if kind == "final":
            score = values[(steps > last - data.last_frac * last) | (steps == last)].mean()
        elif kind == "area":
            score = values.mean()
        elif kind == "early":
            score = values[steps <= first + 0.25 * span].mean()
        elif kind == "late":
            score = values[steps >= last - 0.25 * span].mean()
        elif kind == "best":
            width = data.last_frac * last
            score = max(values[(steps >= s) & (steps <= s + width)].mean() for s in steps)
        else:
            raise ValueError(f"unknown score kind {kind!r}")
        out.append(score)
    return np.asarray(out, dtype=float)


def _fmt(values: np.ndarray) -> str:
    return f"{values.mean():.3g} (n={values.size})" if values.size else "no data"


def _missing(*groups: tuple[str, np.ndarray]) -> ClaimResult | None:
    """``missing`` if a group has fewer than :data:`MIN_SEEDS` seeds: the evidence starts
    with ``no results`` when no group has any, else with ``too few seeds``."""
    short = [f"{name}: {values.size} seed(s)" for name, values in groups
             if values.size < MIN_SEEDS]
    if short:
        reason = "no results" if all(values.size == 0 for _, values in groups) else "too few seeds"
        return ClaimResult("missing", f"{reason} (a test needs >= {MIN_SEEDS} per condition): "
                           + "; ".join(short))
    return None


# --- check factories -------------------------------------------------------------------------


def outperforms(better: dict, worse: Sequence[dict], kind: str = "final",
                metric: str = RETURN) -> Callable[[ClaimData], ClaimResult]:
    """Check: ``better`` scores higher than EACH of ``worse`` (one-sided Welch, p < alpha)."""

    def check(data: ClaimData) -> ClaimResult:
        ours = seed_scores(data, better, metric, kind)
        others = [(describe(c), seed_scores(data, c, metric, kind)) for c in worse]
        missing = _missing((describe(better), ours), *others)
        if missing:
            return missing
        parts, ok, reversed_ = [], True, False
        for name, theirs in others:
            _, p = welch_greater(ours, theirs)
            _, p_reverse = welch_greater(theirs, ours)
            ok &= bool(p < data.alpha)
            reversed_ |= bool(p_reverse < data.alpha)
            parts.append(f"vs {name} {_fmt(theirs)}: p={p:.3g}, reverse p={p_reverse:.3g}")
        evidence = f"{kind} {describe(better)} {_fmt(ours)}; " + "; ".join(parts)
        return ClaimResult(_decide(ok, reversed_), evidence)

    return check


def reaches(cond: dict, threshold: float, above: bool = True,
            metric: str = RETURN) -> Callable[[ClaimData], ClaimResult]:
    """Check: the mean final score of ``cond`` is >= ``threshold`` (``above``) or < it."""

    def check(data: ClaimData) -> ClaimResult:
        ours = seed_scores(data, cond, metric)
        missing = _missing((describe(cond), ours))
        if missing:
            return missing
        ok = (ours.mean() >= threshold) == above
        relation = ">=" if above else "<"
        return ClaimResult("supported" if ok else "contradicted",
                           f"final {describe(cond)} {_fmt(ours)}; needs {relation} {threshold:g}")

    return check


def near(cond: dict, target: float, tolerance: float,
         metric: str = PURE_RATIO) -> Callable[[ClaimData], ClaimResult]:
    """Check: the mean final score of ``cond`` lies within ``target +- tolerance``."""

    def check(data: ClaimData) -> ClaimResult:
        ours = seed_scores(data, cond, metric)
        missing = _missing((describe(cond), ours))
        if missing:
            return missing
        ok = abs(ours.mean() - target) <= tolerance
        return ClaimResult("supported" if ok else "contradicted",
                           f"final {metric} {describe(cond)} {_fmt(ours)}; "
                           f"needs {target:g} +- {tolerance:g}")

    return check


def trend(cond: dict, direction: str, metric: str = PURE_RATIO
          ) -> Callable[[ClaimData], ClaimResult]:
    """Check: per seed, late minus early score is < 0 (``"down"``) or > 0 (``"up"``):
    one-sample one-sided t-test at ``alpha``."""

    def check(data: ClaimData) -> ClaimResult:
        early = seed_scores(data, cond, metric, "early")
        late = seed_scores(data, cond, metric, "late")
        missing = _missing((describe(cond), late))
        if missing or early.size != late.size:
            return missing or ClaimResult("missing", "early/late windows differ in seeds")
        change = late - early
        alternative, opposite = ("less", "greater") if direction == "down" else ("greater", "less")
        with _warnings.catch_warnings():
            _warnings.simplefilter("ignore")
            p = float(stats.ttest_1samp(change, 0.0, alternative=alternative).pvalue)
            p_reverse = float(stats.ttest_1samp(change, 0.0, alternative=opposite).pvalue)
        return ClaimResult(_decide(p < data.alpha, p_reverse < data.alpha),
                           f"{metric} {describe(cond)}: early {_fmt(early)}, late {_fmt(late)}; "
                           f"change {change.mean():+.3g}, one-sided p={p:.3g} ({direction}), "
                           f"reverse p={p_reverse:.3g}")

    return check


def unlearns(cond: dict) -> Callable[[ClaimData], ClaimResult]:
    """Check: the final window is below the best window of the same run (paired one-sided
    t-test at ``alpha``) by at least :data:`UNLEARN_MIN_DROP` of the domain on average."""

    def check(data: ClaimData) -> ClaimResult:
        best = seed_scores(data, cond, kind="best")
        final = seed_scores(data, cond, kind="final")
        missing = _missing((describe(cond), final))
        if missing:
            return missing
        drop = best - final
        with _warnings.catch_warnings():
            _warnings.simplefilter("ignore")
            p = float(stats.ttest_1samp(drop, 0.0, alternative="greater").pvalue)
        needed = UNLEARN_MIN_DROP.get(cond["domain"], 0.0)
        # Too small a mean drop is a measured answer (no unlearning of the size that counts);
        # a large enough but not significant one is not.
        status = ("contradicted" if drop.mean() < needed else
                  "supported" if p < data.alpha else "inconclusive")
        return ClaimResult(status,
                           f"{describe(cond)}: best window {_fmt(best)}, final {_fmt(final)}; "
                           f"drop {drop.mean():.3g} (needs >= {needed:g}), p={p:.3g}")

    return check


def decreases_with_noise(conds: Sequence[dict], kind: str = "final"
                         ) -> Callable[[ClaimData], ClaimResult]:
    """Check: per-seed scores fall as noise rises (Spearman rho < 0, one-sided p < alpha)."""

    def check(data: ClaimData) -> ClaimResult:
        noise, scores, parts, groups = [], [], [], []
        for cond in conds:
            values = seed_scores(data, cond, kind=kind)
            noise += [cond["noise"]] * values.size
            scores += list(values)
            parts.append(f"{cond['noise']:.0%}: {_fmt(values)}")
            groups.append((f"{cond['noise']:.0%} noise", values))
        tested = [(name, values) for name, values in groups if values.size]
        missing = _missing(*tested) if tested else _missing(*groups)
        if missing:  # one seed per level: rho would be a rank of single runs (or NaN)
            return missing
        if len({n for n in noise}) < 3 or len(scores) < 2 * MIN_SEEDS:
            return ClaimResult("missing", "fewer than 3 noise levels with results: "
                               + "; ".join(parts))
        with _warnings.catch_warnings():  # constant scores: rho undefined, p NaN
            _warnings.simplefilter("ignore")
            result = stats.spearmanr(noise, scores, alternative="less")
            p_reverse = stats.spearmanr(noise, scores, alternative="greater").pvalue
        return ClaimResult(_decide(result.pvalue < data.alpha, p_reverse < data.alpha),
                           f"{kind} score by noise: " + "; ".join(parts)
                           + f"; Spearman rho={result.statistic:.2f}, p={result.pvalue:.3g}")

    return check


def all_of(*checks: Callable[[ClaimData], ClaimResult]) -> Callable[[ClaimData], ClaimResult]:
    """Check: every sub-check supported; else missing if any is missing, contradicted if any
    is contradicted, inconclusive otherwise."""

    def check(data: ClaimData) -> ClaimResult:
        results = [c(data) for c in checks]
        statuses = {r.status for r in results}
        status = ("missing" if "missing" in statuses else
                  "supported" if statuses == {"supported"} else
                  "contradicted" if "contradicted" in statuses else "inconclusive")
        return ClaimResult(status, " | ".join(f"[{r.status}] {r.evidence}" for r in results))

    return check


# --- the claims ------------------------------------------------------------------------------


def _main(label: str, panel: int, algorithm: str) -> dict:
    return condition(label, panel, algorithm)


def paper_claims() -> list[Claim]:
    """The claims of the paper's results sections and appendix, each with its check."""
    exp1_unl = [condition("fig:exp1", 0, n) for n in FIGURES["fig:exp1"].panels[0].hue_values]
    exp1_lim = [condition("fig:exp1", 1, n) for n in FIGURES["fig:exp1"].panels[1].hue_values]
    cp30, dk30, ll30, cp40, dk40, ll40 = range(6)
    baselines = ("deep_coach", "deep_coach_preload")
    others = ("candere_coach_no_ar", "deep_coach", "deep_coach_preload")

    def vs(panel: int, better: str, worse: Sequence[str], label: str = "fig:all_plot"
           ) -> Callable[[ClaimData], ClaimResult]:
        return outperforms(_main(label, panel, better), [_main(label, panel, w) for w in worse])

    return [
        Claim("exp1_noise_unlimited", "Higher noise leads to worse Deep COACH performance "
              "and/or slower learning (CartPole, unlimited budget; area under the curve).",
              "fig:exp1", decreases_with_noise(exp1_unl, kind="area")),
        Claim("exp1_noise_limited", "Higher noise leads to worse Deep COACH final performance "
              "with a limited budget (CartPole, budget 1000).",
              "fig:exp1", decreases_with_noise(exp1_lim)),
        Claim("exp1_unlimited_40_learns", "With an unlimited budget Deep COACH still learns "
              "against 40% noise in CartPole (final return >= 500 of 1000).",
              "fig:exp1", reaches(exp1_unl[-1], 500.0)),
        Claim("exp1_limited_worse", "At 40% noise Deep COACH with a limited budget (1000) ends "
              "below Deep COACH with an unlimited budget (CartPole).",
              "fig:exp1", outperforms(exp1_unl[-1], [exp1_lim[-1]])),
        Claim("exp1_unlearns", "Deep COACH unlearns over time with a limited budget "
              "(CartPole, 40% noise, budget 1000).", "fig:exp1", unlearns(exp1_lim[-1])),
        Claim("exp1_ll_unlearns", "Deep COACH unlearns over time with a limited budget "
              "(Lunar Lander, 40% noise, budget 2000).", "fig:exp1_ll",
              unlearns(condition("fig:exp1_ll", 1, 0.4))),
        Claim("exp1_dk_budget", "Door Key, 40% noise: Deep COACH with an unlimited budget "
              "(about 0.4) ends above a limited budget of 500 (about 0.2).", "fig:exp1_dk",
              outperforms(condition("fig:exp1_dk", 0, 0.4), [condition("fig:exp1_dk", 1, 0.4)])),
        Claim("cp30_candere", "CANDERE-COACH outperforms Deep COACH and Deep COACH (Preload) "
              "at 30% noise in Cart Pole.", "fig:all_plot", vs(cp30, "candere_coach", baselines)),
        Claim("cp30_no_ar", "CANDERE-COACH (w/o AR) outperforms Deep COACH at 30% noise in "
              "Cart Pole but does not match CANDERE-COACH.", "fig:all_plot",
              all_of(vs(cp30, "candere_coach_no_ar", ("deep_coach",)),
                     vs(cp30, "candere_coach", ("candere_coach_no_ar",)))),
        Claim("cp40_ar", "At 40% noise in Cart Pole CANDERE-COACH outperforms CANDERE-COACH "
              "(w/o AR) towards the end of learning.", "fig:all_plot",
              vs(cp40, "candere_coach", ("candere_coach_no_ar",))),
        Claim("dk_candere", "CANDERE-COACH outperforms Deep COACH and Deep COACH (Preload) in "
              "Door Key at 30% and at 40% noise.", "fig:all_plot",
              all_of(vs(dk30, "candere_coach", baselines), vs(dk40, "candere_coach", baselines))),
        Claim("ll30_success", "Lunar Lander, 30% noise: CANDERE-COACH reaches an average return "
              "of 200 while both baselines fail to.", "fig:all_plot",
              all_of(reaches(_main("fig:all_plot", ll30, "candere_coach"), 200.0),
                     *(reaches(_main("fig:all_plot", ll30, b), 200.0, above=False)
                       for b in baselines))),
        Claim("ll40_best_below", "Lunar Lander, 40% noise: CANDERE-COACH achieves the best "
              "return but stays below 200 at the end.", "fig:all_plot",
              all_of(vs(ll40, "candere_coach", others),
                     reaches(_main("fig:all_plot", ll40, "candere_coach"), 200.0, above=False))),
        Claim("candere_always_best", "CANDERE-COACH is statistically significantly better than "
              "all the other algorithms (every domain, 30% and 40% noise).", "fig:all_plot",
              all_of(*(vs(p, "candere_coach", others) for p in range(6)))),
        Claim("pr_no_ot_decreases", "The pure ratio of CANDERE-COACH (w/o AR, w/o OT) "
              "decreases over time (Cart Pole, 30% noise, size 25).", "fig:abaltion_ot_n30_pr",
              trend(condition("fig:abaltion_ot_n30_pr", 0, "candere_coach_no_ar_no_ot"), "down")),
        Claim("pr_ot_95", "With online training the pure ratio of CANDERE-COACH (w/o AR) "
              "increases and stabilises around 95% (Cart Pole, 30% noise, size 25).",
              "fig:abaltion_ot_n30_pr",
              all_of(trend(condition("fig:abaltion_ot_n30_pr", 0, "candere_coach_no_ar"), "up"),
                     near(condition("fig:abaltion_ot_n30_pr", 0, "candere_coach_no_ar"),
                          0.95, 0.03))),
        Claim("ot_n30_return", "With online training, CANDERE-COACH (w/o AR) learns against 30% "
              "noise with a pretraining set of 25, above the w/o OT variant and Deep COACH.",
              "fig:ablation_ot_n30",
              vs(0, "candere_coach_no_ar", ("candere_coach_no_ar_no_ot", "deep_coach"),
                 label="fig:ablation_ot_n30")),
        Claim("pr_sizes", "Pure ratio of CANDERE-COACH (w/o AR, w/o OT) at 30% noise hovers "
              "around 70% with size 25 and reaches about 80% / 85% with sizes 30 / 35.",
              "fig:pure_ratio_CP_CANOR_N30",
              all_of(*(near(condition("fig:pure_ratio_CP_CANOR_N30", 0, s), t, 0.05)
                       for s, t in ((25, 0.70), (30, 0.80), (35, 0.85))))),
        Claim("canor_n40_size40", "At 40% noise CANDERE-COACH (w/o AR, w/o OT) needs pretraining"
              " size 40 to reach the maximum return (final >= 950; size 30 does not).",
              "fig:reward_CP_CANOR_N40",
              all_of(reaches(condition("fig:reward_CP_CANOR_N40", 2,
                                       "candere_coach_no_ar_no_ot"), 950.0),
                     reaches(condition("fig:reward_CP_CANOR_N40", 0,
                                       "candere_coach_no_ar_no_ot"), 950.0, above=False))),
        Claim("tamer", "CANDERE-TAMER outperforms Deep TAMER and Deep TAMER (Preload) at 30% "
              "and at 40% noise in Cart Pole.", "fig:candere_tamaer",
              all_of(*(vs(p, "candere_tamer", ("deep_tamer", "deep_tamer_preload"),
                          label="fig:candere_tamaer") for p in (0, 1)))),
        Claim("exp2_unlimited", "With an unlimited budget at 40% noise both CANDERE-COACH "
              "(size 30) and Deep COACH reach almost perfect performance (final >= 900).",
              "fig:exp2", all_of(reaches(condition("fig:exp2", 0, 30), 900.0),
                                 reaches(condition("fig:exp2", 1, 30), 900.0))),
        Claim("noisy_pretrain", "With a noisy pretraining dataset CANDERE-COACH still "
              "outperforms Deep COACH and Deep COACH (Preload) at 10% and 20% noise.",
              "fig:CANDERE_noisy_dataset",
              all_of(*(vs(p, "candere_coach", baselines, label="fig:CANDERE_noisy_dataset")
                       for p in (0, 1)))),
        Claim("n20_ll", "At 20% noise in Lunar Lander only CANDERE-COACH reaches an average "
              "return of 200.", "fig:n20",
              all_of(reaches(_main("fig:n20", 2, "candere_coach"), 200.0),
                     *(reaches(_main("fig:n20", 2, a), 200.0, above=False) for a in others))),
        Claim("budget_1000", "Deep COACH (Preload) with 0% noise and a budget of 1000 gets very "
              "close to the maximum return (>= 900) while a budget of 750 does not.",
              "fig:budget_study",
              all_of(reaches(condition("fig:budget_study", 0, 1000), 900.0),
                     reaches(condition("fig:budget_study", 0, 750), 900.0, above=False))),
    ]


def check_claims(claims: Sequence[Claim], data: ClaimData) -> pd.DataFrame:
    """Run every check; returns one row per claim: ``id``, ``source``, ``text``, ``status``,
    ``evidence``. A check that raises is reported as ``missing`` with the error text."""
    rows = []
    for claim in claims:
        try:
            result = claim.check(data)
        except Exception as error:  # noqa: BLE001 - one bad check must not stop the report
            result = ClaimResult("missing", f"check failed: {type(error).__name__}: {error}")
        rows.append({"id": claim.id, "source": claim.source, "text": claim.text,
                     "status": result.status, "evidence": result.evidence})
    return pd.DataFrame(rows)
