"""Named grids: one per figure or table of the paper, and ``paper_figures``, their union.

A :class:`Grid` is a list of conditions (from :data:`tune_configs.figures.FIGURES`, so what
is run is what ``analysis`` draws); :meth:`Grid.trials` crosses them with a preset's seeds
and run settings into flat Tune configs, each distinct trial once. Names are the paper's
LaTeX labels (``fig:exp1``, ``tab:summary``); the filesystem-friendly alias with ``_`` for
``:`` (``fig_exp1``) names the same grid and is used for experiment folders.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

from tune_configs.figures import (
    BEYOND,
    BEYOND_FOLLOW_UP,
    FIGURES,
    REFERENCES_AT_SIZES,
    paper_figures_conditions,
    unique_conditions,
)
from tune_configs.presets import Preset
from tune_configs.variants import VARIANTS

PAPER_FIGURES = "paper_figures"
"""The name of the union grid."""
CARTPOLE_FIGURES = "cartpole_figures"
"""The CartPole reproduction: the CartPole conditions of :data:`CARTPOLE_FIGURE_LABELS`."""
READING_STUDY = "reading_study"
"""The grid of the paper's open points: every variant of :data:`VARIANTS` on fig:all_plot's
CartPole conditions (30 % and 40 % noise, N = 30, budget 1000), 10 seeds."""
READING_STUDY_SEEDS = tuple(range(10))
"""The seeds that choose a reading (docs/reading_study.md); the chosen reading is reported
again on held-out seeds (``--seeds 100-109``)."""
BEYOND_GRID = "beyond"
"""The learners beyond the paper and the references (docs/beyond.md) on fig:all_plot's CartPole
conditions, DoorKey and LunarLander at 30 %: seeds 0-9 choose, ``--seeds 100-109`` report."""
REFERENCES_GRID = "references"
"""The classifier alone and behaviour cloning at every CartPole pretraining set of the figures
(docs/beyond.md "The references at every pretraining set"), seeds 0-9."""
FOLLOW_UP_GRID = "beyond_followup"
"""The follow-up learner of docs/beyond.md against Deep COACH and Preload on fig:all_plot's
CartPole conditions, on seeds no earlier result used (:data:`FOLLOW_UP_SEEDS`)."""
FOLLOW_UP_SEEDS = tuple(range(200, 210))
"""Fresh seeds for the follow-up hypothesis: the beyond grid chose on 0-9 and reported 100-109."""
CARTPOLE_FIGURE_LABELS = (
    "fig:exp1", "fig:all_plot", "fig:abaltion_ot_n30_pr", "fig:reward_CP_CANOR_N30",
    "fig:pure_ratio_CP_CANOR_N30", "fig:CANDERE_noisy_dataset", "fig:candere_tamaer", "tab:summary",
)


def alias(name: str) -> str:
    """The filesystem-friendly form of a grid name (``fig:exp1`` -> ``fig_exp1``)."""
    return name.replace(":", "_")


@dataclass(frozen=True)
class Grid:
    """A named list of conditions to run over a preset's seeds."""

    name: str
    description: str
    conditions: tuple[dict, ...]
    seeds: tuple[int, ...] | None = None
    """Seeds of the grid at the ``local`` and ``paper`` presets (``None``: the preset's);
    ``smoke`` keeps its one seed, and ``--seeds`` overrides both."""

    @property
    def alias(self) -> str:
        """Filesystem-friendly name, used for the experiment folder."""
        return alias(self.name)

    def domains(self) -> tuple[str, ...]:
        """The domains of the grid's conditions, sorted."""
        return tuple(sorted({c["domain"] for c in self.conditions}))

    def seeds_at(self, preset: Preset) -> tuple[int, ...]:
        """The seeds this grid runs at ``preset``."""
        if self.seeds is not None and preset.name != "smoke":
            return self.seeds
        return preset.seeds

    def trials(self, preset: Preset, seeds: tuple[int, ...] | None = None) -> list[dict]:
        """Flat Tune configs, condition by condition and seed by seed, each distinct one once.

        ``seeds``: instead of :meth:`seeds_at` (the ``--seeds`` option)."""
        seen, out = set(), []
        for condition in self.conditions:
            for seed in seeds if seeds is not None else self.seeds_at(preset):
                config = preset.trial_config(condition, seed)
                key = json.dumps(config, sort_keys=True)
                if key not in seen:
                    seen.add(key)
                    out.append(config)
        return out


@functools.cache
def grids() -> dict[str, Grid]:
    """Every grid by its name: each figure label of ``FIGURES``, ``paper_figures``,
    ``cartpole_figures``, ``reading_study`` and ``beyond``."""
    out = {
        label: Grid(label, figure.caption, tuple(figure.conditions()))
        for label, figure in FIGURES.items()
    }
    out[PAPER_FIGURES] = Grid(
        PAPER_FIGURES, "the union of every figure and table, each distinct trial once",
        tuple(paper_figures_conditions()),
    )
    out[CARTPOLE_FIGURES] = Grid(
        CARTPOLE_FIGURES, "the CartPole panels of the figures the reproduction publishes "
        f"({', '.join(CARTPOLE_FIGURE_LABELS)}), each distinct trial once",
        tuple(unique_conditions(
            c for label in CARTPOLE_FIGURE_LABELS for c in FIGURES[label].conditions()
            if c["domain"] == "cartpole"
        )),
    )
    out[READING_STUDY] = Grid(
        READING_STUDY, "one-at-a-time switches of the paper's open points from the defaults "
        "(tune_configs/variants.py) on fig:all_plot's CartPole conditions, 10 seeds",
        tuple(reading_study_conditions()), seeds=READING_STUDY_SEEDS,
    )
    out[BEYOND_GRID] = Grid(BEYOND_GRID, BEYOND.caption, tuple(BEYOND.conditions()),
                            seeds=READING_STUDY_SEEDS)
    out[REFERENCES_GRID] = Grid(REFERENCES_GRID, REFERENCES_AT_SIZES.caption,
                                tuple(REFERENCES_AT_SIZES.conditions()), seeds=READING_STUDY_SEEDS)
    out[FOLLOW_UP_GRID] = Grid(FOLLOW_UP_GRID, BEYOND_FOLLOW_UP.caption,
                               tuple(BEYOND_FOLLOW_UP.conditions()), seeds=FOLLOW_UP_SEEDS)
    return out


def reading_study_conditions() -> list[dict]:
    """fig:all_plot's CartPole conditions under every variant that changes them, in
    :data:`VARIANTS` order (so a partial run holds the first variants whole)."""
    base = [c for c in FIGURES["fig:all_plot"].conditions() if c["domain"] == "cartpole"]
    out = []
    for name, variant in VARIANTS.items():
        for condition in base:
            if variant.algorithms is None or condition["algorithm"] in variant.algorithms:
                out.append({**condition, "variant": name})
    return unique_conditions(out)


def get_grid(name: str) -> Grid:
    """The grid called ``name`` or by its alias (``fig_exp1``); unknown names list the known."""
    known = grids()
    by_alias = {alias(n): n for n in known}
    if name in known:
        return known[name]
    if name in by_alias:
        return known[by_alias[name]]
    raise ValueError(f"unknown grid {name!r}; known grids: {', '.join(known)} "
                     f"(or with '_' for ':', e.g. fig_exp1)")
