"""Readings of the paper's open points as named variants: run settings on top of the defaults.

A *variant* is part of a condition (the ``variant`` key of
:data:`tune_configs.figures.CONDITION_KEYS`): its name stands for a set of
:class:`candere.config.RunConfig` settings that every trial of the condition gets on top of
the preset's. ``default`` is the package's defaults (no settings); the figures of the paper
run it. The reading study (``reading_study`` grid, docs/reading_study.md) switches one point
at a time from the defaults; a variant lists the algorithms it changes, so trials it would
leave identical to ``default`` are not run twice.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_VARIANT = "default"
"""The package's defaults: the reading every figure runs."""


@dataclass(frozen=True)
class Variant:
    """One switch of one open point of the paper."""

    point: str
    """The open point it reads differently (a heading of docs/reading_study.md)."""
    description: str
    settings: dict
    """RunConfig fields set on top of the preset's."""
    algorithms: tuple[str, ...] | None = None
    """The algorithms whose runs it changes (``None``: every algorithm)."""


_FILTERED = ("candere_coach", "candere_coach_no_ar")
"""The fig:all_plot algorithms with a classifier trained online."""

VARIANTS: dict[str, Variant] = {
    DEFAULT_VARIANT: Variant("base", "the package's defaults", {}),
    "entropy_published": Variant(
        "entropy", "Deep COACH's entropy bonus as published: beta 1.5 at the current state",
        {"entropy_coef": 1.5, "entropy_placement": "current"}),
    "entropy_batch": Variant(
        "entropy", "entropy bonus beta 0.3 over the minibatch's rows (the placement and value "
        "that made noise-free DoorKey learn, docs/reading.md)",
        {"entropy_coef": 0.3, "entropy_placement": "batch"}),
    "sgd": Variant(
        "actor optimiser", "the published plain step theta + alpha e_bar; at the paper's 5e-5 "
        "it does not move a 2x64 actor (DESIGN.md), so alpha = 5e-3",
        {"actor_optimizer": "sgd", "actor_lr": 5e-3}),
    "pretrain_mixed": Variant(
        "CartPole pretraining states", "pretraining states from trajectories of a 50 % expert, "
        "50 % random policy (the other domains' sampler) instead of the appendix box",
        {"pretrain_sampler": "mixed_policy"},
        (*_FILTERED, "deep_coach_preload")),
    "updates_from_first_event": Variant(
        "update start", "updates from the first feedback event instead of a full minibatch",
        {"min_buffer": 1}),
    "batch_rows": Variant(
        "minibatch unit", "the minibatch counts (state, action) rows: batch_size // window events",
        {"batch_unit": "rows"}),
    "online_clean_only": Variant(
        "classifier online training", "the classifier trains online on B_c only (not B_c + B_ar)",
        {"classifier_online_data": "clean"}, _FILTERED),
    "online_off": Variant(
        "classifier online training", "no online training of the classifier",
        {"classifier_online_data": "none"}, _FILTERED),
    "scaled_input": Variant(
        "learner input scaling", "the CartPole state divided by the appendix box half-widths "
        "(2.4, 2.4, 0.418, 0.418) before the actor, the buffer and the classifier see it "
        "(observation 'scaled'); the teacher keeps the raw state",
        {"observation": "scaled"}),
    "clean_start_states": Variant(
        "Deep COACH clean start", "Deep COACH's first N labels are clean (N states), not N x |A|",
        {"clean_start_unit": "states"}, ("deep_coach",)),
}
"""Every variant by name."""


def variant_settings(name: str) -> dict:
    """The run settings of variant ``name``; an unknown name lists the known ones."""
    try:
        return dict(VARIANTS[name].settings)
    except KeyError:
        raise ValueError(f"unknown variant {name!r}; known variants: {', '.join(VARIANTS)}") from None
