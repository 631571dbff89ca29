"""PPO settings of the scripted teachers (paper appendix "Scripted teacher"; RL Zoo ``ppo.yml``).

Where the appendix table and RL Zoo differ, the table is followed for the network (2x64,
ReLU) and RL Zoo for the optimisation settings the issue lists; the differences are listed in
``docs/teachers.md``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

from torch import nn


@dataclass(frozen=True)
class PPOSettings:
    """Arguments of ``stable_baselines3.PPO`` for one domain's expert."""

    total_timesteps: int
    """Environment steps of PPO training."""
    n_envs: int
    """Parallel environments (``DummyVecEnv``)."""
    n_steps: int
    """Rollout length per environment."""
    batch_size: int
    gae_lambda: float
    gamma: float
    n_epochs: int
    learning_rate: float
    """Initial learning rate; ``linear_lr`` decays it linearly to 0."""
    linear_lr: bool = False
    clip_range: float = 0.2
    linear_clip: bool = False
    ent_coef: float = 0.0
    net_arch: tuple[int, ...] = (64, 64)
    cnn: bool = False
    """Use :class:`candere.teachers.networks.GridCNN` as features extractor (DoorKey)."""
    features_dim: int = 64
    """Width of the CNN's last (linear) feature layer, when ``cnn``."""
    select_every: int | None = None
    """If set, evaluate the deterministic policy every this many steps and keep the best."""
    select_episodes: int = 50
    """Episodes per selection evaluation (seeds disjoint from the manifest's evaluation)."""
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Plain dict for the manifest."""
        return asdict(self)

    def ppo_kwargs(self, grid_shape: Sequence[int] | None = None) -> dict:
        """Keyword arguments for ``PPO(policy, env, **kwargs)``."""

        def schedule(value: float, linear: bool):
            return (lambda progress: progress * value) if linear else value

        policy_kwargs: dict = {"net_arch": list(self.net_arch), "activation_fn": nn.ReLU}
        if self.cnn:
            from candere.teachers.networks import GridCNN

            policy_kwargs["features_extractor_class"] = GridCNN
            policy_kwargs["features_extractor_kwargs"] = {
                "grid_shape": grid_shape, "features_dim": self.features_dim,
            }
        return {
            "n_steps": self.n_steps,
            "batch_size": self.batch_size,
            "gae_lambda": self.gae_lambda,
            "gamma": self.gamma,
            "n_epochs": self.n_epochs,
            "learning_rate": schedule(self.learning_rate, self.linear_lr),
            "clip_range": schedule(self.clip_range, self.linear_clip),
            "ent_coef": self.ent_coef,
            "policy_kwargs": policy_kwargs,
        }


PPO_SETTINGS: dict[str, PPOSettings] = {
    "cartpole": PPOSettings(
        total_timesteps=100_000, n_envs=8, n_steps=32, batch_size=256, gae_lambda=0.8,
        gamma=0.98, n_epochs=20, learning_rate=1e-3, linear_lr=True, clip_range=0.2,
        linear_clip=True,
    ),
    "lunarlander": PPOSettings(
        total_timesteps=1_000_000, n_envs=16, n_steps=1024, batch_size=64, gae_lambda=0.98,
        gamma=0.999, n_epochs=4, learning_rate=3e-4, ent_coef=0.01,
    ),
    # DoorKey deviates from RL Zoo's 1e5 steps: with the fully observable grid and the CNN,
    # 1e5 steps gave a deterministic return of 0.20 and 3e5 steps 0.91-0.92 (seed 0) and
    # 0.57 (seed 1), under the 0.93 bar; see docs/teachers.md.
    "doorkey": PPOSettings(
        total_timesteps=500_000, n_envs=8, n_steps=128, batch_size=64, gae_lambda=0.95,
        gamma=0.99, n_epochs=10, learning_rate=2.5e-4, clip_range=0.2, ent_coef=0.01, cnn=True,
        select_every=25_000,
    ),
}

FEATURE_EXPERTS: dict[str, tuple[str, PPOSettings]] = {
    # The appendix: "we use a CNN-based feature extractor to reduce the observation space to
    # 5". The same PPO recipe as the DoorKey teacher with a 5-wide feature layer; only its CNN
    # is used (as the learner's and classifier's frozen input), the teacher stays the expert.
    "doorkey_features5": ("doorkey", dataclasses.replace(PPO_SETTINGS["doorkey"], features_dim=5)),
}
"""Experts trained for their feature extractor only: ``{name: (domain, settings)}``."""


def expert_settings(name: str) -> tuple[str, PPOSettings]:
    """``(domain, settings)`` of the expert called ``name`` (a domain or a feature expert)."""
    if name in PPO_SETTINGS:
        return name, PPO_SETTINGS[name]
    if name in FEATURE_EXPERTS:
        return FEATURE_EXPERTS[name]
    known = ", ".join([*PPO_SETTINGS, *FEATURE_EXPERTS])
    raise ValueError(f"unknown expert {name!r}; known experts: {known}")
