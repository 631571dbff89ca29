"""Train and evaluate PPO experts; write them and their manifest entry into the package."""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np
import torch

from candere.domains import get_domain
from candere.teachers.expert import MANIFEST_PATH, Teacher, expert_path, read_manifest, sha256_of
from candere.teachers.hyperparameters import PPO_SETTINGS


def train_expert(domain_name: str, seed: int = 0, total_timesteps: int | None = None):
    """Train a PPO expert for ``domain_name`` with the settings of ``PPO_SETTINGS``.

    Returns the trained ``stable_baselines3.PPO`` model.
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    domain = get_domain(domain_name)
    settings = PPO_SETTINGS[domain_name]
    torch.set_num_threads(1)
    env = make_vec_env(domain.make_env, n_envs=settings.n_envs, seed=seed)
    model = PPO(
        "MlpPolicy", env, seed=seed, device="cpu", verbose=0,
        **settings.ppo_kwargs(grid_shape=domain.extra.get("grid_shape")),
    )
    model.learn(total_timesteps=total_timesteps or settings.total_timesteps)
    env.close()
    return model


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
    model, domain_name: str, seed: int, eval_episodes: int = 100, manifest_path: Path = MANIFEST_PATH
) -> dict:
    """Save ``model`` as the committed expert of ``domain_name`` and record it in the manifest.

    The evaluation over ``eval_episodes`` episodes is stored with the entry. Returns the entry.
    """
    path = expert_path(domain_name)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(path))
    teacher = Teacher.load(domain_name, path, trust_unlisted=True)
    returns = evaluate_teacher(teacher, eval_episodes)
    entry = {
        "file": path.name,
        "sha256": sha256_of(path),
        "seed": seed,
        "total_timesteps": int(model.num_timesteps),
        "hyperparameters": PPO_SETTINGS[domain_name].as_dict(),
        "versions": library_versions(),
        "evaluation": {
            "episodes": eval_episodes,
            "mean": float(returns.mean()),
            "std": float(returns.std()),
            "env_seeds": f"10000..{10000 + eval_episodes - 1}",
        },
    }
    manifest = read_manifest(manifest_path)
    manifest[domain_name] = entry
    manifest_path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return entry
