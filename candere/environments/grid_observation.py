"""MiniGrid observations as the flat float vectors every domain's agent sees."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class FlatFullyObservableGrid(gym.ObservationWrapper):
    """MiniGrid with the full grid encoding (object, colour, state per cell) as a float vector.

    The agent's position and direction are part of the encoding (MiniGrid's
    ``FullyObsWrapper``), so the vector is a complete, Markov description of the state.
    Shape ``(width * height * 3,)``, values are MiniGrid's small integer codes (0..10).

    ``skip_agent_view``: MiniGrid computes the agent's partial view after every step and
    reset (``MiniGridEnv.gen_obs``: a slice of the grid, rotations and a visibility pass,
    about 90 % of a DoorKey step), and ``FullyObsWrapper`` then replaces that view by the full
    grid, so it is never seen. With this flag the environment's ``gen_obs`` returns a blank
    view of the same shape instead: every observation, reward and ending is unchanged
    (``tests/test_domains.py`` compares them), a step costs a fraction. Only for
    environments that do not read their own view (``MiniGridEnv.agent_sees`` does; no
    MiniGrid environment calls it).
    """

    def __init__(self, env: gym.Env, skip_agent_view: bool = True):
        from minigrid.wrappers import FullyObsWrapper, ImgObsWrapper

        if skip_agent_view:
            _blank_agent_view(env.unwrapped)
        env = ImgObsWrapper(FullyObsWrapper(env))
        super().__init__(env)
        self.grid_shape = env.observation_space.shape
        size = int(np.prod(self.grid_shape))
        self.observation_space = gym.spaces.Box(0.0, 255.0, (size,), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32).reshape(-1)


def _blank_agent_view(base) -> None:
    """Make the MiniGrid environment ``base`` (unwrapped) return a blank agent view from
    ``gen_obs``, with its real direction and mission (see :class:`FlatFullyObservableGrid`)."""
    space = base.observation_space["image"]

    def gen_obs() -> dict:  # a new array each time, as Gymnasium's checker asks
        return {"image": np.zeros(space.shape, dtype=space.dtype), "direction": base.agent_dir,
                "mission": base.mission}

    base.gen_obs = gen_obs
