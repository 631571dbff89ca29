"""The scripted teacher: a committed PPO expert, loaded only when its sha256 is in the manifest."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:
    from stable_baselines3 import PPO

EXPERTS_DIR = Path(__file__).resolve().parent / "experts"
MANIFEST_PATH = EXPERTS_DIR / "manifest.json"


class UntrustedExpertError(ValueError):
    """An expert file whose sha256 is not listed in the manifest (it may hold any pickle)."""


def sha256_of(path: Path) -> str:
    """Hex sha256 of a file."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def read_manifest(path: Path = MANIFEST_PATH) -> dict:
    """The manifest: ``{domain: {file, sha256, seed, total_timesteps, versions, evaluation}}``."""
    if not path.exists():
        return {}
    return json.loads(path.read_text())


def expert_path(name: str) -> Path:
    """Where the committed expert ``name`` (a domain, or a feature expert) lives."""
    return EXPERTS_DIR / f"{name}.zip"


class Teacher:
    """Deterministic PPO expert of one domain; gives the optimal action for observations.

    Build it with :meth:`load`. ``act`` and ``action_probabilities`` take one observation of
    shape ``(obs_dim,)`` or a batch ``(n, obs_dim)``. It is a :class:`candere.environments.domains.Expert`,
    the protocol the pretraining-state samplers roll out (so ``candere.environments.domains`` needs no
    import of this module).
    """

    def __init__(self, domain: str, model: PPO) -> None:
        self.domain = domain
        self.model = model
        self.policy = model.policy
        self.policy.set_training_mode(False)

    @classmethod
    def load(
        cls, domain: str, path: str | Path | None = None, *, trust_unlisted: bool = False
    ) -> Teacher:
        """Load the expert of ``domain`` (default: the committed one).

        The file's sha256 must be one the manifest lists, because a stable-baselines3 zip
        holds pickles that run code when loaded. ``trust_unlisted=True`` loads any file.
        """
        from stable_baselines3 import PPO

        from candere.environments.domains import get_domain

        get_domain(domain)  # unknown names fail here with the list of known ones
        path = Path(path) if path is not None else expert_path(domain)
        if not path.exists():
            raise FileNotFoundError(
                f"no expert file at {path}; train one with "
                f"`python -m candere.teachers train {domain}`"
            )
        if not trust_unlisted:
            digest = sha256_of(path)
            listed = {entry["sha256"] for entry in read_manifest().values()}
            if digest not in listed:
                raise UntrustedExpertError(
                    f"expert file {path} has sha256 {digest}, which the manifest "
                    f"{MANIFEST_PATH} does not list; refusing to unpickle it "
                    "(pass trust_unlisted=True / --trust-unlisted to load it anyway)"
                )
        # The schedules are only needed to continue training; replacing them avoids
        # unpickling closures across library versions.
        custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
        model = PPO.load(str(path), device="cpu", custom_objects=custom)
        return cls(domain, model)

    def _obs_tensor(self, obs: np.ndarray) -> tuple[torch.Tensor, bool]:
        obs = np.asarray(obs, dtype=np.float32)
        single = obs.ndim == 1
        return torch.as_tensor(obs.reshape(1, -1) if single else obs), single

    @torch.no_grad()
    def action_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """Expert's action distribution, shape ``(n_actions,)`` or ``(n, n_actions)``."""
        tensor, single = self._obs_tensor(obs)
        probs = self.policy.get_distribution(tensor).distribution.probs.numpy()
        return probs[0] if single else probs

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray | int:
        """Deterministic expert action: an ``int`` for one observation, ``(n,)`` ints for a batch."""
        tensor, single = self._obs_tensor(obs)
        actions = self.policy.get_distribution(tensor).mode().numpy().astype(np.int64)
        return int(actions[0]) if single else actions
