"""Run (or resume) one Tune experiment of explicit trial configs and summarise the outcome.

A new experiment is a :class:`ray.tune.Tuner` over :class:`TrialListSearcher`; an existing
experiment folder (``Tuner.can_restore``) is restored instead, with unfinished and errored
trials resumed from their last checkpoints, so rerunning the same command finishes a grid
without repeating a trial. Trials that fail are retried from their last checkpoint
(``FailureConfig(max_failures)``); one that keeps failing ends as errored while the others
finish, and :class:`Outcome` lists it.
"""

from __future__ import annotations

import json
import os
import posixpath
import sys
from dataclasses import dataclass, field

from ray import tune
from ray.tune.experiment import Trial

from candere.trials.configs import planned_steps, reached_last_step
from candere.tune.progress import ProgressLine
from candere.tune.results import DedupJsonLoggerCallback
from candere.tune.searcher import TrialListSearcher, repair_state
from candere.tune.storage import (
    filesystem,
    join,
    known_trial_ids,
    move_orphans,
    normalise_storage,
    trial_folder_name,
)
from candere.tune.trainable import CandereTrainable


@dataclass
class ExperimentSpec:
    """Everything one experiment needs."""

    name: str
    """Folder name under the storage root (``<grid alias>-<preset>``)."""
    trials: list[dict]
    storage: str
    checkpoint_every: int = 1
    keep_checkpoints: int | None = 2
    max_concurrent: int | None = None
    cpus_per_trial: int = 1
    max_failures: int = 2
    reuse_actors: bool = True
    gpus_per_trial: float = 0.0
    """GPUs per trial (a fraction lets several trials share one card)."""
    trainable: type = CandereTrainable
    progress_interval: float = 30.0
    loggers: list = field(default_factory=list)
    """``--logger`` callbacks (:mod:`candere.tune.loggers`); a resume uses this run's, not the
    ones the experiment started with."""

    @property
    def path(self) -> str:
        """The experiment folder (local path or URI)."""
        return join(self.storage, self.name)


@dataclass
class TrialError:
    """A trial that ended with an error."""

    trial_id: str
    config: dict
    message: str
    path: str


@dataclass
class Outcome:
    """How an experiment ended."""

    path: str
    resumed: bool
    finished: int
    """Trials whose last result says ``done`` (every planned environment step run)."""
    total: int
    """Trials of the experiment."""
    errors: list[TrialError] = field(default_factory=list)
    orphans: list[str] = field(default_factory=list)

    @property
    def unfinished(self) -> int:
        """Trials neither finished nor errored: the experiment was stopped (Ctrl-C, SIGTERM)
        before they ran to the end; rerunning the command resumes them."""
        return self.total - self.finished - len(self.errors)

    @property
    def ok(self) -> bool:
        """Every trial finished."""
        return not self.errors and self.unfinished == 0


def trial_dirname(trial: Trial) -> str:
    """Trial folder names that say what the trial is (Tune's ``trial_dirname_creator``)."""
    return trial_folder_name(trial.trial_id, trial.config)


def _tuner(spec: ExperimentSpec) -> tuple[tune.Tuner, bool, list[str]]:
    resources = {"cpu": spec.cpus_per_trial}
    if spec.gpus_per_trial:
        resources["gpu"] = spec.gpus_per_trial
    trainable = tune.with_resources(spec.trainable, resources)
    orphans: list[str] = []
    if tune.Tuner.can_restore(spec.path):
        known = known_trial_ids(spec.storage, spec.name)
        if known is not None:
            orphans = move_orphans(spec.storage, spec.name, known)
            fs, root = filesystem(spec.storage)
            repair_state(fs, posixpath.join(root, spec.name), spec.trials, len(known))
            tuner = tune.Tuner.restore(spec.path, trainable, resume_unfinished=True,
                                       resume_errored=True)
            use_loggers(tuner, spec.loggers)
            return tuner, True, orphans
        # Killed before Tune saved a readable experiment state (none yet, or the only one
        # cut short mid-write): Tune cannot restore it, so the experiment starts afresh and
        # the trial folders of the killed run go to .orphans/ (their trials run again).
        orphans = move_orphans(spec.storage, spec.name, set())
    total_steps = sum(planned_steps(t) for t in spec.trials)
    tuner = tune.Tuner(
        trainable,
        param_space={},
        tune_config=tune.TuneConfig(
            search_alg=TrialListSearcher(spec.trials),
            num_samples=len(spec.trials),
            max_concurrent_trials=spec.max_concurrent,
            reuse_actors=spec.reuse_actors,
            trial_dirname_creator=trial_dirname,
        ),
        run_config=tune.RunConfig(
            name=spec.name,
            storage_path=normalise_storage(spec.storage),
            verbose=0,
            callbacks=[DedupJsonLoggerCallback(),
                       ProgressLine(spec.name, len(spec.trials), total_steps,
                                    spec.progress_interval), *spec.loggers],
            failure_config=tune.FailureConfig(max_failures=spec.max_failures),
            checkpoint_config=tune.CheckpointConfig(
                num_to_keep=spec.keep_checkpoints,
                checkpoint_frequency=spec.checkpoint_every,
                checkpoint_at_end=True,
            ),
        ),
    )
    return tuner, False, orphans


