"""CartPole episodes advanced together in NumPy, bit for bit as Gymnasium's ``CartPoleEnv``.

:class:`CartPoleEpisodes` holds ``n`` episodes of ``gymnasium.make("CartPole-v1",
max_episode_steps=max_steps)`` as float64 state arrays and advances any subset of them by one
step with one NumPy expression per line of ``CartPoleEnv.step`` (Gymnasium 1.x), the same
float64 operations in the same order, so every observation, reward, termination and
truncation equals the per-environment ones exactly (``tests/test_evaluation.py`` compares
them). Gymnasium's own ``CartPoleVectorEnv`` is not used: it draws every episode's start from
one generator and resets episodes itself, while an evaluation starts episode ``i`` from
``reset(seed=seeds[i])`` as a single environment does.

Exactness rests on three facts, each checked: (1) the start state is the single
environment's draw (``gymnasium.utils.seeding.np_random(seed)`` then ``uniform(-0.05, 0.05,
4)``); (2) elementwise float64 ``+ - * /`` are IEEE-exact whatever the array length; (3)
``np.cos`` / ``np.sin`` of an array give, element by element, what they give for the one
float64 scalar ``CartPoleEnv`` passes them. (3) depends on NumPy's build and CPU (SIMD
kernels); :func:`trig_matches_scalar` checks it once per process on angles of the range
CartPole visits, and where it fails the angles are passed one by one (slower, still exact).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

RESET_LOW, RESET_HIGH = -0.05, 0.05
"""CartPoleEnv's default bounds of the uniform start state."""
TRIG_CHECK_ANGLES = 20_000
"""Angles :func:`trig_matches_scalar` compares (the range an episode reaches, and beyond)."""


@functools.cache
def trig_matches_scalar() -> bool:
    """Whether ``np.cos`` / ``np.sin`` of a float64 array equal, element by element, the same
    functions of each element as a float64 scalar (as ``CartPoleEnv.step`` calls them), on
    :data:`TRIG_CHECK_ANGLES` angles in +-0.5 rad (an episode ends beyond +-0.21) and their
    neighbours. Computed once per process."""
    rng = np.random.default_rng(12345)
    angles = np.concatenate([rng.uniform(-0.5, 0.5, TRIG_CHECK_ANGLES // 2),
                             rng.uniform(-0.01, 0.01, TRIG_CHECK_ANGLES // 2)])
    for function in (np.cos, np.sin):
        vector = function(angles)
        scalar = np.array([function(np.float64(a)) for a in angles])
        if not np.array_equal(vector, scalar):
            return False
    return True


def _elementwise(function, values: np.ndarray) -> np.ndarray:
    """``function(values)`` ``(k,)``, element by element when the array kernel differs."""
    if trig_matches_scalar():
        return function(values)
    return np.array([function(np.float64(v)) for v in values], dtype=np.float64)


class CartPoleEpisodes:
    """``n`` CartPole-v1 episodes with a time limit of ``max_steps``, advanced together.

    Episode ``i`` after :meth:`reset` is the single environment after ``env.reset(seed=
    seeds[i])``; :meth:`step` advances the episodes of an index as ``env.step`` would each.
    Only live episodes may be stepped (a finished episode is not stepped again, as an
    evaluation never steps one). The physical constants are read from a ``CartPoleEnv``.
    """

    def __init__(self, n: int, max_steps: int):
        from gymnasium.envs.classic_control.cartpole import CartPoleEnv

        env = CartPoleEnv()
        if env.kinematics_integrator != "euler" or env._sutton_barto_reward:
            raise ValueError("CartPoleEpisodes reproduces the default CartPoleEnv only")
        self.gravity = env.gravity
        self.masspole = env.masspole
        self.total_mass = env.total_mass
        self.length = env.length
        self.polemass_length = env.polemass_length
        self.force_mag = env.force_mag
        self.tau = env.tau
        self.theta_threshold = env.theta_threshold_radians
        self.x_threshold = env.x_threshold
        env.close()
        self.n = int(n)
        self.max_steps = int(max_steps)
        self.state = np.zeros((4, self.n), dtype=np.float64)
        """``(4, n)`` float64: x, x_dot, theta, theta_dot of every episode (rows contiguous)."""
        self.elapsed = np.zeros(self.n, dtype=np.int64)
        """``(n,)`` steps taken in each episode (the ``TimeLimit`` wrapper's count)."""

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Start every episode, episode ``i`` from ``seeds[i]``; first observations ``(n, 4)``
        float32."""
        from gymnasium.utils import seeding

        if len(seeds) != self.n:
            raise ValueError(f"{self.n} episodes need {self.n} seeds, got {len(seeds)}")
        for i, seed in enumerate(seeds):
            np_random, _ = seeding.np_random(int(seed))
            self.state[:, i] = np_random.uniform(low=RESET_LOW, high=RESET_HIGH, size=(4,))
        self.elapsed[:] = 0
        return np.ascontiguousarray(self.state.T, dtype=np.float32)

    def step(self, index: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance episodes ``index`` ``(k,)`` by ``actions`` ``(k,)`` (0 push left, 1 push right).

        Returns their observations ``(k, 4)`` float32, rewards ``(k,)`` float64 (1 per step,
        the terminating one included) and whether each episode ended ``(k,)`` bool
        (terminated: the pole or the cart beyond its threshold; or truncated: ``max_steps``
        steps taken).
        """
        index = np.asarray(index, dtype=np.int64)
        x, x_dot, theta, theta_dot = self.state[:, index]  # one gather; each row contiguous
        force = np.where(np.asarray(actions) == 1, self.force_mag, -self.force_mag)
        costheta = _elementwise(np.cos, theta)
        sintheta = _elementwise(np.sin, theta)
        # the expressions of CartPoleEnv.step, operation for operation
        temp = (force + self.polemass_length * np.square(theta_dot) * sintheta) / self.total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * np.square(costheta) / self.total_mass))
        xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass
        x = x + self.tau * x_dot
        x_dot = x_dot + self.tau * xacc
        theta = theta + self.tau * theta_dot
        theta_dot = theta_dot + self.tau * thetaacc
        new = np.stack([x, x_dot, theta, theta_dot])
        self.state[:, index] = new
        # |v| > t is v < -t or v > t, exactly (abs is exact)
        terminated = (np.abs(x) > self.x_threshold) | (np.abs(theta) > self.theta_threshold)
        elapsed = self.elapsed[index] + 1
        self.elapsed[index] = elapsed
        ends = terminated | (elapsed >= self.max_steps)
        return np.ascontiguousarray(new.T, dtype=np.float32), np.ones(len(index)), ends

    def close(self) -> None:
        """Nothing to release (kept for the interface of
        :class:`candere.environments.episodes.GymEpisodes`)."""
