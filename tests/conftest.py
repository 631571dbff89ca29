"""Shared fixtures: explicit generators (never global seeding) and a tiny scripted teacher."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with a fixed seed for each test."""
    return np.random.default_rng(12345)


class ThresholdTeacher:
    """A stand-in expert: action 1 where obs[0] > 0, else 0; confident far from the threshold."""

    domain = "cartpole"

    def act(self, obs):
        obs = np.asarray(obs)
        actions = (obs[..., 0] > 0).astype(np.int64)
        return int(actions) if obs.ndim == 1 else actions

    def action_probabilities(self, obs):
        obs = np.atleast_2d(obs)
        p1 = 1.0 / (1.0 + np.exp(-4.0 * obs[:, 0]))
        probs = np.stack([1 - p1, p1], axis=1)
        return probs[0] if np.ndim(obs) == 1 else probs


@pytest.fixture
def threshold_teacher() -> ThresholdTeacher:
    """A deterministic teacher that needs no trained model."""
    return ThresholdTeacher()


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    """One torch thread, as every run of the package uses (trials set theirs to their CPU
    share): on a shared 2-core machine two intra-op threads made small updates ~15x slower."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def cartpole_teacher():
    """The committed CartPole expert, loaded once per session (runs built with it skip the load)."""
    from candere.teachers import Teacher

    return Teacher.load("cartpole")



def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Run the integration tests first, in file order, and the unit tests after them: the long
    kill-and-resume Ray tests then start while the short tests are still queued, so two
    pytest-xdist workers end together instead of one waiting on the last long test
    (scripts/test.sh; docs/performance.md has the timings)."""
    items.sort(key=lambda item: item.get_closest_marker("integration") is None)
