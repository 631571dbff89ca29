"""A cost model of one trial, to print estimated CPU-hours per grid and preset.

The update dominates a step once the buffer holds a minibatch (env steps cost 13-200 us),
so the model is a measured table of milliseconds per environment step of a CANDERE-COACH
run (actor and classifier updates; the baselines are cheaper), per domain and actor width
with the presets' batch sizes, on one torch thread of this 2-core machine (torch 2.13 CPU).
Measured with ``bench/bench_tune.py --cost`` (see docs/orchestration.md).
Where whole trials were timed (CartPole at 1024 and 2x256, :data:`WHOLE_TRIAL_MS_PER_STEP`), their
measured cost replaces the bench's.
"""

from __future__ import annotations

import math

from candere.trials.configs import complete_trial
from candere.trials.seed_batches import trial_seeds

MS_PER_STEP: dict[str, dict[int, float]] = {
    # domain: {actor width: ms per env step}; widths 16 / 64 / 256 / 1024 with batch
    # 8 / 64 / 256 / 256 (the smoke / local / - / paper presets).
    "cartpole": {16: 2.7, 64: 4.6, 256: 15.4, 1024: 139.0},
    "doorkey": {16: 2.5, 64: 8.3, 256: 22.8, 1024: 197.0},
    "lunarlander": {16: 1.8, 64: 4.1, 256: 19.4, 1024: 162.0},
}
# CartPole at 64 wide is the whole single-seed trial (a plain Run, CANDERE-COACH and Deep COACH
# at 30 % and 40 %: 4.61 ms a step by bench/fit_cost.py, docs/performance.md "Whole trials").
TABLE_BATCH: dict[int, int] = {16: 8, 64: 64, 256: 256, 1024: 256}
"""The minibatch each width of :data:`MS_PER_STEP` was measured with (the presets'). Another
minibatch scales the step linearly (:func:`ms_per_step`): the 10-seed fig:all_plot CartPole
grid at 2x64 and batch 256 took 397 s per trial with a core to itself (7 trials timed whole,
314-449 s), 3.7x the 108 s of a local batch-64 trial (:data:`WHOLE_TRIAL_MARGINAL`'s fit),
for 4x the batch (docs/performance.md)."""
SETUP_SECONDS = 0.5
"""Building a run with a cached teacher (pretraining included)."""
ITERATION_OVERHEAD_SECONDS = 0.03
"""Tune's cost per iteration: result processing and a small checkpoint."""
ONE_HIDDEN_LAYER_SHARE: dict[int, float] = {1024: 22.4 / 155.0}
"""An actor of one hidden layer of this width (the ``linear2`` size: 1024, batch 256) costs
this share of the two-hidden-layer step of the same width: a single-seed CartPole
CANDERE-COACH update step of 22.4 ms at (1024,) against 155.0 ms at (1024, 1024), both
measured in one run of ``bench/bench_seed_batch.py --only "local candere_coach,paper
candere_coach,paper linear2 candere_coach" --sizes 1`` on an idle 2-core AMD EPYC
(docs/performance.md). Used only where :data:`WHOLE_TRIAL_MS_PER_STEP` has no entry (DoorKey and
LunarLander). Other widths of one layer are priced as two layers (an overestimate)."""
BATCH_MARGINAL: dict[int, float] = {16: 0.25, 64: 0.25, 256: 1.36, 1024: 0.97}
"""Seed batching (``batch_seeds``): each seed beyond the first adds this share of a single
seed's step cost, per actor width. Measured with ``bench/bench_seed_batch.py`` at 2x64
(S=10: 3.1-3.5x one seed's step, so 0.23-0.28), 2x256 / batch 256 (CANDERE-COACH, S=10: 13.3x
a single ``Run``'s step, so 1.36; Deep COACH 11.3x) and 2x1024 (9.8x, 0.97), under load
(docs/performance.md); 2x16 is not measured (taken as 2x64). Above 1 batching costs more than
the seeds run apart, which is why those widths run one seed per trial by default
(``candere.tune.cli.UNBATCHED_WIDTH``)."""


