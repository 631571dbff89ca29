"""A teaching session: one :class:`candere.runs.run.Run` with a person as its teacher, in a thread.

The run is the same as a scripted one (same channel, eligibility window, buffer, budget,
filter and learner); only its :class:`candere.feedback.channel.FeedbackSource` is the
:class:`HumanTeacher`. The thread advances the run one report window (``eval_every``
steps) at a time and appends each report to ``DIR/reports.jsonl``, the JSON lines that
``python -m candere.runs --out`` writes, so a replay of the record can be compared with it
report for report. After :meth:`TeachingSession.stop` the person's labels end and the run
finishes its current report window without them (quickly: no waiting), so the reports and
the record describe the same run.
"""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

from candere.config import RunConfig
from candere.metrics import without_time
from candere.teach.human import HumanTeacher
from candere.teachers.record import RecordWriter

REPORTS_FILE = "reports.jsonl"


def clean_report(metrics: dict) -> dict:
    """A report with NaN as ``None`` (JSON), as ``python -m candere.runs`` writes it."""
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in metrics.items()}


class TeachingSession:
    """A run taught by a person, recorded in ``out``.

    Args:
        config: the run's config (its ``steps`` ends the session).
        out: the record directory (must not hold a record yet).
        speed: environment steps per second shown to the person.
        heartbeat_timeout: seconds without a page request after which the page counts as closed.
    """

    def __init__(self, config: RunConfig, out: str | Path, speed: float = 4.0,
                 heartbeat_timeout: float = 3.0):
        from candere.environments.domains import get_domain
        from candere.runs.run import Run
        from candere.teachers import Teacher

        config = config.resolved()
        domain = get_domain(config.domain)
        self.out = Path(out)
        self.record = RecordWriter(self.out, {"domain": domain.name, "obs_dim": domain.obs_dim,
                                              "n_actions": domain.n_actions, "config": config.to_dict()})
        expert = Teacher.load(config.domain)
        self.human = HumanTeacher(expert, self.record, speed=speed, heartbeat_timeout=heartbeat_timeout)
        self.run = Run(config, teacher=expert, source=self.human)
        self.human.window = lambda: list(self.run.window)
        self.config = self.run.config
        self.reports: list[dict] = []
        self.error: BaseException | None = None
        self.finished = False
        self._thread = threading.Thread(target=self._loop, name="candere-teach-run", daemon=True)

    def start(self) -> None:
        """Start the run's thread (the run waits, paused, until the person resumes it)."""
        self._thread.start()

    def _loop(self) -> None:
        import torch

        torch.set_num_threads(1)
        run = self.run
        try:
            with open(self.out / REPORTS_FILE, "a", encoding="utf-8") as reports:
                while not run.done and not self.human.stopped:
                    chunk = self.config.eval_every - run.steps % self.config.eval_every
                    # wall clock (time/*): a person's pace, not the run's
                    metrics = without_time(clean_report(run.advance(run.next_report(chunk))))
                    self.reports.append(metrics)
                    reports.write(json.dumps(metrics) + "\n")
                    reports.flush()
        except BaseException as error:  # shown on the page and re-raised by stop()
            self.error = error
        finally:
            self.finished = True

    def stop(self, timeout: float | None = None) -> None:
        """End the person's labels, let the run finish its report window, close the record."""
        self.human.stop()
        self._thread.join(timeout)
        self.record.close()
        if self.error is not None:
            raise RuntimeError(f"the teaching run failed: {self.error!r}") from self.error

    def status(self) -> dict:
        """Everything the page shows: the teacher's status plus the run's counters."""
        run = self.run
        last_eval = run.last_eval.get("eval/return_mean", math.nan)
        remaining = run.channel.remaining
        return {
            **self.human.status(),
            "domain": self.config.domain, "algorithm": self.config.algorithm,
            "n_actions": run.domain.n_actions, "grid_shape": run.domain.extra.get("grid_shape"),
            "run_steps": run.steps, "episodes": run.episodes,
            "episode_return": run.episode_return,
            "eval_return": None if math.isnan(last_eval) else last_eval,
            "budget": self.config.budget, "used": run.channel.used,
            "remaining": None if remaining is None else remaining,
            "buffer": len(run.buffer), "updates": run.updates,
            "estimated_noise": run.noise_filter.noise_rate
            if run.noise_filter is not None and run.noise_filter.estimator is not None
            and run.noise_filter.estimator.seen else None,
            "finished": self.finished, "error": None if self.error is None else repr(self.error),
            "record": str(self.out), "steps_planned": self.config.steps,
        }