def use_loggers(tuner: tune.Tuner, loggers: list) -> None:
    """Make a restored tuner log with ``loggers`` (this command's ``--logger``) instead of the
    ones its experiment was started with: Tune restores the callbacks with the experiment,
    and the loggers come after the ``result.json`` writer, which cleans a trial's file first."""
    from candere.tune.loggers import SeriesLogger

    local = getattr(tuner, "_local_tuner", None)  # Tune's own; a Ray Client tuner has none
    if local is None:
        return
    run_config = local.get_run_config()
    kept = [c for c in (run_config.callbacks or []) if not isinstance(c, SeriesLogger)]
    run_config.callbacks = kept + list(loggers)


def _last_line(text: str) -> str:
    lines = [line for line in str(text).strip().splitlines() if line.strip()]
    return lines[-1] if lines else str(text)


def _cluster_cpus() -> int:
    import ray

    return int(ray.cluster_resources().get("CPU", 1)) if ray.is_initialized() else 1


def run_experiment(spec: ExperimentSpec) -> Outcome:
    """Run or resume ``spec``'s experiment to the end; errors are collected, not raised."""
    # Only our result.json writer: no progress.csv / TensorBoard files (which would repeat
    # rows after a resume); analysis reads result.json.
    os.environ["TUNE_DISABLE_AUTO_CALLBACK_LOGGERS"] = "1"
    os.environ["RAY_AIR_NEW_OUTPUT"] = "0"  # legacy output path: silent at verbose=0
    # With a searcher other than Tune's grid generator, Tune keeps at most ONE trial pending
    # by default, which starves a cluster; allow as many pending trials as there are CPUs.
    os.environ.setdefault("TUNE_MAX_PENDING_TRIALS_PG", str(max(16, _cluster_cpus())))
    tuner, resumed, orphans = _tuner(spec)
    results = tuner.fit()
    errors, finished = [], 0
    for result in results:
        if result.error is not None:
            config = result.config or {}
            errors.append(TrialError(
                trial_id=str((result.metrics or {}).get("trial_id", "?")), config=config,
                message=_last_line(result.error), path=str(result.path),
            ))
        elif reached_last_step(result.metrics):
            finished += 1
    # Tune ends fit() without an error on Ctrl-C: trials it stopped, never started or never
    # handed out are in the saved state as unfinished, and must not be counted as finished.
    return Outcome(path=spec.path, resumed=resumed, finished=finished, total=len(spec.trials),
                   errors=errors, orphans=orphans)


def print_outcome(outcome: Outcome, out=None) -> None:
    """Print how an experiment ended on ``out`` (default stderr): resumed or ran, the finished
    and errored trials, each error with the path of its traceback, and the unfinished ones."""
    out = out or sys.stderr
    state = "resumed" if outcome.resumed else "ran"
    print(f"{state} {outcome.path}: {outcome.finished} trials finished, "
          f"{len(outcome.errors)} errored", file=out)
    if outcome.orphans:
        print(f"moved {len(outcome.orphans)} trial folders unknown to the experiment state "
              f"into .orphans/", file=out)
    for error in outcome.errors:
        condition = {k: error.config.get(k) for k in ("domain", "algorithm", "noise", "budget",
                                                        "pretrain_size", "seed")}
        print(f"trial {error.trial_id} {json.dumps(condition)} failed: {error.message}\n"
              f"  full traceback in {error.path}/error.txt", file=out)
    if outcome.unfinished:
        print(f"{outcome.unfinished} of {outcome.total} trials did not finish (the experiment "
              "was stopped); rerun the same command to resume them", file=out)
    elif outcome.errors:
        print("rerun the same command to retry the errored trials", file=out)