WHOLE_TRIAL_MARGINAL: dict[str, dict[int, float]] = {"cartpole": {64: 0.11, 256: 1.68}}
"""Per domain and actor width, the seed-batching marginal fitted to whole trials; it replaces
:data:`BATCH_MARGINAL` there. CartPole at 2x256 / batch 256: a 10-seed CANDERE-COACH trial of
fig:all_plot's 40 % panel took 326 s for its 5000-step report, where the panel's single-seed
CANDERE-COACH trials, two at a time, took 20.2 s per 1000 steps once updates ran (mean of
their reports from 4000 steps on): ``1 + 9 m = 16.2`` (docs/performance.md, "Where seed
batching stops paying"). CartPole at 2x64: the 10-seed grid ``cartpole_figures --preset
local --seeds 0-9`` took 2.60 CPU-hours (1 h 18 min on 2 cores, idle), less the evaluation
time that lockstep evaluation saves (a 10-seed trial's 19.2 s of evaluation became 6.5 s of
its 170 s, ``bench/bench_whole_trial.py`` idle: 7.5 %), is 2.41 CPU-hours, i.e. 108 s per
trial: ``1 + 9 m = (108 - 5.45) / 51`` (docs/performance.md, "Whole trials"). A grid's
trials mix algorithms cheaper than the CANDERE-COACH step of :data:`MS_PER_STEP`, so this
prices a 10-seed CANDERE-COACH trial alone about a third low."""


WHOLE_TRIAL_MS_PER_STEP: dict[str, dict[tuple[int, int], float]] = {
    "cartpole": {(1024, 2): 212.0, (1024, 1): 31.8, (256, 2): 16.9},
}
"""Per domain and (actor width, hidden layers), the milliseconds per environment step of
single-seed trials timed whole (``time_this_iter_s`` summed over a trial's ``result.json``,
divided by its steps), at the width's :data:`TABLE_BATCH`; it replaces :data:`MS_PER_STEP`
and :data:`ONE_HIDDEN_LAYER_SHARE` there. At 1024 wide whole trials cost 1.5-1.6x what the
bench's table and share price (139 and 20.1 ms; 1.4x the 155.0 and 22.4 ms of one later bench
run; what else a trial does was not split out).

- CartPole at 2x1024 (``--size hidden2``): the two cheapest trials of the fig:all_plot 40 %
  grid, 53.5 min (CANDERE-COACH seed 2, beside the grid's other trials and, for its first
  9,000 steps, another grid and the test suite) and 52.6 min (Deep COACH seed 2, beside Deep
  COACH seed 1 with nothing else running) for 15k steps: 212 ms a step, where the bench's
  table gave 139.
- CartPole at 1x1024 (``--size linear2``): the fig:all_plot 30 % grid at seeds 0-2, 12 trials
  of the four algorithms two at a time with nothing else running, 5.0-9.6 min each, 95.5 min
  in all: 31.8 ms a step, where :data:`ONE_HIDDEN_LAYER_SHARE` gave 20.1.
- CartPole at 2x256 / batch 256 (the size ladder's rung): the fig:all_plot 40 % panel's ten
  single-seed CANDERE-COACH trials, two at a time with nothing else running, 3.5-5.6 min each,
  253.5 s on average: 16.9 ms a step, where the bench's table gave 15.4 (the baselines' trials
  run cheaper, so this prices a grid of all four algorithms somewhat high).

Both in docs/performance.md, "Grids". DoorKey and LunarLander at 1024 are not timed whole and
stay on the bench's table."""


