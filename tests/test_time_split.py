"""The ``time/*`` split of a report window (candere.metrics), checked against clocks read
outside the run."""

from __future__ import annotations

import time

import pytest

from candere.config import RunConfig
from candere.metrics import METRICS, TIME_METRICS, TIME_PARTS
from candere.runs.batched import BatchedRun
from candere.runs.run import Run

SMALL = {"actor_hidden": (16, 16), "classifier_hidden": (16, 16), "batch_size": 8,
         "classifier_pretrain_epochs": 3, "buffer_capacity": 500, "eval_every": 100,
         "eval_episodes": 2, "steps": 10**6, "noise": 0.3, "algorithm": "candere_coach"}


def timed(advance, n: int):
    start = time.perf_counter()
    reports = advance(n)
    return reports, time.perf_counter() - start


def test_a_run_splits_its_window_and_reports_its_setup_once():
    config = RunConfig.from_dict(SMALL)
    start = time.perf_counter()
    run = Run(config)
    built = time.perf_counter() - start
    first = run.advance(150)
    second, outside = timed(run.advance, 150)
    assert set(TIME_METRICS) <= set(second) <= set(METRICS)
    assert 0 < first["time/setup_seconds"] <= built and second["time/setup_seconds"] == 0.0
    parts = sum(second[key] for key in TIME_PARTS)
    # the window opens when the previous report is started, a few microseconds before that
    # advance returns and the outside clock starts
    assert 0.5 * outside < parts <= second["time/window_seconds"] <= outside + 0.01
    assert second["time/eval_seconds"] > 0  # step 200 evaluates
    assert second["time/update_seconds"] > 0 and second["time/filter_seconds"] > 0
    assert second["time/window_seconds"] == pytest.approx(150 / second["time/steps_per_second"])
    no_eval = run.advance(50)  # steps 301-350: no evaluation
    assert no_eval["time/eval_seconds"] == 0.0


def test_a_batched_run_gives_each_seed_an_equal_share_of_the_batch():
    config = RunConfig.from_dict(SMALL)
    batched = BatchedRun(config, [0, 1, 2])
    batched.advance(150)
    reports, outside = timed(batched.advance, 150)
    for key in TIME_METRICS:
        assert len({report[key] for report in reports}) == 1, key
    report = reports[0]
    assert sum(report[key] for key in TIME_PARTS) <= report["time/window_seconds"]
    assert 0.5 * outside < 3 * report["time/window_seconds"] <= outside + 0.01
    assert report["time/eval_seconds"] > 0


def test_a_tune_trial_counts_its_time_outside_step_as_reporting():
    from candere.tune.trainable import CandereTrainable

    config = {**SMALL, "actor_hidden": [16, 16], "classifier_hidden": [16, 16], "seed": 0,
              "report_every": 50, "batch_seeds": [0, 1]}
    trainable = CandereTrainable(config=config)
    trainable.step()
    time.sleep(0.3)  # what Tune would spend on the result and a checkpoint
    seed_runs = trainable.step()["per_seed"]
    assert sum(seed_run["time/report_seconds"] for seed_run in seed_runs.values()) >= 0.3
    trainable.cleanup()


def test_a_profiled_trials_profile_appears_under_its_name_only_when_whole(monkeypatch, tmp_path):
    pytest.importorskip("pyinstrument", reason="the bench extra's profiler")
    from pyinstrument.session import Session

    from candere.tune.trainable import PROFILE_ENV, CandereTrainable

    monkeypatch.setenv(PROFILE_ENV, str(tmp_path))
    seen_while_saving = []
    save = Session.save

    def watched_save(session, filename):
        save(session, filename)  # written, not yet under the name a reader looks for
        seen_while_saving.append(sorted(p.name for p in tmp_path.glob("*.pyisession")))

    monkeypatch.setattr(Session, "save", watched_save)
    config = {**SMALL, "actor_hidden": [16, 16], "classifier_hidden": [16, 16], "seed": 0,
              "report_every": 50}
    trainable = CandereTrainable(config=config)
    trainable.step()
    trainable.cleanup()
    (profile,) = tmp_path.iterdir()
    assert seen_while_saving == [[]]  # no <trial>.pyisession until the whole file was written
    assert profile.suffix == ".pyisession" and Session.load(str(profile)).duration > 0
