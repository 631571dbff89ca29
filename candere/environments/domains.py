"""Domains: the Gymnasium environments of the paper, behind a registry of short names.

A :class:`Domain` builds its environment with the wrappers the paper needs, so that every
agent observation is a fixed-shape ``float32`` vector of ``obs_dim`` entries and the action
space is ``Discrete(n_actions)``. It also carries the pretraining-state sampler of the paper's
appendix ("Collecting the pretraining dataset") and every per-domain fact the rest of the
package reads: its display label, its success and maximum returns, and the run defaults of the
appendix tables (:class:`DomainDefaults`: budget, pretraining size, classifier settings). No
other module keeps a per-domain table of these; ``docs/package_map.md`` lists who owns what.

A user adds a domain by registering one function that returns a :class:`Domain`::

    @register_domain("mountaincar")
    def _mountaincar() -> Domain:
        return Domain(name="mountaincar", label="Mountain Car",
                      make_env=lambda: gym.make("MountainCar-v0"),
                      defaults=DomainDefaults(budget=1000, pretrain_size=30, ...), ...)

Reading a fact imports no environment library: gymnasium (and MiniGrid) are imported when an
environment is built, so the analysis of stored results reads success returns and labels here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from candere.environments.inputs import (
    RAW_INPUT,
    SCALED_INPUT,
    LearnerInput,
    scaled_input,
)

if TYPE_CHECKING:
    import gymnasium as gym

    from candere.environments.episodes import Episodes


APPENDIX_SAMPLER = "appendix"
"""Sampler name meaning the domain's own pretraining-state distribution (the appendix's)."""


@runtime_checkable
class Expert(Protocol):
    """What the samplers need of a teacher: its action for an observation.

    :class:`candere.teachers.Teacher` (the PPO expert) is one; so is any scripted policy.
    Declared here, by its user, so that this module does not import the teachers (which
    import torch and, for loading, this module).
    """

    def act(self, obs: np.ndarray) -> np.ndarray | int:
        """The expert's action: an ``int`` for one observation ``(obs_dim,)``, ``(n,)`` ints
        for a batch ``(n, obs_dim)``."""
        ...


class StateSampler(Protocol):
    """Draws ``n`` pretraining states, shape ``(n, obs_dim)`` float32, from one generator."""

    def __call__(
        self, domain: Domain, n: int, rng: np.random.Generator, teacher: Expert | None
    ) -> np.ndarray: ...


@dataclass(frozen=True)
class DomainDefaults:
    """The domain's values of the :class:`candere.config.RunConfig` fields a run leaves unset.

    Every field is named as the ``RunConfig`` field it fills (:meth:`RunConfig.resolved`), so
    a field added here is resolved without further code. The values of the paper's three
    domains and their sources are at their registrations below.
    """

    budget: int
    """Labels the teacher gives (``RunConfig.budget="default"``), the appendix's COACH table."""
    pretrain_size: int
    """States in the pretraining dataset (each labelled for every action)."""
    classifier_online_lr: float
    """Adam learning rate of the classifier's online training."""
    relabel_rate: float
    """Active relabelling rate R'."""
    pretrain_loss: str
    """``cross_entropy`` or ``focal``."""
    entropy_coef: float
    """Deep COACH's entropy bonus beta."""
    eval_policy: str
    """``greedy`` or ``sample``: how ``eval/return_mean`` is measured."""


