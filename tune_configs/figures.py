"""What each figure and table of the paper shows, as data: panels of conditions.

A *condition* is one learning setting without its seed: a dict with the keys of
:data:`CONDITION_KEYS`. A :class:`Panel` fixes some condition keys, varies one (its
``hue``) over listed values and plots one metric against ``env/steps``; a :class:`Figure`
is a list of panels named by the paper's LaTeX label. The grids of ``candere.tune`` run the
union of a figure's conditions over seeds; ``analysis`` draws the same panels from stored
results. Both read these definitions, so what is run and what is drawn cannot drift apart.

Where the paper leaves a setting unstated, the choice is named here and in
``docs/reading.md`` (e.g. the pretraining size of fig:all_plot).

Per-domain and per-algorithm facts (budgets, default pretraining sizes, display names) are not
kept here: they are read from :mod:`candere.environments.domains` and :mod:`candere.algorithms`.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass, field

from candere.algorithms import ALGORITHM_LABELS as ALGORITHM_LABELS  # re-exported for the analysis
from candere.environments.domains import domain_names, get_domain
from tune_configs.variants import DEFAULT_VARIANT

CONDITION_KEYS = ("domain", "algorithm", "noise", "budget", "pretrain_size", "pretrain_noise", "variant",
                  "overrides")
"""The keys of one condition. ``budget`` is ``None`` for unlimited feedback; ``variant`` names
the reading of the paper (:data:`tune_configs.variants.VARIANTS`; the figures run ``default``);
``overrides`` is the label of a grid's ``--set`` / ``--size`` settings
(:mod:`tune_configs.overrides`; :data:`NO_OVERRIDES` for none, as the figures define them)."""
NO_OVERRIDES = ""
"""The ``overrides`` of a trial run without ``--set`` or ``--size``."""

DOMAIN_LABELS: dict[str, str] = {name: get_domain(name).label for name in domain_names()}
"""``{domain: the paper's name}``, a view of :attr:`candere.environments.domains.Domain.label`."""


def domain_defaults(domain: str) -> dict:
    """The condition keys a panel takes from ``domain`` unless it fixes them: ``budget`` and
    ``pretrain_size`` of :attr:`candere.environments.domains.Domain.defaults` (the runs' defaults too)."""
    defaults = get_domain(domain).defaults
    return {"budget": defaults.budget, "pretrain_size": defaults.pretrain_size}


DOMAIN_DEFAULTS: dict[str, dict] = {name: domain_defaults(name) for name in domain_names()}
"""``{domain: {"budget": ..., "pretrain_size": ...}}``, a view of :func:`domain_defaults`."""

MAIN_COMPARISON = ("candere_coach", "candere_coach_no_ar", "deep_coach", "deep_coach_preload")
"""The four curves of fig:all_plot and fig:n20."""
TAMER_COMPARISON = ("candere_tamer", "candere_tamer_no_ar", "deep_tamer", "deep_tamer_preload")
"""The four curves of fig:candere_tamaer."""

RETURN = "eval/return_mean"
PURE_RATIO = "filter/pure_ratio"


@dataclass(frozen=True)
class Panel:
    """One plot: ``metric`` against environment steps, one curve per value of ``hue``."""

    title: str
    fixed: dict
    """Condition keys held fixed; the rest come from :func:`domain_defaults` and ``hue``."""
    hue: str
    """The condition key that differs between curves."""
    hue_values: tuple
    metric: str = RETURN

    def conditions(self) -> list[dict]:
        """Every condition the panel draws, complete in :data:`CONDITION_KEYS`."""
        out = []
        for value in self.hue_values:
            condition = {"noise": 0.0, "pretrain_noise": 0.0, "variant": DEFAULT_VARIANT,
                         "overrides": NO_OVERRIDES, **self.fixed, self.hue: value}
            for key, default in domain_defaults(condition["domain"]).items():
                condition.setdefault(key, default)
            out.append({key: condition[key] for key in CONDITION_KEYS})
        return out


@dataclass(frozen=True)
class Figure:
    """A figure or table of the paper, by its LaTeX label."""

    label: str
    caption: str
    panels: tuple[Panel, ...]
    notes: str = ""
    tags: tuple[str, ...] = field(default=())

    def conditions(self) -> list[dict]:
        """The distinct conditions of all panels, in panel order."""
        return unique_conditions(itertools.chain.from_iterable(p.conditions() for p in self.panels))

    @property
    def domains(self) -> tuple[str, ...]:
        """The domains the figure's panels use, sorted."""
        return tuple(sorted({c["domain"] for c in self.conditions()}))


def condition_key(condition: dict) -> tuple:
    """Hashable identity of a condition."""
    return tuple(condition[key] for key in CONDITION_KEYS)


def unique_conditions(conditions: Iterable[dict]) -> list[dict]:
    """Drop repeated conditions, keeping the first occurrence's order."""
    seen, out = set(), []
    for condition in conditions:
        key = condition_key(condition)
        if key not in seen:
            seen.add(key)
            out.append(condition)
    return out


NOISES = (0.0, 0.1, 0.2, 0.3, 0.4)


def _noise_study(label: str, domain: str, budget: int, caption: str) -> Figure:
    fixed = {"domain": domain, "algorithm": "deep_coach", "pretrain_size": 0}
    return Figure(
        label=label,
        caption=caption,
        panels=(
            Panel("Unlimited budget of feedback", {**fixed, "budget": None}, "noise", NOISES),
            Panel(f"Limited budget ({budget}) of feedback", {**fixed, "budget": budget}, "noise", NOISES),
        ),
        notes="Plain Deep COACH: no noise-free start (pretrain_size 0).",
    )


def _comparison(domain: str, noise: float, algorithms=MAIN_COMPARISON, **fixed) -> Panel:
    title = f"{DOMAIN_LABELS[domain]}, {noise:.0%} noise"
    return Panel(title, {"domain": domain, "noise": noise, **fixed}, "algorithm", tuple(algorithms))


_OT_ALGORITHMS = ("candere_coach_no_ar", "candere_coach_no_ar_no_ot", "deep_coach")


def _ot_panels(noise: float, pretrain_size: int) -> tuple[Panel, Panel]:
    fixed = {"domain": "cartpole", "noise": noise, "pretrain_size": pretrain_size}
    return (
        Panel(f"Average return, {noise:.0%} noise, pretrain size {pretrain_size}", fixed,
              "algorithm", _OT_ALGORITHMS),
        Panel(f"Pure ratio, {noise:.0%} noise, pretrain size {pretrain_size}", fixed,
              "algorithm", _OT_ALGORITHMS[:2], metric=PURE_RATIO),
    )


def _canor_sizes(noise: float, sizes: tuple[int, ...]) -> tuple[Panel, ...]:
    return tuple(
        Panel(f"{noise:.0%} noise, pretrain size {size}",
              {"domain": "cartpole", "noise": noise, "pretrain_size": size}, "algorithm",
              ("candere_coach_no_ar_no_ot", "deep_coach", "deep_coach_preload"))
        for size in sizes
    )


FIGURES: dict[str, Figure] = {}


def _add(figure: Figure) -> None:
    FIGURES[figure.label] = figure


_add(_noise_study("fig:exp1", "cartpole", 1000,
                  "Performance of Deep COACH under different scales of noise in Cart Pole."))
_add(_noise_study("fig:exp1_dk", "doorkey", 500,
                  "Performance of Deep COACH under different scales of noise in Door Key."))
_add(_noise_study("fig:exp1_ll", "lunarlander", 2000,
                  "Performance of Deep COACH under different scales of noise in Lunar Lander."))
_add(Figure(
    "fig:all_plot",
    "Performance of CANDERE-COACH in Cart Pole, Door Key and Lunar Lander in 30% and 40% noise.",
    tuple(_comparison(d, n) for n in (0.3, 0.4) for d in ("cartpole", "doorkey", "lunarlander")),
))
_add(Figure(
    "fig:CANDERE_noisy_dataset",
    "Performance of CANDERE-COACH in Cart Pole, with noisy pretraining dataset.",
    tuple(
        Panel(f"Average return in {n:.0%} noise",
              {"domain": "cartpole", "noise": n, "pretrain_noise": n}, "algorithm", MAIN_COMPARISON)
        for n in (0.1, 0.2, 0.3)
    ),
    notes="Reading: the pretraining labels carry the same noise rate as the feedback; "
    "Deep COACH (Preload) loads the same noisy dataset.",
))
_add(Figure(
    "fig:abaltion_ot_n30_pr",
    "Pure ratio with and without online training in CartPole in 30% noise.",
    (_ot_panels(0.3, 25)[1],),
))
_add(Figure(
    "fig:ablation_ot_n30",
    "With online learning, CANDERE-COACH (w/o AR) can succeed with only pretraining dataset of size 25.",
    (_ot_panels(0.3, 25)[0],),
))
_add(Figure(
    "fig:ablation_ot_n40",
    "Average episode return and pure ratio of CANDERE-COACH (with and without OT) and Deep COACH "
    "in Cart Pole under 40% noise.",
    _ot_panels(0.4, 25),
))
_add(Figure(
    "fig:candere_tamaer",
    "Performance comparison of CANDERE-TAMER in Cart Pole.",
    tuple(_comparison("cartpole", n, TAMER_COMPARISON) for n in (0.3, 0.4)),
))
_add(Figure(
    "fig:exp2",
    "Performance of CANDERE-COACH under 40% noise, unlimited budget, different pretraining sizes.",
    (
        Panel("CANDERE-COACH, 40% noise, unlimited budget",
              {"domain": "cartpole", "noise": 0.4, "budget": None, "algorithm": "candere_coach"},
              "pretrain_size", (20, 25, 30)),
        Panel("Deep COACH, 40% noise, unlimited budget",
              {"domain": "cartpole", "noise": 0.4, "budget": None, "algorithm": "deep_coach"},
              "pretrain_size", (20, 25, 30)),
    ),
))
_add(Figure(
    "fig:reward_CP_CANOR_N30",
    "Average return of CANDERE-COACH (w/o OT, w/o AR) and Deep COACH in Cart Pole, 30% noise, "
    "pretraining sizes 25, 30, 35.",
    _canor_sizes(0.3, (25, 30, 35)),
))
_add(Figure(
    "fig:pure_ratio_CP_CANOR_N30",
    "Pure ratio of CANDERE-COACH (w/o OT, w/o AR) in CartPole under 30% noise.",
    (Panel("Pure ratio, 30% noise",
           {"domain": "cartpole", "noise": 0.3, "algorithm": "candere_coach_no_ar_no_ot"},
           "pretrain_size", (25, 30, 35), metric=PURE_RATIO),),
))
_add(Figure(
    "fig:reward_CP_CANOR_N40",
    "Average return of CANDERE-COACH (w/o OT, w/o AR) and Deep COACH in Cart Pole, 40% noise, "
    "pretraining sizes 30, 35, 40.",
    _canor_sizes(0.4, (30, 35, 40)),
))
_add(Figure(
    "fig:canor_ot_cp_n30",
    "Performance of CANDERE-COACH (w/o AR) with online training in 30% noise.",
    _ot_panels(0.3, 25),
))
_add(Figure(
    "fig:canor_ot_cp_n40",
    "Performance of CANDERE-COACH (w/o AR) with online training in 40% noise.",
    _ot_panels(0.4, 25) + _ot_panels(0.4, 30),
))
_add(Figure(
    "fig:n20",
    "Performance comparison in 20% noise in Cart Pole, Door Key and Lunar Lander.",
    tuple(_comparison(d, 0.2) for d in ("cartpole", "doorkey", "lunarlander")),
))
_add(Figure(
    "fig:budget_study",
    "Performance of Deep COACH (Preload) under different scales of noise and budget in Cart Pole.",
    tuple(
        Panel(f"Noise {n:.0%}",
              {"domain": "cartpole", "noise": n, "algorithm": "deep_coach_preload",
               "pretrain_size": 30},
              "budget", (500, 750, 1000, 2000))
        for n in NOISES
    ),
))

SUMMARY_PRETRAIN_SIZES = {"cartpole": (20, 25, 30, 35, 40),
                          **{d: (domain_defaults(d)["pretrain_size"],) for d in ("doorkey", "lunarlander")}}
"""The sizes of tab:summary's rows: CartPole's five; DoorKey and LunarLander are tested at the
one size the table names for them (12 and 150), which is their default pretraining size."""
SUMMARY_VARIANTS = ("candere_coach_no_ar_no_ot", "candere_coach_no_ar", "candere_coach")
SUMMARY_BASELINES = ("deep_coach", "deep_coach_preload")

_add(Figure(
    "tab:summary",
    "Summary of results of CANDERE-COACH and its variations.",
    tuple(
        Panel(f"{DOMAIN_LABELS[d]}, {n:.0%} noise, pretrain size {size}",
              {"domain": d, "noise": n, "pretrain_size": size}, "algorithm",
              SUMMARY_VARIANTS + SUMMARY_BASELINES)
        for d, sizes in SUMMARY_PRETRAIN_SIZES.items()
        for n in (0.3, 0.4)
        for size in sizes
    ),
    tags=("table",),
))

PAPER_SUMMARY = {
    ("cartpole", 0.3): ("Outperform with pretrain size 30", "Outperform with pretrain size 25",
                        "Outperform with pretrain size 20"),
    ("cartpole", 0.4): ("Outperform with pretrain size 30", "Outperform with pretrain size 30",
                        "Outperform with pretrain size 25"),
    ("doorkey", 0.3): ("Fail with pretrain size 12", "Outperform with pretrain size 12",
                       "Outperform with pretrain size 12"),
    ("doorkey", 0.4): ("Fail with pretrain size 12", "Fail with pretrain size 12",
                       "Outperform with pretrain size 12"),
    ("lunarlander", 0.3): ("Fail with pretrain size 150", "Fail with pretrain size 150",
                           "Outperform with pretrain size 150"),
    ("lunarlander", 0.4): ("Fail with pretrain size 150", "Fail with pretrain size 150",
                           "Outperform with pretrain size 150"),
}
"""The paper's tab:summary, cells in the order of :data:`SUMMARY_VARIANTS`."""


def paper_figures_conditions() -> list[dict]:
    """The union of every figure's conditions, each once."""
    return unique_conditions(c for fig in FIGURES.values() for c in fig.conditions())

BEYOND_LEARNERS = ("frozen_mixed_coach", "posterior_coach", "coteaching_coach", "classwise_coach")
"""The learners beyond the paper (docs/beyond.md), each a registered algorithm."""
BEYOND_REFERENCES = ("classifier_policy", "behaviour_cloning")
"""The references without feedback: what the clean pretraining set alone is worth."""
BEYOND = Figure(
    "beyond",
    "Beyond the paper: the paper's four algorithms, the learners from the diagnosis and the "
    "references without feedback (docs/beyond.md).",
    tuple(_comparison(d, n, MAIN_COMPARISON + BEYOND_LEARNERS + BEYOND_REFERENCES)
          for d, n in (("cartpole", 0.3), ("cartpole", 0.4), ("doorkey", 0.3), ("lunarlander", 0.3))),
    notes="fig:all_plot's CartPole conditions (N = 30, budget 1000), DoorKey and LunarLander at "
    "30 % noise with their defaults. Not in FIGURES: not a figure of the paper, so neither "
    "paper_figures nor the claim checks include it.",
)
"""The ``beyond`` grid's conditions and the figure ``python -m analysis`` draws of them."""


def _reference_panels() -> tuple[Panel, ...]:
    """One panel per CartPole pretraining set the paper's figures use (size, label noise)."""
    sets = sorted({(c["pretrain_size"], c["pretrain_noise"]) for fig in FIGURES.values()
                   for c in fig.conditions() if c["domain"] == "cartpole" and c["pretrain_size"] > 0})
    return tuple(Panel(f"Cart Pole, N = {size}, pretraining noise {noise:.0%}",
                       {"domain": "cartpole", "noise": 0.3, "pretrain_size": size, "pretrain_noise": noise},
                       "algorithm", BEYOND_REFERENCES) for size, noise in sets)


REFERENCES_AT_SIZES = Figure(
    "references",
    "The references without feedback at every CartPole pretraining set the figures use "
    "(docs/beyond.md): what the clean set alone is worth as it grows or gets noisy.",
    _reference_panels(),
    notes="Feedback noise and budget do not matter (no label is asked); noise = 0.3 names the "
    "condition. DoorKey's N = 12 and LunarLander's N = 150 are the beyond grid's. The "
    "figures' CartPole sampler is the appendix box: run it with --set pretrain_sampler=uniform_box.",
)
"""The ``references`` grid's conditions."""
FOLLOW_UP_LEARNER = "posterior_preload_coach"
"""The one learner the ``beyond`` grid's results suggested (docs/beyond.md "A follow-up
learner"); not a candidate of the selection rule, which was fixed before it existed."""
BEYOND_FOLLOW_UP = Figure(
    "beyond_followup",
    "The follow-up hypothesis: Posterior-weighted Preload COACH against Deep COACH and Deep "
    "COACH (Preload) on fig:all_plot's CartPole conditions (docs/beyond.md).",
    tuple(_comparison("cartpole", n, (FOLLOW_UP_LEARNER, "deep_coach", "deep_coach_preload"))
          for n in (0.3, 0.4)),
    notes="Run on fresh seeds 200-209 only; not in FIGURES.",
)
"""The ``beyond_followup`` grid's conditions."""
