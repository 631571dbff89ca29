"""Train and evaluate PPO experts; write them and their manifest entry into the package."""

from __future__ import annotations

import copy
import json
import platform
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from candere.environments.domains import get_domain
from candere.teachers.expert import MANIFEST_PATH, Teacher, expert_path, read_manifest, sha256_of
from candere.teachers.hyperparameters import expert_settings

if TYPE_CHECKING:
    from stable_baselines3 import PPO


def train_expert(name: str, seed: int = 0, total_timesteps: int | None = None) -> PPO:
    """Train the PPO expert ``name``: a domain (settings of ``PPO_SETTINGS``) or a feature
    expert of ``FEATURE_EXPERTS`` (trained on its domain for its CNN features).

    Returns the trained ``stable_baselines3.PPO`` model.
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    domain_name, settings = expert_settings(name)
    domain = get_domain(domain_name)
    torch.set_num_threads(1)
    env = make_vec_env(domain.make_env, n_envs=settings.n_envs, seed=seed)
    model = PPO(
        "MlpPolicy", env, seed=seed, device="cpu", verbose=0,
        **settings.ppo_kwargs(grid_shape=domain.extra.get("grid_shape")),
    )
    callback = None
    if settings.select_every:
        callback = BestDeterministicPolicy(domain_name, settings.select_every, settings.select_episodes)
    model.learn(total_timesteps=total_timesteps or settings.total_timesteps, callback=callback)
    env.close()
    model.selection_scores = []
    if callback is not None and callback.best_parameters is not None:
        model.policy.load_state_dict(callback.best_parameters)
        model.selection_scores = callback.scores
    return model


SELECTION_SEED = 50_000
"""Selection episodes use env seeds from here on, disjoint from the final evaluation's 10000+."""


class BestDeterministicPolicy(BaseCallback):
    """SB3 callback: every ``every`` steps, score the deterministic policy over ``episodes``
    episodes and remember the best weights (model selection, as RL Zoo's EvalCallback)."""

    def __init__(self, domain_name: str, every: int, episodes: int):
        super().__init__()
        self.domain_name, self.every, self.episodes = domain_name, every, episodes
        self.best_score = -np.inf
        self.best_parameters = None
        self.scores: list[tuple[int, float]] = []
        self._next = every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            teacher = Teacher(self.domain_name, self.model)
            score = float(evaluate_teacher(teacher, self.episodes, seed=SELECTION_SEED).mean())
            self.model.policy.set_training_mode(True)
            self.scores.append((int(self.num_timesteps), score))
            if score > self.best_score:
                self.best_score = score
                self.best_parameters = copy.deepcopy(self.model.policy.state_dict())
        return True


def evaluate_teacher(teacher: Teacher, episodes: int, seed: int = 10_000) -> np.ndarray:
    """Returns of ``episodes`` episodes of the deterministic expert, shape ``(episodes,)``.

    Episode ``i`` resets the domain's environment with seed ``seed + i``.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env = get_domain(teacher.domain).make_env()
    returns = np.zeros(episodes)
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(teacher.act(obs))
            returns[i] += float(reward)
            done = terminated or truncated
    env.close()
    return returns


def library_versions() -> dict[str, str]:
    """Versions of the libraries an expert file depends on."""
    import gymnasium
    import minigrid
    import stable_baselines3

    return {
        "python": platform.python_version(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "minigrid": minigrid.__version__,
        "numpy": np.__version__,
    }


def save_expert(
    model: PPO, name: str, seed: int, eval_episodes: int = 100, manifest_path: Path = MANIFEST_PATH
) -> dict:
    """Save ``model`` as the committed expert ``name`` and record it in the manifest.

    ``name`` is a domain or a feature expert (:func:`expert_settings`). The evaluation over
    ``eval_episodes`` episodes is stored with the entry. Returns the entry.
    """
    domain_name, settings = expert_settings(name)
    path = expert_path(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(path))
    teacher = Teacher.load(domain_name, path, trust_unlisted=True)
    returns = evaluate_teacher(teacher, eval_episodes)
    entry = {
        "file": path.name,
        "sha256": sha256_of(path),
        "seed": seed,
        "total_timesteps": int(model.num_timesteps),
        "domain": domain_name,
        "hyperparameters": settings.as_dict(),
        "selection": [{"step": step, "mean_return": score}
                      for step, score in getattr(model, "selection_scores", [])],
        "versions": library_versions(),
        "evaluation": {
            "episodes": eval_episodes,
            "mean": float(returns.mean()),
            "std": float(returns.std()),
            "env_seeds": f"10000..{10000 + eval_episodes - 1}",
        },
    }
    manifest = read_manifest(manifest_path)
    manifest[name] = entry
    manifest_path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return entry
