"""Seed-batched trials: grouping, the trainable, per-seed results on disk and in analysis,
the cost model, and a batched grid killed and resumed by Tune."""

from __future__ import annotations

import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from analysis.load.results import load_results
from candere.metrics import without_time
from candere.trials.configs import split_config
from candere.trials.seed_batches import PER_SEED, condition_key, group_seeds, trial_seeds
from candere.tune import cli
from candere.tune.cost import batch_factor, trial_seconds
from candere.tune.storage import trial_folder_name
from candere.tune.trainable import CandereTrainable
from tune_configs.figures import CONDITION_KEYS
from tune_configs.grids import get_grid
from tune_configs.presets import get_preset


def test_group_seeds_chunks_each_condition_and_hands_them_out_in_seed_rounds():
    trials = [{"a": a, "seed": s} for a in (1, 2) for s in range(5)]
    grouped = group_seeds(trials, 2)
    assert grouped == [{"a": 1, "seed": 0, "batch_seeds": [0, 1]}, {"a": 2, "seed": 0, "batch_seeds": [0, 1]},
                       {"a": 1, "seed": 2, "batch_seeds": [2, 3]}, {"a": 2, "seed": 2, "batch_seeds": [2, 3]},
                       {"a": 1, "seed": 4}, {"a": 2, "seed": 4}]
    assert group_seeds(trials, 1) == [{"a": a, "seed": s} for s in range(5) for a in (1, 2)]
    assert [trial_seeds(t) for t in group_seeds(trials, 10)] == [list(range(5))] * 2
    with pytest.raises(ValueError, match=">= 1"):
        group_seeds(trials, 0)


def test_a_prefix_of_a_one_seed_grid_is_balanced_also_when_conditions_differ_in_seeds():
    """Three conditions, the third with fewer seeds: every prefix that ends a round holds
    each condition's same seeds; the short condition drops out of the later rounds."""
    trials = ([{"a": 1, "seed": s} for s in range(3)] + [{"a": 2, "seed": s} for s in range(3)]
              + [{"a": 3, "seed": 0}])
    order = [(t["a"], t["seed"]) for t in group_seeds(trials, 1)]
    assert order == [(1, 0), (2, 0), (3, 0), (1, 1), (2, 1), (1, 2), (2, 2)]
    assert group_seeds([], 1) == []