BATCHED_MS_PER_STEP: dict[str, tuple[float, float]] = {
    "cartpole": (0.107, 1.152),
    "lunarlander": (0.0, 1.290),
    "doorkey": (0.0, 1.265),
}
"""Per domain, a seed-batched trial at the local preset's width (2x64, batch 64, window 10) as a
whole trial costs ``batch + seed * S`` CPU milliseconds per environment step: the batch's own
and each seed's, fitted by ``bench/fit_cost.py`` to whole trials of CANDERE-COACH and Deep COACH
at 30 % and 40 % noise (10 and 30 seeds) timed by ``bench/bench_whole_trial.py``
(docs/performance.md, "What a trial costs, by domain"; their ``trial/cpu_seconds``, the worker's
own CPU). Where a domain has an entry it replaces :data:`MS_PER_STEP` times :func:`batch_factor`
for batched trials of actors up to 128 wide; another minibatch scales the seeds' part linearly
(as :func:`ms_per_step`). LunarLander and DoorKey were timed at 10 seeds only: their batch's own
part is taken as 0 (CartPole's is 1 % of a 10-seed trial) and their seeds' part is the mean of
the two algorithms' mean 10-seed trial CPU, per seed and step: LunarLander 416.7 s
(CANDERE-COACH) and 346-369 s (Deep COACH, three trials), 387 s on average for 30,000 steps;
DoorKey (at ``7bd2cf9``) 161.3 and 300.3 s (CANDERE-COACH, two trials, the second beside a test
run) and 241.8, 288.7 and 295.5 s (Deep COACH, three trials), 253.1 s on average for 20,000
steps. DoorKey was priced by :data:`MS_PER_STEP` before, fitted before its evaluation moved to
NumPy and its encoder to one call: about 2.9x these trials."""
BATCHED_WIDTHS = (16, 128)
"""Actor widths (widest hidden layer) that :data:`BATCHED_MS_PER_STEP` prices."""


def batch_factor(width: int, seeds: int, domain: str | None = None) -> float:
    """Cost of one step of ``seeds`` batched seeds, in single-seed steps (1 for one seed);
    ``domain``'s :data:`WHOLE_TRIAL_MARGINAL` where it has one for the nearest width."""
    table = {**BATCH_MARGINAL, **WHOLE_TRIAL_MARGINAL.get(domain or "", {})}
    nearest = min(table, key=lambda w: abs(math.log2(w) - math.log2(max(1, width))))
    return 1.0 + table[nearest] * (max(1, seeds) - 1)


def ms_per_step(domain: str, width: int, layers: int = 2, batch: int | None = None) -> float:
    """Milliseconds per env step for ``domain`` and an actor of ``layers`` hidden layers of
    ``width`` (nearest measured width; :data:`WHOLE_TRIAL_MS_PER_STEP` where it has the width
    and layers, else one layer by :data:`ONE_HIDDEN_LAYER_SHARE`), with a
    minibatch of ``batch`` events (default: the one the width was measured with,
    :data:`TABLE_BATCH`; another scales the step linearly)."""
    table = MS_PER_STEP.get(domain, MS_PER_STEP["cartpole"])
    nearest = min(table, key=lambda w: abs(math.log2(w) - math.log2(max(1, width))))
    scale = 1.0 if batch is None else batch / TABLE_BATCH[nearest]
    whole = WHOLE_TRIAL_MS_PER_STEP.get(domain, {}).get((nearest, min(layers, 2)))
    if whole is not None:
        return whole * scale
    share = ONE_HIDDEN_LAYER_SHARE.get(nearest, 1.0) if layers == 1 else 1.0
    return table[nearest] * share * scale


def trial_seconds(config: dict) -> float:
    """Estimated CPU-seconds of one trial config (flat Tune config, completed as
    :func:`candere.trials.configs.complete_trial`; a seed-batched trial at
    :func:`batch_factor` times a single seed's step cost)."""
    config = complete_trial(config)
    width = int(max(config["actor_hidden"]))
    layers = len(config["actor_hidden"])
    steps = int(config["steps"])
    iterations = math.ceil(steps / int(config["report_every"]))
    seeds = len(trial_seeds(config))
    batched = BATCHED_MS_PER_STEP.get(config["domain"])
    if seeds > 1 and batched is not None and BATCHED_WIDTHS[0] <= width <= BATCHED_WIDTHS[1]:
        own, per_seed = batched
        scale = int(config["batch_size"]) / TABLE_BATCH[64]
        return steps * (own + per_seed * scale * seeds) / 1000.0 + iterations * ITERATION_OVERHEAD_SECONDS
    return (SETUP_SECONDS * seeds
            + steps * ms_per_step(config["domain"], width, layers, int(config["batch_size"]))
            * batch_factor(width, seeds, config["domain"]) / 1000.0
            + iterations * ITERATION_OVERHEAD_SECONDS)


def grid_cpu_hours(trials: list[dict], cpus_per_trial: int = 1) -> float:
    """Estimated CPU-hours of a list of trial configs."""
    return sum(trial_seconds(t) for t in trials) * cpus_per_trial / 3600.0
