"""MiniGrid observations as the flat float vectors every domain's agent sees."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class FlatFullyObservableGrid(gym.ObservationWrapper):
    """MiniGrid with the full grid encoding (object, colour, state per cell) as a float vector.

    The agent's position and direction are part of the encoding (MiniGrid's
    ``FullyObsWrapper``), so the vector is a complete, Markov description of the state.
    Shape ``(width * height * 3,)``, values are MiniGrid's small integer codes (0..10).
    """

    def __init__(self, env: gym.Env):
        from minigrid.wrappers import FullyObsWrapper, ImgObsWrapper

        env = ImgObsWrapper(FullyObsWrapper(env))
        super().__init__(env)
        self.grid_shape = env.observation_space.shape
        size = int(np.prod(self.grid_shape))
        self.observation_space = gym.spaces.Box(0.0, 255.0, (size,), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32).reshape(-1)