def test_dry_run_groups_seeds_by_the_presets_default_or_the_option(capsys):
    assert get_preset("local").seeds_per_trial == 10 and get_preset("smoke").seeds_per_trial == 1
    assert cli.main(["fig:exp1", "--preset", "local", "--dry-run"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert len(lines) == 10 and all(t["batch_seeds"] == [0, 1, 2] and t["seed"] == 0 for t in lines)
    assert cli.main(["fig:exp1", "--preset", "local", "--seeds", "0-9", "--seeds-per-trial", "4",
                     "--dry-run"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    first_condition = [trial_seeds(t) for t in lines if condition_key(t) == condition_key(lines[0])]
    assert first_condition == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert [trial_seeds(t) for t in lines] == [[0, 1, 2, 3]] * 10 + [[4, 5, 6, 7]] * 10 + [[8, 9]] * 10
    assert cli.main(["fig:exp1", "--preset", "smoke", "--gpus-per-trial", "0.25", "--dry-run"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert all(t["device"] == "cuda" for t in lines)
    assert cli.main(["fig:exp1", "--seeds-per-trial", "0", "--dry-run"]) == 2


def test_actors_256_wide_or_wider_run_one_seed_per_trial_unless_told(capsys):
    """Where seed batching stops paying (cli.UNBATCHED_WIDTH, docs/performance.md): the local
    preset batches its seeds 0-2 into one trial at 2x64 and 2x128, and runs one seed per
    trial at 2x256 and 1x1024; ``--seeds-per-trial`` still batches them."""
    def first_condition_seeds(*options: str) -> list[list[int]]:
        assert cli.main(["fig:exp1", "--preset", "local", *options, "--dry-run"]) == 0
        lines = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
        return [trial_seeds(t) for t in lines if condition_key(t) == condition_key(lines[0])]

    assert cli.UNBATCHED_WIDTH == 256
    assert first_condition_seeds() == [[0, 1, 2]]
    assert first_condition_seeds("--set", "actor_hidden=128,128") == [[0, 1, 2]]
    assert first_condition_seeds("--set", "actor_hidden=256,256") == [[0], [1], [2]]
    assert first_condition_seeds("--size", "linear2") == [[0], [1], [2]]
    assert first_condition_seeds("--set", "actor_hidden=256,256", "--seeds-per-trial", "3") == [[0, 1, 2]]


def test_an_estimated_noise_rate_runs_one_seed_per_trial_and_refuses_a_batch(capsys):
    """BatchedRun refuses assumed_noise=estimate inside the trial; the CLI runs such a grid
    one seed per trial (fig:CANDERE_noisy_dataset's 3 CANDERE-COACH conditions x seeds 0-2 =
    9 trials), and an explicit batch is bad input before any trial starts."""
    grid = ["fig:CANDERE_noisy_dataset", "--preset", "local", "--only", "algorithm=candere_coach",
            "--set", "assumed_noise=estimate", "--dry-run"]
    assert cli.main(grid) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert len(lines) == 9 and all(len(trial_seeds(t)) == 1 for t in lines)
    assert cli.main([*grid, "--seeds-per-trial", "3"]) == 2
    assert ("--seeds-per-trial 3: seed-batched runs do not support assumed_noise=estimate"
            in capsys.readouterr().err)


def test_split_config_checks_batch_seeds_and_device():
    trial = get_grid("fig:exp1").trials(get_preset("smoke"))[0]
    _, orchestration = split_config({**trial, "batch_seeds": [0, 3]})
    assert orchestration["batch_seeds"] == [0, 3] and orchestration["device"] == "cpu"
    for bad in ([3, 0], [0, 0], []):
        with pytest.raises(ValueError, match="batch_seeds"):
            split_config({**trial, "batch_seeds": bad})
    with pytest.raises(ValueError, match="device"):
        split_config({**trial, "device": "tpu"})


def test_batched_trainable_reports_every_seed_and_restores_exactly(tmp_path):
    config = {**get_grid("fig:ablation_ot_n30").trials(get_preset("smoke"))[1], "batch_seeds": [0, 1, 2]}
    trainable = CandereTrainable(config=config)
    results = [trainable.step() for _ in range(3)]
    assert [r["env/steps"] for r in results] == [100, 200, 300]
    assert [r["done"] for r in results] == [False, False, True]
    assert set(results[0][PER_SEED]) == {"0", "1", "2"}
    assert results[-1][PER_SEED]["1"]["env/steps"] == 300

    straight = CandereTrainable(config=config)
    straight.step()
    straight.save_checkpoint(str(tmp_path))
    expected = straight.step()
    resumed = CandereTrainable(config=config)
    resumed.load_checkpoint(str(tmp_path))
    again = resumed.step()
    for seed in ("0", "1", "2"):
        expected[PER_SEED][seed] = without_time(expected[PER_SEED][seed])
        again[PER_SEED][seed] = without_time(again[PER_SEED][seed])
    expected, again = without_time(expected), without_time(again)  # the trial's own CPU seconds
    assert json.dumps(expected, sort_keys=True) == json.dumps(again, sort_keys=True)
    assert trainable.reset_config(get_grid("fig:ablation_ot_n30").trials(get_preset("smoke"))[1])
    assert "learner/loss" in trainable.step()  # back to a single-seed trial


def _write_trial(folder: Path, trial_id: str, config: dict, rows: list[dict]) -> None:
    trial = folder / trial_folder_name(trial_id, config)
    trial.mkdir(parents=True)
    (trial / "params.json").write_text(json.dumps(config))
    (trial / "result.json").write_text("".join(
        json.dumps({**row, "training_iteration": i + 1, "trial_id": trial_id}) + "\n"
        for i, row in enumerate(rows)))


def test_analysis_splits_a_batched_trial_into_per_seed_trials(tmp_path):
    config = {**get_grid("fig:ablation_ot_n30").trials(get_preset("smoke"))[1], "batch_seeds": [0, 1]}
    trainable = CandereTrainable(config=config)
    rows = [trainable.step() for _ in range(3)]
    _write_trial(tmp_path / "exp-batched", "aaaaa_00000", config, rows)
    # the same condition's seed 1 run alone in another experiment, to fewer steps: counted once
    single = {k: v for k, v in config.items() if k != "batch_seeds"} | {"seed": 1}
    alone = CandereTrainable(config=single)
    _write_trial(tmp_path / "exp-single", "bbbbb_00000", single, [alone.step()])
    results = load_results(str(tmp_path))
    used = results.trials[results.trials["status"] == "used"]
    assert sorted(used["seed"]) == [0, 1]
    assert set(used["trial_id"]) == {"aaaaa_00000-seed0", "aaaaa_00000-seed1"}
    assert (results.trials["status"] == "duplicate seed").sum() == 1
    wide = results.wide
    for seed in (0, 1):
        seed_run = wide[wide["seed"] == seed]
        assert list(seed_run["step"]) == [100, 200, 300]
        assert list(seed_run["learner/loss"]) == [r[PER_SEED][str(seed)]["learner/loss"] for r in rows]
    assert set(results.long["metric"]) >= {"eval/return_mean", "learner/loss"}


def test_cost_model_knows_batched_trials():
    trial = get_grid("fig:exp1").trials(get_preset("local"))[0]
    batched = {**trial, "batch_seeds": list(range(10))}
    assert trial_seconds(trial) < trial_seconds(batched) < 10 * trial_seconds(trial)
    assert batch_factor(64, 1) == 1.0 and batch_factor(64, 10) < batch_factor(1024, 10) < 10



def test_cost_model_prices_the_measured_whole_doorkey_trials():
    """cost.BATCHED_MS_PER_STEP's DoorKey entry against the 10-seed local DoorKey trials it was
    fitted to (their trial/cpu_seconds at 7bd2cf9, docs/performance.md): CANDERE-COACH 161.3 and
    300.3 s, Deep COACH 241.8, 288.7 and 295.5 s. Each algorithm's mean within 15 %, and the
    price is the mean of the two means (253.1 s) to the rounding of the fitted term."""
    from candere.tune.cost import ITERATION_OVERHEAD_SECONDS
    from tune_configs.figures import domain_defaults

    measured = {"candere_coach": [161.3, 300.3], "deep_coach": [241.8, 288.7, 295.5]}
    prices = {}
    for algorithm, cpus in measured.items():
        condition = {"domain": "doorkey", "algorithm": algorithm, "noise": 0.3,
                     **domain_defaults("doorkey"), "pretrain_noise": 0.0, "variant": "default"}
        trial = {**get_preset("local").trial_config(condition, 0), "batch_seeds": list(range(10))}
        prices[algorithm] = trial_seconds(trial)
        assert prices[algorithm] == pytest.approx(np.mean(cpus), rel=0.15), algorithm
    by_hand = (np.mean(measured["candere_coach"]) + np.mean(measured["deep_coach"])) / 2
    reports = 20  # 20,000 steps, a report every 1,000
    assert prices["deep_coach"] - reports * ITERATION_OVERHEAD_SECONDS == pytest.approx(by_hand, rel=0.002)

def test_cost_model_prices_the_measured_whole_cartpole_trials():
    """The calibration points of cost.BATCHED_MS_PER_STEP and MS_PER_STEP at CartPole's local
    width: whole trials timed by bench/bench_whole_trial.py (docs/performance.md, "Whole
    trials"), their trial/cpu_seconds: CANDERE-COACH at 40 % 71.1 s (1 seed), 188.8 s (10),
    519.9 s (30); at 30 % 72.4 s (1) and 176.6 s (10); Deep COACH at 30 % 64.0 s (1) and
    157.7 s (10). Each within 25 %."""
    from tune_configs.figures import domain_defaults

    measured = {("candere_coach", 0.4, 1): 71.1, ("candere_coach", 0.4, 10): 188.8,
                ("candere_coach", 0.4, 30): 519.9, ("candere_coach", 0.3, 1): 72.4,
                ("candere_coach", 0.3, 10): 176.6, ("deep_coach", 0.3, 1): 64.0,
                ("deep_coach", 0.3, 10): 157.7}
    for (algorithm, noise, seeds), cpu in measured.items():
        condition = {"domain": "cartpole", "algorithm": algorithm, "noise": noise,
                     **domain_defaults("cartpole"), "pretrain_noise": 0.0, "variant": "default"}
        trial = get_preset("local").trial_config(condition, 0)
        if seeds > 1:
            trial["batch_seeds"] = list(range(seeds))
        assert trial_seconds(trial) == pytest.approx(cpu, rel=0.25), (algorithm, noise, seeds)


@pytest.mark.slow  # the default suite's sibling: test_tune_loggers' SIGKILL-and-resume of a batched grid
@pytest.mark.integration
def test_sigkill_of_a_batched_grid_then_resume_reports_every_seeds_iterations_once():
    from tests.test_tune_ray import _start_and_await_results, kill_sessions

    base = tempfile.mkdtemp(prefix="rb", dir="/tmp")
    storage = f"{base}/results"
    command = [sys.executable, "-m", "candere.tune", "fig:exp1", "--preset", "smoke",
               "--seeds", "0-1", "--seeds-per-trial", "2", "--storage", storage,
               "--ray-temp-dir", f"{base}/ray"]
    experiment = Path(storage, "fig_exp1-smoke-seeds0-1")
    sids: list[int] = []
    try:
        first = _start_and_await_results(command, experiment, 3, sids, quiet=True)
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        kill_sessions([first.pid])
        assert glob.glob(f"{experiment}/experiment_state-*.json"), "killed before a snapshot"
        second = subprocess.Popen(command, start_new_session=True, cwd=Path(__file__).parents[1],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        sids.append(second.pid)
        output, _ = second.communicate(timeout=400)
        assert second.returncode == 0, output
        # resumed; or, if the kill cut Tune's only experiment-state file short, started afresh
        # with the killed run's trial folders moved to .orphans/
        assert ("resumed" in output or "into .orphans/" in output), output
        assert "10 trials finished, 0 errored" in output
        found = []
        for trial in experiment.iterdir():
            if not (trial / "params.json").exists() or trial.name.startswith("."):
                continue
            params = json.loads((trial / "params.json").read_text())
            assert params["batch_seeds"] == [0, 1]
            rows = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
            assert [r["training_iteration"] for r in rows] == [1, 2, 3], trial.name
            for row in rows:
                assert sorted(row[PER_SEED]) == ["0", "1"]
            found.append(json.dumps({k: params[k] for k in CONDITION_KEYS}, sort_keys=True))
        assert len(found) == len(set(found)) == 10
        results = load_results(str(experiment))
        used = results.trials[results.trials["status"] == "used"]
        assert len(used) == 20 and sorted(set(used["seed"])) == [0, 1]
        steps = results.wide.groupby(["trial_id"])["step"].apply(list)
        assert all(value == [100, 200, 300] for value in steps)
    finally:
        kill_sessions(sids)
        shutil.rmtree(base, ignore_errors=True)


def test_gpus_per_trial_reaches_the_experiment_and_its_resources(monkeypatch, tmp_path):
    import candere.tune.experiment as experiment

    monkeypatch.setattr(cli, "connect", lambda *args, **kwargs: "a stand-in cluster")
    seen = {}

    def fake_run(spec):
        seen["spec"] = spec
        return experiment.Outcome(path=spec.path, resumed=False, finished=10, total=10)

    monkeypatch.setattr(experiment, "run_experiment", fake_run)
    assert cli.main(["fig:exp1", "--preset", "smoke", "--storage", str(tmp_path),
                     "--gpus-per-trial", "0.25"]) == 0
    spec = seen["spec"]
    assert spec.gpus_per_trial == 0.25 and all(t["device"] == "cuda" for t in spec.trials)
    captured = {}
    monkeypatch.setattr(experiment.tune, "with_resources",
                        lambda trainable, resources: captured.setdefault("resources", resources))
    monkeypatch.setattr(experiment.tune.Tuner, "can_restore", lambda path: True)
    monkeypatch.setattr(experiment, "known_trial_ids", lambda *args: set())
    monkeypatch.setattr(experiment, "move_orphans", lambda *args: [])
    monkeypatch.setattr(experiment.tune.Tuner, "restore", lambda *args, **kwargs: None)
    experiment._tuner(spec)
    assert captured["resources"] == {"cpu": 1, "gpu": 0.25}


def test_a_state_file_cut_short_by_a_kill_is_set_aside(tmp_path):
    from candere.tune.storage import known_trial_ids

    folder = tmp_path / "exp"
    folder.mkdir()
    assert known_trial_ids(str(tmp_path), "exp") is None
    older = {"trial_data": [[json.dumps({"trial_id": "aaaa"}), "{}"]]}
    (folder / "experiment_state-2026-01-01_00-00-00.json").write_text(json.dumps(older))
    (folder / "experiment_state-2026-01-02_00-00-00.json").write_text("")  # killed mid-write
    assert known_trial_ids(str(tmp_path), "exp") == {"aaaa"}
    assert (folder / "experiment_state-2026-01-02_00-00-00.json.corrupt").exists()
    assert not (folder / "experiment_state-2026-01-02_00-00-00.json").exists()


def test_an_unreadable_experiment_state_starts_the_experiment_afresh(monkeypatch, tmp_path):
    import candere.tune.experiment as experiment

    folder = tmp_path / "exp"
    (folder / "aaaa_cartpole_seed0").mkdir(parents=True)
    (folder / "tuner.pkl").write_bytes(b"")
    (folder / "experiment_state-2026-01-02_00-00-00.json").write_text('{"trial_da')
    restored = []
    monkeypatch.setattr(experiment.tune.Tuner, "restore", lambda *a, **k: restored.append(1))
    spec = experiment.ExperimentSpec(name="exp", trials=[{"steps": 10}], storage=str(tmp_path))
    tuner, resumed, orphans = experiment._tuner(spec)
    assert not resumed and not restored and orphans == ["aaaa_cartpole_seed0"]
    assert (folder / ".orphans" / "aaaa_cartpole_seed0").is_dir()


def test_cost_model_scales_the_step_with_the_minibatch():
    """By hand: the 2x64 step was measured at batch 64, so batch 256 costs 4x it; the widths
    measured at their presets' batch are unchanged. A seed-batched local trial's seeds' part
    (cost.BATCHED_MS_PER_STEP) scales the same way, its batch's own part does not."""
    from candere.tune.cost import BATCHED_MS_PER_STEP, ms_per_step

    assert ms_per_step("cartpole", 64, batch=256) == pytest.approx(4 * ms_per_step("cartpole", 64))
    assert ms_per_step("cartpole", 64, batch=64) == ms_per_step("cartpole", 64)
    assert ms_per_step("cartpole", 1024, batch=256) == ms_per_step("cartpole", 1024)
    trial = {"domain": "cartpole", "steps": 1000, "report_every": 1000, "batch_seeds": list(range(10))}
    own, per_seed = BATCHED_MS_PER_STEP["cartpole"]
    iteration = 0.03
    assert trial_seconds({**trial, "batch_size": 64, "actor_hidden": [64, 64]}) == pytest.approx(
        own + 10 * per_seed + iteration)
    assert trial_seconds({**trial, "batch_size": 256, "actor_hidden": [64, 64]}) == pytest.approx(
        own + 40 * per_seed + iteration)


def test_cost_model_prices_the_paper_sizes_from_their_whole_trials():
    """The calibration points of cost.WHOLE_TRIAL_MS_PER_STEP, grids timed whole at 98616fb
    (docs/performance.md, "Grids"): fig:all_plot CartPole 40 % at 2x1024 (``--size hidden2``),
    CANDERE-COACH and Deep COACH seeds 0-2, the two cheapest trials 53.5 and 52.6 min (6
    trials at their mean: 5.3 CPU-hours); fig:all_plot CartPole 30 % at 1x1024
    (``--size linear2``), seeds 0-2, 12 trials side by side, 95.5 min in all. DoorKey keeps the
    bench's price."""
    from candere.tune.cli import resolve_trials
    from candere.tune.cost import MS_PER_STEP, ONE_HIDDEN_LAYER_SHARE, grid_cpu_hours, ms_per_step
    from tune_configs.overrides import parse_overrides

    def cartpole_panel(size: str, noise: float, algorithms: set[str]) -> list[dict]:
        _, _, trials = resolve_trials("fig:all_plot", "local", (0, 1, 2), parse_overrides([], size))
        chosen = [t for t in trials if t["domain"] == "cartpole" and t["noise"] == noise
                  and t["algorithm"] in algorithms]
        return group_seeds(chosen, 1)

    hidden2 = cartpole_panel("hidden2", 0.4, {"candere_coach", "deep_coach"})
    assert len(hidden2) == 6
    assert grid_cpu_hours(hidden2) == pytest.approx(6 * (53.5 + 52.6) / 2 / 60, rel=0.02)
    linear2 = cartpole_panel("linear2", 0.3, {"candere_coach", "candere_coach_no_ar", "deep_coach",
                                              "deep_coach_preload"})
    assert len(linear2) == 12
    assert grid_cpu_hours(linear2) == pytest.approx(95.5 / 60, rel=0.05)
    assert ms_per_step("cartpole", 1024, layers=1) < ms_per_step("cartpole", 1024, layers=2)
    assert ms_per_step("doorkey", 1024, layers=1) == pytest.approx(
        MS_PER_STEP["doorkey"][1024] * ONE_HIDDEN_LAYER_SHARE[1024])


def test_cost_model_prices_the_2x256_rung_from_its_whole_trials():
    """The calibration points at 2x256 / batch 256 (cost.WHOLE_TRIAL_MS_PER_STEP and
    WHOLE_TRIAL_MARGINAL, docs/performance.md): fig:all_plot's CartPole 40 % panel, its ten
    single-seed CANDERE-COACH trials 253.5 s on average at 98616fb; a 10-seed trial of them
    16.2x a single seed's step once updates run, so batching them costs more than running
    the ten apart."""
    from candere.tune.cli import resolve_trials
    from candere.tune.cost import grid_cpu_hours
    from tune_configs.overrides import parse_overrides

    _, _, trials = resolve_trials("fig:all_plot", "local", tuple(range(10)),
                                  parse_overrides(["actor_hidden=256,256", "batch_size=256"], None))
    chosen = [t for t in trials if t["domain"] == "cartpole" and t["noise"] == 0.4
              and t["algorithm"] == "candere_coach"]
    single, batched = group_seeds(chosen, 1), group_seeds(chosen, 10)
    assert len(single) == 10 and len(batched) == 1
    assert grid_cpu_hours(single) == pytest.approx(10 * 253.5 / 3600, rel=0.03)
    assert batch_factor(256, 10, "cartpole") == pytest.approx(16.2, rel=0.01)
    assert trial_seconds(batched[0]) > 10 * trial_seconds(single[0])
