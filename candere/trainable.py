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

ORCHESTRATION_KEYS = ("report_every", "variant")
"""Tune config keys that are not run settings: ``report_every`` = environment steps per
Tune iteration (default: the run's ``eval_every``); ``variant`` = the name of the reading
whose settings the config already holds (``tune_configs.variants``), a label for analysis."""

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
        from candere.run import Run

        self.run_config, orchestration = split_config(config)
        self.report_every = int(orchestration["report_every"])
        self.run = Run(self.run_config, teacher=cached_teacher(self.run_config.domain))

    def step(self) -> dict:
        """Advance by ``report_every`` steps (less at the end); metrics plus ``done``."""
        n = min(self.report_every, self.run_config.steps - self.run.steps)
        metrics = self.run.advance(max(n, 1))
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
            run.env.close()
