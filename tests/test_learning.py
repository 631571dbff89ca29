"""Learning tests: Deep COACH learns CartPole from clean feedback.

The paper-width test is marked slow (run with ``-m slow``); its fast sibling uses a narrow
actor and a small minibatch and stays in the default suite.
"""

from __future__ import annotations

import pytest

from candere.config import RunConfig
from candere.runs.run import Run

pytestmark = pytest.mark.integration


def steps_to_reach(config: RunConfig, target: float, max_steps: int, every: int = 500) -> int | None:
    run = Run(config)
    while run.steps < max_steps:
        if run.advance(every)["eval/return_mean"] >= target:
            return run.steps
    return None


def test_deep_coach_clean_feedback_learns_cartpole_narrow_actor():
    config = RunConfig.from_dict({
        "algorithm": "deep_coach", "noise": 0.0, "budget": None, "pretrain_size": 0,
        "actor_hidden": (64, 64), "batch_size": 64, "eval_every": 500, "eval_episodes": 5,
        "seed": 0,
    })
    assert steps_to_reach(config, 900, max_steps=8000) is not None


@pytest.mark.slow
def test_deep_coach_clean_feedback_learns_cartpole_paper_width():
    config = RunConfig.from_dict({
        "algorithm": "deep_coach", "noise": 0.0, "budget": None, "pretrain_size": 0,
        "eval_every": 500, "eval_episodes": 5, "seed": 0,
    })
    assert steps_to_reach(config, 900, max_steps=10_000) is not None
