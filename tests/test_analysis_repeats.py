"""A resumed trial re-reports iterations: the writer of ``result.json`` and the reader agree
that the last copy of a repeated iteration is the one kept (the rows after it continue from it).
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pyarrow.fs

from analysis.load.results import load_results
from analysis.synthetic import write_experiment_files, write_trial
from candere.tune.results import DedupJsonLoggerCallback, clean_result_lines
from tune_configs.figures import FIGURES

CONDITION = FIGURES["fig:exp1"].conditions()[0]


def _config() -> dict:
    return {**CONDITION, "seed": 0, "steps": 400}


def _row(iteration: int, value: float) -> dict:
    return {"training_iteration": iteration, "env/steps": 100 * iteration,
            "eval/return_mean": value}


# iterations 1-3 stored, the driver killed, the trial restored from iteration 1's checkpoint:
# 2 and 3 re-reported with other values (e.g. changed code), then 4.
FIRST_RUN = [_row(1, 10.0), _row(2, 20.0), _row(3, 30.0)]
RE_RUN = [_row(2, 21.0), _row(3, 31.0), _row(4, 41.0)]
KEPT = {100: 10.0, 200: 21.0, 300: 31.0, 400: 41.0}


def test_reader_keeps_the_last_copy_of_a_repeated_iteration(tmp_path):
    exp = tmp_path / "exp1-local"
    write_experiment_files(exp)
    folder = write_trial(exp, 0, _config(), FIRST_RUN + RE_RUN)
    wide = load_results(str(exp)).wide
    assert dict(zip(wide["step"], wide["eval/return_mean"], strict=True)) == KEPT
    assert list(wide["training_iteration"]) == [1, 2, 3, 4]
    # the writer's cleaning of the same file keeps the same lines
    lines, seen = clean_result_lines((folder / "result.json").read_text())
    kept = {json.loads(line)["env/steps"]: json.loads(line)["eval/return_mean"] for line in lines}
    assert kept == KEPT and seen == {1, 2, 3, 4}


class _Trial:
    """What JsonLoggerCallback reads of a Tune trial: a driver staging folder and, for a trial
    restored from a checkpoint, a storage folder its ``result.json`` is copied back from."""

    def __init__(self, path: Path, storage: Path | None = None):
        self.local_path, self.config, self.checkpoint = str(path), _config(), None
        if storage is not None:
            self.storage = SimpleNamespace(trial_fs_path=str(storage),
                                           storage_filesystem=pyarrow.fs.LocalFileSystem())
        self.init_local_path()

    def init_local_path(self) -> None:
        Path(self.local_path).mkdir(parents=True, exist_ok=True)


def test_writer_replaces_a_re_reported_iteration(tmp_path):
    trial = _Trial(tmp_path / "exp1-local" / "CandereTrainable_aaaaa_00000_0")
    writer = DedupJsonLoggerCallback()
    writer.log_trial_start(trial)
    for row in FIRST_RUN:
        writer.log_trial_result(row["training_iteration"], trial, row)
    writer.log_trial_start(trial)  # the restored trial starts again
    for row in RE_RUN:
        writer.log_trial_result(row["training_iteration"], trial, row)
    writer.log_trial_end(trial)
    rows = [json.loads(line) for line in
            Path(trial.local_path, "result.json").read_text().splitlines()]
    assert [r["training_iteration"] for r in rows] == [1, 2, 3, 4]
    assert {r["env/steps"]: r["eval/return_mean"] for r in rows} == KEPT
    wide = load_results(str(tmp_path / "exp1-local")).wide
    assert dict(zip(wide["step"], wide["eval/return_mean"], strict=True)) == KEPT


def _write_rows(path: Path, rows: list[dict]) -> None:
    path.mkdir(parents=True, exist_ok=True)
    (path / "result.json").write_text("".join(json.dumps(row) + "\n" for row in rows))


def _stored_iterations(trial: _Trial) -> list[int]:
    return [json.loads(line)["training_iteration"]
            for line in Path(trial.local_path, "result.json").read_text().splitlines()]


def test_a_retry_keeps_rows_the_storage_copy_has_not_synced_yet(tmp_path):
    # Same driver: iteration 1 is in the staging copy, the last experiment sync came before it
    # (an empty storage copy); the trial fails in iteration 2 and restarts from checkpoint 1.
    staging, storage = tmp_path / "staging" / "trial", tmp_path / "storage" / "trial"
    trial = _Trial(staging, storage)
    writer = DedupJsonLoggerCallback()
    writer.log_trial_start(trial)
    writer.log_trial_result(1, trial, FIRST_RUN[0])
    _write_rows(storage, [])
    trial.checkpoint = "checkpoint_000000"
    writer.log_trial_start(trial)
    for row in RE_RUN[:2]:
        writer.log_trial_result(row["training_iteration"], trial, row)
    writer.log_trial_end(trial)
    assert _stored_iterations(trial) == [1, 2, 3]


def test_a_restarted_driver_takes_the_rows_from_the_storage_copy(tmp_path):
    # New driver: a fresh staging folder, the storage copy holds iterations 1-3.
    staging, storage = tmp_path / "staging" / "trial", tmp_path / "storage" / "trial"
    _write_rows(storage, FIRST_RUN)
    trial = _Trial(staging, storage)
    trial.checkpoint = "checkpoint_000000"
    writer = DedupJsonLoggerCallback()
    writer.log_trial_start(trial)
    for row in RE_RUN:
        writer.log_trial_result(row["training_iteration"], trial, row)
    writer.log_trial_end(trial)
    rows = [json.loads(line) for line in
            Path(trial.local_path, "result.json").read_text().splitlines()]
    assert {r["env/steps"]: r["eval/return_mean"] for r in rows} == KEPT
