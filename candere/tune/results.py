"""Tune's ``result.json`` writer, made safe for resumes: no training iteration twice.

After a driver is killed and the experiment is restored, Tune restarts each unfinished
trial from the last checkpoint the experiment state knows about and re-reports the
iterations after it, some of which may already be in ``result.json``. The re-reported row
replaces the stored one: the trial's later rows continue from the re-run, not from the run
that was cut off, so the last copy is the one consistent with them (runs continue
bit-for-bit from a checkpoint, so the two copies differ only in wall-clock fields, unless
the code changed between the runs). ``analysis.load.results`` keeps the last copy by the same rule.
When a trial starts (or restarts), its file is also cleaned: lines that are not valid JSON
(a write cut short by a kill) are removed and a repeated iteration keeps its last line. A trial
retried inside the same driver keeps the rows its staging copy holds even when Tune restores an
older storage copy over it.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from ray.tune.experiment import Trial
from ray.tune.logger import JsonLoggerCallback
from ray.tune.result import EXPR_RESULT_FILE, TRAINING_ITERATION

logger = logging.getLogger(__name__)


def _iteration(line: str):
    """The training iteration of a ``result.json`` line; ``None`` if it has none or is not
    valid JSON."""
    try:
        row = json.loads(line)
    except json.JSONDecodeError:
        return None
    return row.get(TRAINING_ITERATION) if isinstance(row, dict) else None


def clean_result_lines(text: str) -> tuple[list[str], set[int]]:
    """Valid JSON lines of ``text``, the last one of each training iteration (in file order),
    and those iterations. Lines without an iteration are kept as they are."""
    lines = []
    for line in text.splitlines():
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        lines.append((line, row.get(TRAINING_ITERATION) if isinstance(row, dict) else None))
    last = {iteration: index for index, (_, iteration) in enumerate(lines) if iteration is not None}
    kept = [line for index, (line, iteration) in enumerate(lines)
            if iteration is None or last[iteration] == index]
    return kept, set(last)


class DedupJsonLoggerCallback(JsonLoggerCallback):
    """:class:`ray.tune.logger.JsonLoggerCallback` that writes each iteration of a trial once."""

    def __init__(self):
        super().__init__()
        self._written: dict = {}

    def log_trial_start(self, trial: Trial) -> None:
        """Open (and restore) the trial's file as Tune does, then clean it.

        A trial that restarts from a checkpoint has Tune copy the storage copy of
        ``result.json`` over the driver's staging copy. The storage copy is only as new as the
        last experiment sync, so on a retry inside the same driver it can lack rows the staging
        copy holds (a sync between the file's creation and its first row gives an empty one).
        Rows of the staging copy are therefore kept beside the restored ones; the staging copy
        wins for an iteration both hold. After a driver restart the staging copy is new and
        empty, and the storage copy is all there is.
        """
        path = Path(trial.local_path, EXPR_RESULT_FILE)
        staged = path.read_text() if path.exists() else ""
        super().log_trial_start(trial)
        self._trial_files[trial].close()
        restored = path.read_text() if path.exists() else ""
        if restored and not restored.endswith("\n"):
            restored += "\n"
        lines, iterations = clean_result_lines(staged if restored == staged else restored + staged)
        path.write_text("".join(line + "\n" for line in lines))
        self._written[trial] = iterations
        self._trial_files[trial] = path.open("at")

    def log_trial_result(self, iteration: int, trial: Trial, result: dict) -> None:
        """Append ``result``; a training iteration already in the file has its stored line
        removed first (the re-reported row replaces it)."""
        if trial not in self._trial_files:
            self.log_trial_start(trial)
        number = result.get(TRAINING_ITERATION)
        written = self._written.setdefault(trial, set())
        if number is not None and number in written:
            logger.debug("trial %s: iteration %s re-reported, replaces the stored row", trial,
                         number)
            self._trial_files[trial].close()
            path = Path(trial.local_path, EXPR_RESULT_FILE)
            lines = [line for line in path.read_text().splitlines() if _iteration(line) != number]
            path.write_text("".join(line + "\n" for line in lines))
            self._trial_files[trial] = path.open("at")
        if number is not None:
            written.add(number)
        super().log_trial_result(iteration, trial, result)

    def __getstate__(self) -> dict:
        """Open files and per-trial bookkeeping are not pickled (Tune pickles callbacks)."""
        state = self.__dict__.copy()
        state["_trial_files"] = {}
        state["_trial_configs"] = {}
        state["_written"] = {}
        return state
