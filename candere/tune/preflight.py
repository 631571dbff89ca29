"""Checks a grid's trials must pass in the driver, before Ray starts a trial.

:func:`candere.trials.configs.split_config` validates each setting on its own. Some settings can
only be judged against the domain and its teacher: a state-dependent noise model solves its
exponent on the expert's uncertainty at states it draws, and a mean flip rate above what those
states allow is refused. A run would raise that in every trial, inside Ray; this module builds
the same noise model in the driver, from the same seeded generator the run uses, so the grid
is refused before it starts with the trial and the allowed maximum named.
"""

from __future__ import annotations

from collections.abc import Callable


class PreflightError(ValueError):
    """A trial config that is valid on its own but cannot run against its domain."""


def _state_dependent_trials(trials: list[dict]) -> list[dict]:
    return [config for config in trials
            if config.get("noise_model") == "state_dependent" and float(config.get("noise", 0)) > 0]


def check_noise_models(trials: list[dict], load_teacher: Callable | None = None) -> int:
    """Build each state-dependent trial's noise model as its run would; returns how many were
    checked. ``trials``: per-seed configs (before seed grouping), already validated by
    :func:`candere.trials.configs.split_config`. ``load_teacher(domain_name)`` defaults to
    :meth:`candere.teachers.Teacher.load` (called once per domain).

    Raises :class:`PreflightError` naming the first trial whose mean rate is not attainable.
    """
    checked = _state_dependent_trials(trials)
    if not checked:
        return 0
    from candere.environments.domains import get_domain
    from candere.feedback.noise_setup import build_noise_model
    from candere.seeding import run_generators
    from candere.trials.configs import condition_summary, split_config

    if load_teacher is None:
        from candere.teachers import Teacher

        load_teacher = Teacher.load
    teachers: dict[str, object] = {}
    for config in checked:
        run_config = split_config(config)[0].resolved()
        if run_config.domain not in teachers:
            teachers[run_config.domain] = load_teacher(run_config.domain)
        try:
            build_noise_model(run_config, get_domain(run_config.domain), teachers[run_config.domain],
                              run_generators(run_config.seed)["noise"])
        except ValueError as error:
            raise PreflightError(f"state-dependent noise in trial {condition_summary(config)}: {error}; "
                                 f"choose a lower noise or another noise_model") from None
    return len(checked)
