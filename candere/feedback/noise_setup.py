"""The noise model a run's config names, and the reference states state-dependent noise is
calibrated on (``noise_model``: symmetric, asymmetric, state-dependent; :mod:`candere.feedback.noise`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from candere.feedback.noise import (
    AsymmetricNoise,
    NoiseModel,
    StateDependentNoise,
    SymmetricNoise,
    margin_uncertainty,
)

if TYPE_CHECKING:
    from candere.config import RunConfig
    from candere.environments.domains import Domain
    from candere.feedback.channel import ScriptedTeacher

STATE_DEPENDENT_REFERENCE_STATES = 500
"""States drawn to calibrate state-dependent noise to its mean rate."""


def build_noise_model(config: RunConfig, domain: Domain, teacher: ScriptedTeacher,
                      rng: np.random.Generator) -> NoiseModel:
    """The feedback noise model the config names."""
    if config.noise_model == "symmetric":
        return SymmetricNoise(config.noise)
    if config.noise_model == "asymmetric":
        return AsymmetricNoise(config.noise, config.noise_negative)
    return StateDependentNoise(config.noise, reference_uncertainty(domain, teacher, rng))


def reference_uncertainty(domain: Domain, teacher: ScriptedTeacher,
                          rng: np.random.Generator) -> np.ndarray:
    """The expert's margin uncertainty in [0, 1] at :data:`STATE_DEPENDENT_REFERENCE_STATES`
    states of ``domain``'s pretraining sampler drawn with ``rng``, shape ``(500,)``: the
    reference a state-dependent noise model is calibrated on."""
    states = domain.sample_pretrain_states(STATE_DEPENDENT_REFERENCE_STATES, rng, teacher)
    return margin_uncertainty(teacher.action_probabilities(states))


