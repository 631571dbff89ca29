"""Evaluation episodes of one domain advanced together: what they offer (:class:`Episodes`) and
the plain case, Gymnasium environments stepped one by one (:class:`GymEpisodes`). The NumPy
episodes of CartPole (:class:`candere.environments.cartpole_vector.CartPoleEpisodes`) and
DoorKey (:class:`candere.environments.doorkey_vector.DoorKeyEpisodes`) are the other kind; the
evaluator that plays policies in them is :mod:`candere.runs.evaluation`."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np


class Episodes(Protocol):
    """``n`` evaluation episodes of one domain, advanced together."""

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Start episode ``i`` from ``seeds[i]``; first observations ``(n, obs_dim)``."""
        ...

    def step(self, index: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance the live episodes ``index`` ``(k,)`` by ``actions`` ``(k,)``; their
        observations ``(k, obs_dim)``, rewards ``(k,)`` float64 and ends ``(k,)`` bool
        (terminated or truncated)."""
        ...

    def close(self) -> None:
        """Release the environments."""
        ...


class GymEpisodes:
    """``n`` environments of ``make_env`` (any domain), stepped one by one."""

    def __init__(self, make_env: Callable[[], object], n: int):
        self.envs = [make_env() for _ in range(n)]

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """:meth:`Episodes.reset`: ``env.reset(seed=...)`` of each environment."""
        return np.stack([env.reset(seed=int(seed))[0] for env, seed in zip(self.envs, seeds, strict=True)])

    def step(self, index: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`Episodes.step`: ``env.step(int(action))`` of each listed environment."""
        observations, rewards, ends = [], np.zeros(len(index)), np.zeros(len(index), dtype=bool)
        for j, (i, action) in enumerate(zip(index, actions, strict=True)):
            obs, reward, terminated, truncated, _ = self.envs[i].step(int(action))
            observations.append(obs)
            rewards[j] = float(reward)
            ends[j] = terminated or truncated
        return np.stack(observations), rewards, ends

    def close(self) -> None:
        """Close every environment."""
        for env in self.envs:
            env.close()


class ReusedEpisodes:
    """An :class:`Episodes` set kept open across evaluations: :meth:`close` leaves it open and
    :meth:`release` closes it. Every evaluation starts each episode with ``reset(seed=...)``,
    which rebuilds a Gymnasium environment's whole state from the seed (its generator, its
    world, its time limit's count), so an evaluation in reused environments is the one in new
    ones (tests/test_evaluation.py) without building ``n`` environments each time."""

    def __init__(self, episodes: Episodes):
        self.episodes = episodes

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """:meth:`Episodes.reset`."""
        return self.episodes.reset(seeds)

    def step(self, index: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`Episodes.step`."""
        return self.episodes.step(index, actions)

    def close(self) -> None:
        """Nothing: the environments stay open for the next evaluation."""

    def release(self) -> None:
        """Close the environments."""
        self.episodes.close()
