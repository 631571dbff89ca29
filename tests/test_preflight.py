"""The driver-side check of state-dependent noise: it refuses exactly what a run would refuse."""

from __future__ import annotations

import pytest

from candere.runs.run import Run
from candere.trials.configs import split_config
from candere.tune import cli
from candere.tune.preflight import PreflightError, check_noise_models


def cartpole_trial(noise: float, noise_model: str, seed: int = 0) -> dict:
    """One per-seed fig:all_plot CartPole trial of the smoke preset, noise settings replaced."""
    _, _, trials = cli.resolve_trials("fig:all_plot", "smoke", seeds=(seed,))
    trial = next(t for t in trials if t["domain"] == "cartpole" and t["algorithm"] == "deep_coach")
    return {**trial, "noise": noise, "noise_model": noise_model}


def run_error(trial: dict) -> str | None:
    """The message a run of ``trial`` raises while it builds, or None if it builds."""
    try:
        Run(split_config(trial)[0])
    except ValueError as error:
        return str(error)
    return None


def test_unattainable_rate_is_refused_with_the_runs_own_reason():
    trial = cartpole_trial(0.4, "state_dependent")
    reason = run_error(trial)  # the independent route: what the trial itself would raise in Ray
    assert reason is not None and "mean_rate 0.4 is not attainable" in reason
    with pytest.raises(PreflightError, match="state-dependent noise in trial .*'seed': 0") as info:
        check_noise_models([trial])
    assert reason in str(info.value) and "choose a lower noise" in str(info.value)


def test_attainable_rate_passes_and_the_run_builds():
    trials = [cartpole_trial(0.1, "state_dependent", seed) for seed in (0, 1)]
    assert check_noise_models(trials) == 2
    assert run_error(trials[0]) is None


def test_other_noise_models_load_no_teacher():
    def no_teacher(domain):
        raise AssertionError(f"teacher of {domain} loaded")

    trials = [cartpole_trial(0.4, "symmetric"), cartpole_trial(0.4, "asymmetric"),
              cartpole_trial(0.0, "state_dependent")]
    assert check_noise_models(trials, load_teacher=no_teacher) == 0


def test_the_cli_refuses_the_grid_before_ray(capsys, tmp_path):
    code = cli.main(["fig:all_plot", "--preset", "smoke", "--only", "domain=cartpole",
                     "--only", "noise=0.4", "--set", "noise_model=state_dependent",
                     "--storage", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "mean_rate 0.4 is not attainable: at most" in err and "'domain': 'cartpole'" in err
    assert not any(tmp_path.iterdir())
