"""Frozen feature extractors taken from committed experts (the learner's DoorKey input).

The appendix: "Minigrid Doorkey is set to be fully observable and we use a CNN-based feature
extractor to reduce the observation space to 5". A feature expert is a PPO expert trained
with the domain's recipe (:data:`candere.teachers.hyperparameters.FEATURE_EXPERTS`); its CNN
(SB3's ``features_extractor``) is loaded under the same manifest check as a teacher, frozen,
and applied to observations before the learner and the classifier see them.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np
import torch

from candere.teachers import expert as experts
from candere.teachers.hyperparameters import expert_settings

if TYPE_CHECKING:
    from candere.environments.inputs import Encoder, LearnerInput


class FrozenFeatures:
    """``__call__(obs (n, obs_dim)) -> (n, features_dim)`` float32 through a frozen module.

    The module's parameters have ``requires_grad=False`` and the forward pass runs under
    ``torch.no_grad()``, returning NumPy: nothing downstream can send a gradient into it.
    """

    def __init__(self, module: torch.nn.Module):
        self.module = module.eval()
        for parameter in self.module.parameters():
            parameter.requires_grad_(False)

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        tensor = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        single = tensor.ndim == 1
        features = self.module(tensor.reshape(1, -1) if single else tensor).numpy()
        return features[0] if single else features


@functools.cache
def frozen_features(expert: str) -> FrozenFeatures:
    """The frozen CNN of the committed expert ``expert`` (loaded once per process, hash-checked)."""
    domain, _ = expert_settings(expert)
    teacher = experts.Teacher.load(domain, experts.expert_path(expert))
    return FrozenFeatures(teacher.policy.features_extractor)


def _identity(obs: np.ndarray) -> np.ndarray:
    return obs


def learner_encoder(learner_input: LearnerInput) -> Encoder:
    """The frozen map from raw observations to ``learner_input``: the CNN of its
    :attr:`~candere.environments.domains.LearnerInput.feature_expert`, else its own ``build_encoder``,
    else the identity."""
    if learner_input.feature_expert is not None:
        return frozen_features(learner_input.feature_expert)
    if learner_input.build_encoder is not None:
        return learner_input.build_encoder()
    return _identity