@dataclass(frozen=True)
class Domain:
    """One task of the paper, as the rest of the package sees it."""

    name: str
    """Short registry name, e.g. ``"cartpole"``."""
    label: str
    """The paper's name of the domain, for figure titles and tables, e.g. ``"Cart Pole"``."""
    env_id: str
    """The Gymnasium id the environment is built from."""
    make_env: Callable[[], gym.Env]
    """Builds a fresh environment whose observations are float32 vectors of ``obs_dim``."""
    obs_dim: int
    """Length of the agent's observation vector."""
    n_actions: int
    """Number of discrete actions."""
    state_sampler: StateSampler
    """The appendix's pretraining-state distribution."""
    defaults: DomainDefaults
    """The run settings a run of this domain takes unless it sets them."""
    success_return: float | None = None
    """Episode return the paper counts as success (LunarLander: 200), if it names one."""
    max_return: float | None = None
    """Largest episode return the domain allows, if bounded (CartPole: 1000)."""
    solved_return: float | None = None
    """A seed whose final return reaches this counts as *solved* in the trial-level scores
    (``trial/*_solved``, :mod:`candere.trials.scores`): the success return where the paper names
    one, else a level only a balancing / goal-reaching policy attains; ``None``: not defined."""
    sampler_description: str = ""
    """One line on how ``state_sampler`` draws states, for docs and logs."""
    extra: dict = field(default_factory=dict)
    """Domain-specific constants (e.g. the CartPole sampling box)."""
    learner_inputs: dict[str, LearnerInput] = field(default_factory=dict)
    """Named alternatives to the raw observation as the learner's input (e.g. CNN features)."""
    default_input: str = RAW_INPUT
    """The learner input a run uses unless ``RunConfig.observation`` names another."""
    make_episodes: Callable[[int], Episodes] | None = None
    """Builds ``n`` evaluation episodes advanced together in NumPy, each bit for bit a
    :attr:`make_env` environment (:class:`candere.environments.episodes.Episodes`); ``None``: evaluation
    steps ``make_env`` environments one by one."""

    def input_names(self) -> list[str]:
        """Every learner input this domain offers: ``raw`` and those of :attr:`learner_inputs`."""
        return [RAW_INPUT, *self.learner_inputs]

    def learner_input(self, name: str | None = None) -> LearnerInput:
        """The learner input ``name`` (``None``: :attr:`default_input`); unknown names listed."""
        name = self.default_input if name is None else name
        if name == RAW_INPUT:
            return LearnerInput(self.obs_dim, "the observation vector itself")
        if name not in self.learner_inputs:
            raise ValueError(f"unknown observation {name!r} for domain {self.name}; "
                             f"allowed: {', '.join(self.input_names())}")
        return self.learner_inputs[name]

    def sample_pretrain_states(
        self, n: int, rng: np.random.Generator, teacher: Expert | None = None,
        sampler: str = APPENDIX_SAMPLER,
    ) -> np.ndarray:
        """``n`` states from the pretraining distribution, shape ``(n, obs_dim)`` float32.

        ``sampler``: ``"appendix"`` (the domain's own, :attr:`state_sampler`) or a name of
        :data:`STATE_SAMPLERS` (``"uniform_box"`` needs a box in :attr:`extra`). Samplers
        that roll out the expert (DoorKey, LunarLander, ``"mixed_policy"``) need ``teacher``.
        """
        if n < 1:
            raise ValueError(f"number of pretraining states must be >= 1, got {n}")
        check_sampler(self, sampler)
        draw = self.state_sampler if sampler == APPENDIX_SAMPLER else STATE_SAMPLERS[sampler]
        states = draw(self, n, rng, teacher)
        return np.asarray(states, dtype=np.float32).reshape(n, self.obs_dim)


_REGISTRY: dict[str, Callable[[], Domain]] = {}


def register_domain(name: str) -> Callable[[Callable[[], Domain]], Callable[[], Domain]]:
    """Decorator: register a zero-argument function returning a :class:`Domain` under ``name``."""

    def decorator(factory: Callable[[], Domain]) -> Callable[[], Domain]:
        if name in _REGISTRY:
            raise ValueError(f"domain {name!r} is already registered")
        _REGISTRY[name] = factory
        return factory

    return decorator


def domain_names() -> list[str]:
    """Names of every registered domain, sorted."""
    return sorted(_REGISTRY)


def get_domain(name: str) -> Domain:
    """The :class:`Domain` registered as ``name``; an unknown name lists the known ones."""
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown domain {name!r}; known domains: {', '.join(domain_names())}"
        ) from None
    return factory()


# --- pretraining-state samplers -------------------------------------------------------------


def uniform_box_sampler(
    domain: Domain, n: int, rng: np.random.Generator, teacher: Expert | None
) -> np.ndarray:
    """Uniform states in the box ``domain.extra["state_low"] .. ["state_high"]``."""
    low = np.asarray(domain.extra["state_low"], dtype=np.float64)
    high = np.asarray(domain.extra["state_high"], dtype=np.float64)
    return rng.uniform(low, high, size=(n, low.size)).astype(np.float32)


