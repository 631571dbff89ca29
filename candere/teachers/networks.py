"""The DoorKey expert's CNN feature extractor (appendix table: 16/32/64 channels, 2x2 kernels)."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

GRID_CODE_SCALE = 0.1
"""MiniGrid's cell codes are integers up to 10; scaled to [0, 1] before the convolutions."""


class GridCNN(BaseFeaturesExtractor):
    """CNN over the fully observable MiniGrid encoding, read from its flat float vector.

    The observation is the flattened ``(height, width, 3)`` grid of
    :class:`candere.environments.grid_observation.FlatFullyObservableGrid`; it is reshaped to
    channels-first and
    passed through three 2x2 convolutions with 16, 32 and 64 channels (the appendix table,
    as in the MiniGrid PPO starter code). The starter code's 2x2 max-pool is left out: on a
    5x5 grid it would shrink the map below the third kernel. Output: ``features_dim`` floats.
    """

    def __init__(self, observation_space: gym.spaces.Box, grid_shape: Sequence[int] = (5, 5, 3),
                 features_dim: int = 64):
        super().__init__(observation_space, features_dim)
        self.grid_shape = tuple(grid_shape)
        height, width, channels = self.grid_shape
        if int(np.prod(self.grid_shape)) != observation_space.shape[0]:
            raise ValueError(
                f"grid_shape {self.grid_shape} does not match observation size {observation_space.shape[0]}"
            )
        self.cnn = nn.Sequential(
            nn.Conv2d(channels, 16, 2), nn.ReLU(),
            nn.Conv2d(16, 32, 2), nn.ReLU(),
            nn.Conv2d(32, 64, 2), nn.ReLU(),
            nn.Flatten(),
        )
        n_flat = 64 * (height - 3) * (width - 3)
        self.linear = nn.Sequential(nn.Linear(n_flat, features_dim), nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        grid = observations.reshape(-1, *self.grid_shape).permute(0, 3, 1, 2) * GRID_CODE_SCALE
        return self.linear(self.cnn(grid))
