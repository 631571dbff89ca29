"""The Ray Tune adapter: one trainable around :class:`candere.runs.run.Run`.

A class trainable (``tune.Trainable``), not a function trainable, because the run object
already has the shape Tune's class API asks for: ``setup`` builds it, ``step`` advances it
by a fixed number of environment steps and returns its metrics, ``save_checkpoint`` /
``load_checkpoint`` wrap ``Run.save`` / ``Run.restore`` (which continue bit-for-bit), and
``reset_config`` lets Tune reuse the worker process for the next trial (``reuse_actors``)
without paying for process start, imports and teacher loading again. All learning logic
stays in :mod:`candere.runs.run`, which runs and is tested without Ray.

The Tune config is a flat dict of :class:`candere.config.RunConfig` fields plus the
orchestration keys, split and validated by :func:`candere.trials.configs.split_config`
(pure Python, also the driver's check).
"""

from __future__ import annotations

import functools
import json
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

import torch
from ray import tune

from candere.environments.domains import get_domain
from candere.provenance import COMMIT_KEY, source_commit
from candere.trials.configs import DONE, split_config
from candere.trials.scores import TrialScores
from candere.trials.seed_batches import BATCH_SEEDS

if TYPE_CHECKING:
    from candere.teachers import Teacher

CHECKPOINT_FILE = "run.pt"
SCORES_FILE = "trial_scores.json"
"""Beside the run's state in a checkpoint: the trial-level scores' trailing window."""


@functools.lru_cache(maxsize=8)
def cached_teacher(domain: str) -> Teacher:
    """The committed expert of ``domain``, loaded once per worker process.

    The teacher is deterministic and holds no state that a run changes, so reusing it
    across trials (``reuse_actors``) leaves every run identical to a fresh one.
    """
    from candere.teachers import Teacher

    return Teacher.load(domain)


PROFILE_ENV = "CANDERE_PROFILE"
"""Environment variable: a folder where every trial writes a pyinstrument profile of its
worker's trial thread, from building the run to its end (``<trial id>.pyisession``;
``bench/bench_whole_trial.py --profile`` reads them). Unset: no profiling."""


def start_profiler():
    """A started ``pyinstrument.Profiler`` when :data:`PROFILE_ENV` is set, else ``None``."""
    if not os.environ.get(PROFILE_ENV):
        return None
    try:
        from pyinstrument import Profiler
    except ImportError as error:
        raise RuntimeError(f"{PROFILE_ENV} is set but pyinstrument is not installed "
                           "(pip install -e '.[bench]')") from error
    profiler = Profiler(interval=0.002)
    profiler.start()
    return profiler


def trial_threads(trainable: tune.Trainable) -> int:
    """Torch threads for a trial: its CPU share (at least 1)."""
    try:
        cpus = trainable.trial_resources.required_resources.get("CPU", 1)
    except AttributeError:  # not started by Tune
        cpus = 1
    return max(1, int(cpus))


class CandereTrainable(tune.Trainable):
    """One learning run as a Tune trial; each ``step`` is ``report_every`` environment steps."""

    def setup(self, config: dict) -> None:
        """Build the run from the trial config (and seed); set torch's threads."""
        torch.set_num_threads(trial_threads(self))
        self._build(config)

    def _build(self, config: dict) -> None:
        from candere.runs.batched import BatchedRun
        from candere.runs.run import Run

        self._profiler = start_profiler()
        self._cpu_start = time.process_time()
        """The worker's CPU seconds when this trial began (``trial/cpu_seconds`` counts from it)."""
        self.run_config, orchestration = split_config(config)
        self.report_every = int(orchestration["report_every"])
        teacher = cached_teacher(self.run_config.domain)
        seeds = orchestration.get(BATCH_SEEDS)
        device = orchestration["device"]
        if seeds is not None or device != "cpu":
            self.run = BatchedRun(self.run_config, seeds or [self.run_config.seed], teacher, device)
        else:
            self.run = Run(self.run_config, teacher=teacher)
        self.scores = TrialScores(seeds or [self.run_config.seed], self.run_config.steps,
                                  self.report_every, get_domain(self.run_config.domain).solved_return)
        self._returned = time.perf_counter()
        """When the last ``step`` returned (or the run was built): Tune's time starts there."""

    def step(self) -> dict:
        """Advance by ``report_every`` steps (less at the end); metrics plus ``done``.

        A batched trial reports ``env/steps``, ``done`` and each seed's metrics under
        ``per_seed/<seed>`` (:data:`candere.trials.seed_batches.PER_SEED`); every trial also reports the
        trial-level ``trial/*`` keys (:data:`candere.metrics.TRIAL_METRICS`) at the top level.
        ``time/report_seconds`` also counts the trial's time outside ``step`` since the
        previous one returned (Tune's result handling and checkpoints; a batched trial's seeds
        each count their share)."""
        from candere.runs.batched import BatchedRun
        from candere.trials.seed_batches import PER_SEED

        outside = time.perf_counter() - self._returned
        n = self.run.next_report(self.report_every)
        if isinstance(self.run, BatchedRun):
            reports = self.run.advance(n)
            for report in reports:
                report["time/report_seconds"] += outside / len(reports)
            metrics = {"env/steps": self.run.steps,
                       PER_SEED: {str(seed): report for seed, report in zip(self.run.seeds, reports,
                                                                         strict=True)}}
            returns = [report["eval/return_mean"] for report in reports]
        else:
            metrics = self.run.advance(n)
            metrics["time/report_seconds"] += outside
            returns = [metrics["eval/return_mean"]]
        metrics.update(self.scores.update(returns))
        metrics[DONE] = self.run.done
        metrics[COMMIT_KEY] = source_commit()
        metrics["trial/cpu_seconds"] = time.process_time() - self._cpu_start
        self._returned = time.perf_counter()
        return metrics

    def save_checkpoint(self, checkpoint_dir: str) -> None:
        """Write the whole run state (and the trial scores' window) into ``checkpoint_dir``."""
        self.run.save(Path(checkpoint_dir) / CHECKPOINT_FILE)
        (Path(checkpoint_dir) / SCORES_FILE).write_text(json.dumps(self.scores.state_dict()))

    def load_checkpoint(self, checkpoint: str | dict) -> None:
        """Restore the run state written by :meth:`save_checkpoint` (its seconds count as the
        run's ``time/setup_seconds``, not as Tune's)."""
        folder = Path(os.fspath(checkpoint))
        self.run.restore(folder / CHECKPOINT_FILE)
        if (folder / SCORES_FILE).is_file():  # checkpoints written before the trial scores lack it
            self.scores.load_state_dict(json.loads((folder / SCORES_FILE).read_text()))
        self._returned = time.perf_counter()

    def reset_config(self, new_config: dict) -> bool:
        """Rebuild the run from a new trial's config (actor reuse); always succeeds."""
        torch.set_num_threads(trial_threads(self))
        self.cleanup()
        self._build(new_config)
        return True

    def cleanup(self) -> None:
        """Close the run's environment (and write the trial's profile, :func:`start_profiler`)."""
        profiler = getattr(self, "_profiler", None)
        if profiler is not None:
            profiler.stop()
            folder = Path(os.environ[PROFILE_ENV])
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"{self.trial_id or 'trial'}.pyisession"
            partial = path.with_name(path.name + ".partial")
            profiler.last_session.save(str(partial))
            os.replace(partial, path)  # the name appears whole: a reader never sees half a profile
            self._profiler = None
        run = getattr(self, "run", None)
        if run is not None:
            if hasattr(run, "close"):
                run.close()
            else:
                run.env.close()