MIXED_POLICY_EXPERT_PROB = 0.5
"""Probability that the pretraining-state policy takes the expert's action (appendix)."""
MIXED_POLICY_POOL_FACTOR = 10
"""The mixed policy visits at least this many times ``n`` states before ``n`` are drawn."""


def mixed_policy_sampler(
    domain: Domain, n: int, rng: np.random.Generator, teacher: Expert | None
) -> np.ndarray:
    """States visited by a policy taking the expert's action with probability 0.5.

    Whole episodes are rolled out until at least ``MIXED_POLICY_POOL_FACTOR * n`` states are
    visited; then ``n`` of the visits are drawn uniformly without replacement (two visits of one
    state can both be drawn: DoorKey's small grid repeats states). Drawing from a pool, rather
    than keeping the first ``n`` states, spreads the sample over many episodes and phases.
    """
    if teacher is None:
        raise ValueError(f"the {domain.name} pretraining sampler rolls out the expert: pass a teacher")
    env = domain.make_env()
    pool: list[np.ndarray] = []
    while len(pool) < MIXED_POLICY_POOL_FACTOR * n:
        obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
        done = False
        while not done:
            pool.append(obs)
            if rng.random() < MIXED_POLICY_EXPERT_PROB:
                action = int(teacher.act(obs))
            else:
                action = int(rng.integers(domain.n_actions))
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    env.close()
    chosen = rng.choice(len(pool), size=n, replace=False)
    return np.stack([pool[i] for i in chosen])


STATE_SAMPLERS: dict[str, StateSampler] = {
    "uniform_box": uniform_box_sampler,
    "mixed_policy": mixed_policy_sampler,
}
"""Pretraining-state samplers selectable by name (``RunConfig.pretrain_sampler``), besides
``"appendix"``; e.g. ``mixed_policy`` on CartPole is the diagnostic of docs/reproduction.md."""


def check_sampler(domain: Domain, sampler: str) -> None:
    """``ValueError`` naming the allowed samplers if ``sampler`` cannot draw ``domain``'s states."""
    allowed = [APPENDIX_SAMPLER, *STATE_SAMPLERS]
    if sampler not in allowed:
        raise ValueError(f"unknown pretrain_sampler {sampler!r}; allowed: {', '.join(allowed)}")
    if sampler == "uniform_box" and "state_low" not in domain.extra:
        raise ValueError(f"pretrain_sampler 'uniform_box' needs a state box; {domain.name} has "
                         f"none (allowed here: {APPENDIX_SAMPLER}, mixed_policy)")


# --- the paper's three domains --------------------------------------------------------------
#
# Run defaults: the appendix's "COACH Hyperparameters" tables (budget, classifier online
# learning rate, relabelling rate, pretraining loss). Pretraining sizes are the summary
# table's for DoorKey (12) and LunarLander (150); CartPole's 30 is the size of the paper's
# budget study ("a noise-free budget of 30"). entropy_coef and eval_policy are not in the
# paper's tables: docs/reading.md gives the measurements that chose them.


def gym_make(env_id: str, **kwargs) -> gym.Env:
    """``gymnasium.make(env_id, **kwargs)``, importing gymnasium only when an env is built."""
    import gymnasium

    return gymnasium.make(env_id, **kwargs)


CARTPOLE_MAX_STEPS = 1000
"""The paper's CartPole returns reach 1000, so episodes are cut at 1000 steps (not v1's 500)."""
CARTPOLE_STATE_LOW = (-2.4, -2.4, -0.418, -0.418)
CARTPOLE_STATE_HIGH = (2.4, 2.4, 0.418, 0.418)


def _cartpole_episodes(n: int) -> Episodes:
    from candere.environments.cartpole_vector import CartPoleEpisodes

    return CartPoleEpisodes(n, CARTPOLE_MAX_STEPS)


