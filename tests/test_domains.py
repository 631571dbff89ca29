"""Domains: registry, observation contract, pretraining samplers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from candere.environments.domains import (
    CARTPOLE_STATE_HIGH,
    CARTPOLE_STATE_LOW,
    Domain,
    DomainDefaults,
    domain_names,
    get_domain,
    register_domain,
    uniform_box_sampler,
)


@pytest.mark.parametrize(("name", "obs_dim", "n_actions"),
                         [("cartpole", 4, 2), ("lunarlander", 8, 4), ("doorkey", 75, 7)])
def test_observation_is_fixed_shape_float_vector(name, obs_dim, n_actions):
    domain = get_domain(name)
    env = domain.make_env()
    obs, _ = env.reset(seed=0)
    assert obs.shape == (obs_dim,) and obs.dtype == np.float32
    assert env.action_space.n == n_actions == domain.n_actions
    obs, *_ = env.step(0)
    assert obs.shape == (obs_dim,) and obs.dtype == np.float32
    env.close()


def test_cartpole_runs_to_1000_steps():
    env = get_domain("cartpole").make_env()
    assert env.spec.max_episode_steps == 1000
    assert get_domain("cartpole").max_return == 1000


def test_lunarlander_success_return_and_version():
    domain = get_domain("lunarlander")
    assert domain.success_return == 200 and domain.env_id == "LunarLander-v3"


def test_doorkey_is_fully_observable():
    env = get_domain("doorkey").make_env()
    obs, _ = env.reset(seed=3)
    grid = obs.reshape(5, 5, 3)
    agent_cells = np.argwhere(grid[:, :, 0] == 10)  # MiniGrid object index 10 = agent
    assert len(agent_cells) == 1  # the agent is on the map: a full, not egocentric, view
    assert np.any(grid[:, :, 0] == 5) and np.any(grid[:, :, 0] == 4)  # key and door visible


def test_doorkey_without_the_agent_view_is_the_same_environment():
    """The blank agent view (FlatFullyObservableGrid's skip_agent_view) changes no observation,
    reward or ending: episodes of a half-expert, half-random policy (keys picked up, doors
    opened, goals reached, time limits hit) compared step by step with MiniGrid's own view."""
    from candere.environments.domains import gym_make
    from candere.environments.grid_observation import FlatFullyObservableGrid
    from candere.teachers import Teacher

    teacher = Teacher.load("doorkey")
    fast = get_domain("doorkey").make_env()
    full = FlatFullyObservableGrid(gym_make("MiniGrid-DoorKey-5x5-v0"), skip_agent_view=False)
    rng = np.random.default_rng(0)
    endings = set()
    for episode in range(12):
        obs, _ = fast.reset(seed=episode)
        want, _ = full.reset(seed=episode)
        assert np.array_equal(obs, want)
        expert_share = 0.9 if episode % 2 else 0.2
        done = False
        while not done:
            action = int(teacher.act(obs)) if rng.random() < expert_share else int(rng.integers(7))
            obs, reward, terminated, truncated, _ = fast.step(action)
            want, want_reward, want_terminated, want_truncated, _ = full.step(action)
            assert np.array_equal(obs, want) and obs.dtype == want.dtype
            assert (reward, terminated, truncated) == (want_reward, want_terminated, want_truncated)
            done = terminated or truncated
        endings.add("goal" if terminated else "time limit")
    assert endings == {"goal", "time limit"}


def test_cartpole_sampler_stays_in_clipped_box(rng):
    states = get_domain("cartpole").sample_pretrain_states(5000, rng)
    assert states.shape == (5000, 4) and states.dtype == np.float32
    assert np.all(states >= np.array(CARTPOLE_STATE_LOW, np.float32))
    assert np.all(states <= np.array(CARTPOLE_STATE_HIGH, np.float32))
    # Uniform: each coordinate's mean is near the box centre (0), its spread near the box.
    assert np.all(np.abs(states.mean(axis=0)) < 0.05 * np.array(CARTPOLE_STATE_HIGH))
    assert np.all(states.max(axis=0) > 0.99 * np.array(CARTPOLE_STATE_HIGH))


def test_mixed_policy_sampler_needs_a_teacher(rng):
    with pytest.raises(ValueError, match="pass a teacher"):
        get_domain("lunarlander").sample_pretrain_states(5, rng)


def test_mixed_policy_sampler_returns_visited_states(rng, threshold_teacher):
    states = get_domain("lunarlander").sample_pretrain_states(20, rng, threshold_teacher)
    assert states.shape == (20, 8) and len(np.unique(states, axis=0)) == 20


def test_unknown_domain_lists_known_ones():
    expected = "unknown domain 'atari'; known domains: cartpole, doorkey, lunarlander"
    with pytest.raises(ValueError, match=expected):
        get_domain("atari")


def test_user_registers_a_domain_with_one_function():
    name = "test_mountaincar"

    @register_domain(name)
    def _mountaincar() -> Domain:
        return Domain(name=name, label="Mountain Car", env_id="MountainCar-v0",
                      make_env=lambda: gym.make("MountainCar-v0"),
                      obs_dim=2, n_actions=3, state_sampler=uniform_box_sampler,
                      defaults=DomainDefaults(budget=1000, pretrain_size=30, classifier_online_lr=0.001,
                                              relabel_rate=0.6, pretrain_loss="focal",
                                              entropy_coef=0.0, eval_policy="greedy"),
                      extra={"state_low": (-1.2, -0.07), "state_high": (0.6, 0.07)})

    assert name in domain_names()
    assert get_domain(name).sample_pretrain_states(3, np.random.default_rng(0)).shape == (3, 2)
    with pytest.raises(ValueError, match="already registered"):
        register_domain(name)(_mountaincar)


def test_bad_sample_size(rng):
    with pytest.raises(ValueError, match="number of pretraining states must be >= 1, got 0"):
        get_domain("cartpole").sample_pretrain_states(0, rng)


def test_named_sampler_replaces_the_appendix_one(rng, threshold_teacher):
    # CartPole's appendix box spans +-2.4 in velocity; a random-ish rollout starts near 0 and
    # ends when |angle| > 0.2095, so its states lie well inside the box in angle.
    states = get_domain("cartpole").sample_pretrain_states(200, rng, threshold_teacher,
                                                           sampler="mixed_policy")
    assert states.shape == (200, 4)
    assert np.all(np.abs(states[:, 2]) <= 0.2095 + 0.05)
    assert len(np.unique(states, axis=0)) == 200


def test_unknown_or_unfit_sampler_is_refused(rng):
    with pytest.raises(ValueError, match="unknown pretrain_sampler 'grid'; allowed: appendix, "
                                         "uniform_box, mixed_policy"):
        get_domain("cartpole").sample_pretrain_states(3, rng, sampler="grid")
    with pytest.raises(ValueError, match="'uniform_box' needs a state box; lunarlander has none"):
        get_domain("lunarlander").sample_pretrain_states(3, rng, sampler="uniform_box")
