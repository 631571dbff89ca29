"""Run sizes for the grids: ``paper``, ``local`` and ``smoke``, as overrides of one definition.

A :class:`Preset` says how big each trial of a grid is: the seeds, the run settings of
:class:`candere.config.RunConfig` shared by every domain (actor width, batch, evaluation),
the per-domain settings (mostly the horizon ``steps``), and how often Tune checkpoints. The
condition keys of a trial (domain, algorithm, noise, budget, pretraining size and noise)
come from the figure, never from the preset, so the same figure is run at every size.

``paper`` is the one full definition; ``local`` and ``smoke`` are built from it with
:meth:`Preset.override`, so a setting that is not overridden is the paper's.

The paper does not state its horizons; ``paper`` uses CartPole 30k, DoorKey 50k and
LunarLander 100k environment steps (the budgets of 1000 / 500 / 5000 labels at one label per
10 steps are spent by 10k / 5k / 50k steps, so every horizon leaves room for the
"unlearning" after the budget is gone). See docs/orchestration.md for the sizes and costs.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

from candere.trials.configs import complete_trial
from tune_configs.variants import DEFAULT_VARIANT, variant_settings


@dataclass(frozen=True)
class Preset:
    """One size of every grid."""

    name: str
    """``paper``, ``local`` or ``smoke``."""
    description: str
    seeds: tuple[int, ...]
    """The seeds of every condition (each seed is its own trial)."""
    run: dict = field(default_factory=dict)
    """RunConfig fields set for every domain (tuples for widths)."""
    per_domain: dict = field(default_factory=dict)
    """``{domain: {field: value}}``, applied after :attr:`run` (e.g. ``steps``)."""
    checkpoint_every: int = 1
    """Tune iterations between checkpoints (a checkpoint is also written at the end)."""
    keep_checkpoints: int | None = 2
    """Checkpoints kept per trial; ``None`` keeps all."""
    report_every: int | None = None
    """Environment steps per Tune iteration; ``None``: the trial's ``eval_every``."""
    seeds_per_trial: int = 1
    """Seeds of a condition run as one batched trial (``--seeds-per-trial``), chosen by
    measurement (``bench/bench_seed_batch.py``, docs/performance.md): at the local preset's
    2x64 actor a 10-seed batch costs about 3x one seed per step; at the paper width a step
    is arithmetic-bound on a CPU and batching gains little, while one seed per trial spreads
    over a cluster's CPUs."""

    def override(self, name: str, description: str, *, run: dict | None = None,
                 per_domain: dict | None = None, **changes) -> Preset:
        """A copy with ``run`` and ``per_domain`` merged key by key and other fields replaced."""
        merged_domains = {d: dict(v) for d, v in self.per_domain.items()}
        for domain, values in (per_domain or {}).items():
            merged_domains.setdefault(domain, {}).update(values)
        return dataclasses.replace(
            self, name=name, description=description, run={**self.run, **(run or {})},
            per_domain=merged_domains, **changes,
        )

    def run_settings(self, domain: str) -> dict:
        """The RunConfig fields this preset sets for ``domain`` (JSON-friendly values)."""
        settings = {**self.run, **self.per_domain.get(domain, {})}
        return {k: list(v) if isinstance(v, tuple) else v for k, v in settings.items()}

    def trial_config(self, condition: dict, seed: int) -> dict:
        """The complete flat Tune config of one trial: condition, seed, run settings, the
        settings of the condition's variant (on top of the preset's), ``report_every``, then
        every other RunConfig field at its default
        (:func:`candere.trials.configs.complete_trial`)."""
        config = {**condition, "seed": int(seed), **self.run_settings(condition["domain"])}
        config.update(variant_settings(condition.get("variant", DEFAULT_VARIANT)))
        if self.report_every is not None:
            config["report_every"] = int(self.report_every)
        return complete_trial(config)


def _paper() -> Preset:
    return Preset(
        name="paper",
        description="the paper's settings: 10 seeds, 2x1024 actor, batch 256, full horizons "
        "(CartPole 30k, DoorKey 50k, LunarLander 100k steps); for a Ray cluster",
        seeds=tuple(range(10)),
        run={"actor_hidden": (1024, 1024), "batch_size": 256, "eval_every": 1000,
             "eval_episodes": 10},
        per_domain={"cartpole": {"steps": 30_000}, "doorkey": {"steps": 50_000},
                    "lunarlander": {"steps": 100_000}},
        checkpoint_every=1,
        keep_checkpoints=2,
    )


@functools.cache
def presets() -> dict[str, Preset]:
    """Every preset by name: ``paper`` and its two overrides ``local`` and ``smoke``."""
    paper = _paper()
    local = paper.override(
        "local",
        "real learning on a 2-core machine: 3 seeds, 2x64 actor, batch 64, CartPole 15k, "
        "DoorKey 20k, LunarLander 30k steps",
        seeds=(0, 1, 2),
        run={"actor_hidden": (64, 64), "batch_size": 64},
        per_domain={"cartpole": {"steps": 15_000}, "doorkey": {"steps": 20_000},
                    "lunarlander": {"steps": 30_000}},
        keep_checkpoints=4,
        seeds_per_trial=10,
    )
    smoke = paper.override(
        "smoke",
        "every grid end to end in minutes: 1 seed, 300 steps, 2x16 actor, batch 8",
        seeds=(0,),
        run={"actor_hidden": (16, 16), "batch_size": 8, "eval_every": 100, "eval_episodes": 2,
             "buffer_capacity": 1000, "classifier_hidden": (16, 16),
             "classifier_pretrain_epochs": 5},
        per_domain={domain: {"steps": 300} for domain in ("cartpole", "doorkey", "lunarlander")},
        keep_checkpoints=None,
    )
    return {"smoke": smoke, "local": local, "paper": paper}


def get_preset(name: str) -> Preset:
    """The preset called ``name``; an unknown name lists the known ones."""
    known = presets()
    if name not in known:
        raise ValueError(f"unknown preset {name!r}; known presets: {', '.join(known)}")
    return known[name]
