"""The Ray Tune adapter: one trainable around :class:`candere.run.Run`.

A class trainable (``tune.Trainable``), not a function trainable, because the run object
already has the shape Tune's class API asks for: ``setup`` builds it, ``step`` advances it
by a fixed number of environment steps and returns its metrics, ``save_checkpoint`` /
``load_checkpoint`` wrap ``Run.save`` / ``Run.restore`` (which continue bit-for-bit), and
``reset_config`` lets Tune reuse the worker process for the next trial (``reuse_actors``)
without paying for process start, imports and teacher loading again. All learning logic
stays in :mod:`candere.run`, which runs and is tested without Ray.

The Tune config is a flat dict of :class:`candere.config.RunConfig` fields plus the
orchestration keys of :data:`ORCHESTRATION_KEYS`, stripped before validation.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import torch
from ray import tune

from candere.config import RunConfig
from candere.provenance import COMMIT_KEY, source_commit

ORCHESTRATION_KEYS = ("report_every", "variant", "lane_seeds", "device")
"""Tune config keys that are not run settings: ``report_every`` = environment steps per
Tune iteration (default: the run's ``eval_every``); ``variant`` = the name of the reading
whose settings the config already holds (``tune_configs.variants``), a label for analysis;
``lane_seeds`` = the seeds of a batched trial (:mod:`candere.orchestration.batching`; the
first equals ``seed``); ``device`` = where the (stacked) networks live, ``cpu`` (default),
``cuda`` or ``auto``."""

CHECKPOINT_FILE = "run.pt"



def split_config(config: dict) -> tuple[RunConfig, dict]:
    """Split a Tune config into a validated :class:`RunConfig` and the orchestration keys.

    Raises ``ValueError`` (from :meth:`RunConfig.from_dict`) for an unknown key or a value
    out of range, and for a ``report_every`` below 1.
    """
    orchestration = {key: config[key] for key in ORCHESTRATION_KEYS if key in config}
    run_config = RunConfig.from_dict({k: v for k, v in config.items() if k not in ORCHESTRATION_KEYS})
    report_every = orchestration.setdefault("report_every", run_config.eval_every)
    if int(report_every) != report_every or report_every < 1:
        raise ValueError(f"report_every must be an integer >= 1, got {report_every}")
    seeds = orchestration.get("lane_seeds")
    if seeds is not None:
        if (not isinstance(seeds, (list, tuple)) or not seeds
                or any(int(s) != s or s < 0 for s in seeds) or len(set(seeds)) != len(seeds)
                or seeds[0] != run_config.seed):
            raise ValueError(f"lane_seeds must be distinct integers >= 0 starting with the "
                             f"trial's seed {run_config.seed}, got {seeds}")
    device = orchestration.setdefault("device", "cpu")
    if device not in ("cpu", "cuda", "auto") and not str(device).startswith("cuda:"):
        raise ValueError(f"device must be cpu, cuda, cuda:N or auto, got {device!r}")
    return run_config, orchestration


@functools.lru_cache(maxsize=8)
def cached_teacher(domain: str):
    """The committed expert of ``domain``, loaded once per worker process.

    The teacher is deterministic and holds no state that a run changes, so reusing it
    across trials (``reuse_actors``) leaves every run identical to a fresh one.
    """
    from candere.teachers import Teacher

    return Teacher.load(domain)


def trial_threads(trainable: tune.Trainable) -> int:
    """Torch threads for a trial: its CPU share (at least 1)."""
    try:
        cpus = trainable.trial_resources.required_resources.get("CPU", 1)
    except AttributeError:  # not started by Tune
        cpus = 1
    return max(1, int(cpus))


def reached_last_step(result: dict | None) -> bool:
    """Whether a trial's (last) result says it ran every planned step (``step`` sets ``done``).
    Tune's own status cannot tell: a trial it stops on Ctrl-C is TERMINATED as well."""
    return bool(result) and result.get("done") is True


class CandereTrainable(tune.Trainable):
    """One learning run as a Tune trial; each ``step`` is ``report_every`` environment steps."""

    def setup(self, config: dict) -> None:
        """Build the run from the trial config (and seed); set torch's threads."""
        torch.set_num_threads(trial_threads(self))
        self._build(config)

    def _build(self, config: dict) -> None:
        from candere.batched import BatchedRun
        from candere.run import Run

        self.run_config, orchestration = split_config(config)
        self.report_every = int(orchestration["report_every"])
        teacher = cached_teacher(self.run_config.domain)
        seeds = orchestration.get("lane_seeds")
        device = orchestration["device"]
        if seeds is not None or device != "cpu":
            self.run = BatchedRun(self.run_config, seeds or [self.run_config.seed], teacher, device)
        else:
            self.run = Run(self.run_config, teacher=teacher)

    def step(self) -> dict:
        """Advance by ``report_every`` steps (less at the end); metrics plus ``done``.

        A batched trial reports ``env/steps``, ``done`` and each seed's metrics under
        ``lanes/<seed>`` (:data:`candere.orchestration.batching.LANES`)."""
        from candere.batched import BatchedRun
        from candere.orchestration.batching import LANES

        n = max(min(self.report_every, self.run_config.steps - self.run.steps), 1)
        if isinstance(self.run, BatchedRun):
            reports = self.run.advance(n)
            metrics = {"env/steps": self.run.steps,
                       LANES: {str(seed): report for seed, report in zip(self.run.seeds, reports,
                                                                         strict=True)}}
        else:
            metrics = self.run.advance(n)
        metrics["done"] = self.run.steps >= self.run_config.steps
        metrics[COMMIT_KEY] = source_commit()
        return metrics

    def save_checkpoint(self, checkpoint_dir: str) -> None:
        """Write the whole run state into ``checkpoint_dir``."""
        self.run.save(Path(checkpoint_dir) / CHECKPOINT_FILE)

    def load_checkpoint(self, checkpoint: str | dict) -> None:
        """Restore the run state written by :meth:`save_checkpoint`."""
        self.run.restore(Path(os.fspath(checkpoint)) / CHECKPOINT_FILE)

    def reset_config(self, new_config: dict) -> bool:
        """Rebuild the run from a new trial's config (actor reuse); always succeeds."""
        torch.set_num_threads(trial_threads(self))
        self.cleanup()
        self._build(new_config)
        return True

    def cleanup(self) -> None:
        """Close the run's environment."""
        run = getattr(self, "run", None)
        if run is not None:
            if hasattr(run, "close"):
                run.close()
            else:
                run.env.close()
