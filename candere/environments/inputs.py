"""What the learner sees of an observation: the named learner inputs a domain offers.

A :class:`LearnerInput` is the frozen map from the raw observation (which the teacher and the
environment keep) to what the actor (or H-model), its buffer and the CANDERE classifier see:
the observation itself (``raw``), the observation over the domain's half-widths (``scaled``,
:class:`ScaledObservation`) or a frozen expert's features (DoorKey's ``cnn5``, ``cnn64``,
named by :attr:`LearnerInput.feature_expert` and built by the teachers). Domains declare
theirs (:attr:`candere.environments.domains.Domain.learner_inputs`); ``RunConfig.observation``
chooses one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Encoder = Callable[[np.ndarray], np.ndarray]
"""Maps observations ``(n, obs_dim)`` to the learner's inputs ``(n, dim)`` float32 (frozen)."""

RAW_INPUT = "raw"
"""Learner-input name meaning the observation vector itself (every domain has it)."""


@dataclass(frozen=True)
class LearnerInput:
    """What the learner and the feedback classifier see of an observation.

    The teacher always sees the raw observation; the agent's actor (or H-model), its buffer
    and the CANDERE classifier see ``encoder(obs)``. The encoder is frozen: it is applied to
    observations as they arrive, outside any autograd graph, so no gradient can reach it.
    """

    dim: int
    """Length of the learner's input vector."""
    description: str
    """One line for docs and logs."""
    build_encoder: Callable[[], Encoder] | None = None
    """Builds the frozen encoder; ``None``: the identity (the raw observation), unless
    :attr:`feature_expert` names one."""
    feature_expert: str | None = None
    """The committed expert whose frozen CNN is the encoder (e.g. ``"doorkey"``), named here
    and loaded by :func:`candere.teachers.features.learner_encoder`: a domain knows no expert
    code."""


SCALED_INPUT = "scaled"
"""Learner-input name: the observation divided entry by entry by the domain's half-widths."""


class ScaledObservation:
    """The frozen encoder of the ``scaled`` learner input: ``obs / half_widths``, float32.

    Args:
        half_widths: shape ``(obs_dim,)``, every entry > 0 (the domain's box or bounds).
    """

    def __init__(self, half_widths: tuple[float, ...]):
        widths = np.asarray(half_widths, dtype=np.float32)
        if widths.ndim != 1 or not np.all(widths > 0):
            raise ValueError(f"half_widths must be a vector of positive numbers, got {half_widths}")
        self.half_widths = widths

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` shape ``(n, obs_dim)`` (or ``(obs_dim,)``) -> the same shape, float32."""
        return (np.asarray(obs, dtype=np.float32) / self.half_widths).astype(np.float32)


def scaled_input(half_widths: tuple[float, ...], source: str) -> LearnerInput:
    """The ``scaled`` learner input of a domain whose half-widths are ``half_widths``
    (``source`` says where they come from, for docs and logs)."""
    return LearnerInput(len(half_widths), f"the observation divided by {source}",
                        lambda: ScaledObservation(half_widths))