@register_domain("cartpole")
def _cartpole() -> Domain:
    return Domain(
        name="cartpole",
        label="Cart Pole",
        env_id="CartPole-v1",
        make_env=lambda: gym_make("CartPole-v1", max_episode_steps=CARTPOLE_MAX_STEPS),
        obs_dim=4,
        n_actions=2,
        state_sampler=uniform_box_sampler,
        defaults=DomainDefaults(budget=1000, pretrain_size=30, classifier_online_lr=0.01,
                                relabel_rate=0.6, pretrain_loss="cross_entropy",
                                entropy_coef=0.0, eval_policy="greedy"),
        max_return=float(CARTPOLE_MAX_STEPS),
        sampler_description="uniform in the appendix's clipped box (position, velocity, "
        "angle, angular velocity) = +-(2.4, 2.4, 0.418, 0.418)",
        extra={"state_low": CARTPOLE_STATE_LOW, "state_high": CARTPOLE_STATE_HIGH},
        learner_inputs={SCALED_INPUT: scaled_input(
            CARTPOLE_STATE_HIGH, "the appendix box half-widths (2.4, 2.4, 0.418, 0.418)")},
        make_episodes=_cartpole_episodes,
        solved_return=0.95 * CARTPOLE_MAX_STEPS,
    )


LUNARLANDER_HALF_WIDTHS = (2.5, 2.5, 10.0, 10.0, 6.2831855, 10.0, 1.0, 1.0)
"""LunarLander-v3's ``observation_space.high`` (= -low); a test checks them against Gymnasium."""


@register_domain("lunarlander")
def _lunarlander() -> Domain:
    return Domain(
        name="lunarlander",
        label="Lunar Lander",
        env_id="LunarLander-v3",
        make_env=lambda: gym_make("LunarLander-v3"),
        obs_dim=8,
        n_actions=4,
        state_sampler=mixed_policy_sampler,
        defaults=DomainDefaults(budget=5000, pretrain_size=150, classifier_online_lr=0.001,
                                relabel_rate=0.6, pretrain_loss="focal",
                                entropy_coef=0.0, eval_policy="greedy"),
        success_return=200.0,
        solved_return=200.0,
        sampler_description="states of trajectories of a 50% expert / 50% random policy",
        learner_inputs={SCALED_INPUT: scaled_input(
            LUNARLANDER_HALF_WIDTHS, "LunarLander-v3's observation bounds "
            "(2.5, 2.5, 10, 10, 2 pi, 10, 1, 1)")},
    )


def _make_doorkey() -> gym.Env:
    import minigrid  # noqa: F401  (registers the MiniGrid environments)

    from candere.environments.grid_observation import FlatFullyObservableGrid

    return FlatFullyObservableGrid(gym_make("MiniGrid-DoorKey-5x5-v0"))


DOORKEY_GRID_SHAPE = (5, 5, 3)


def _doorkey_episodes(n: int) -> Episodes:
    from candere.environments.doorkey_vector import DoorKeyEpisodes

    return DoorKeyEpisodes(n, _make_doorkey)


def _expert_features(expert: str, dim: int, description: str) -> LearnerInput:
    return LearnerInput(dim, description, feature_expert=expert)


@register_domain("doorkey")
def _doorkey() -> Domain:
    return Domain(
        name="doorkey",
        label="Door Key",
        env_id="MiniGrid-DoorKey-5x5-v0",
        make_env=_make_doorkey,
        obs_dim=int(np.prod(DOORKEY_GRID_SHAPE)),
        n_actions=7,
        state_sampler=mixed_policy_sampler,
        defaults=DomainDefaults(budget=500, pretrain_size=12, classifier_online_lr=0.001,
                                relabel_rate=0.8, pretrain_loss="focal",
                                entropy_coef=0.3, eval_policy="sample"),
        max_return=1.0,
        solved_return=0.9,
        sampler_description="states of trajectories of a 50% expert / 50% random policy",
        extra={"grid_shape": DOORKEY_GRID_SHAPE},
        make_episodes=_doorkey_episodes,
        learner_inputs={
            "cnn5": _expert_features(
                "doorkey_features5", 5, "the 5 features of the frozen CNN of a DoorKey PPO expert "
                "trained with a 5-wide feature layer (the appendix: 'reduce the observation space to 5')"),
            "cnn64": _expert_features(
                "doorkey", 64, "the 64 features of the teacher's own frozen CNN"),
        },
        default_input="cnn64",
    )
