"""The Gymnasium env: passes check_env, is reproducible under a seed, terminates on damage,
renders rgb_array frames."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import crl2rt  # noqa: F401  (registers the env)
from crl2rt.errors import PlantInputError
from crl2rt.plant.registration import ENV_ID


def test_env_passes_gymnasium_checker_render_modes_included():
    env = gym.make(ENV_ID, condition="load2-40hz", render_mode="rgb_array")
    check_env(env.unwrapped)


def test_rgb_array_draws_the_wings_as_they_move():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(40):
        env.step(np.full(4, 0.5))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (320, 512, 3) and first.shape == frame.shape
    assert not np.array_equal(first, frame)
    assert env.metadata["render_fps"] == 2000


def test_render_without_a_mode_returns_none_and_a_bad_mode_lists_the_valid_ones():
    from crl2rt.errors import ConfigError
    from crl2rt.plant.env import TandemWingEnv

    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.unwrapped.render() is None
    with pytest.raises(ConfigError, match="rgb_array"):
        TandemWingEnv(render_mode="ansi")


def test_spaces_follow_eq_76():
    env = gym.make(ENV_ID)
    assert env.observation_space.shape == (80,)
    assert env.action_space.shape == (4,)
    assert env.spec.max_episode_steps == 20_000


def _rollout(seed, steps=50):
    env = gym.make(ENV_ID, condition="load1-40hz")
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    trace = [obs]
    for _ in range(steps):
        obs, reward, *_ = env.step(rng.uniform(-1, 1, 4))
        trace.append(np.append(obs, reward))
    return np.concatenate(trace)


def test_same_seed_same_trajectory_and_different_seed_differs():
    assert np.array_equal(_rollout(7), _rollout(7))
    env_a, env_b = gym.make(ENV_ID), gym.make(ENV_ID)
    amps = set()
    for seed in range(12):
        env_a.reset(seed=seed)
        amps.add(float(env_a.unwrapped.cpg.amplitudes[0]))
    assert len(amps) > 1
    env_b.reset(seed=1)


def test_reward_is_minus_cost_and_info_has_errors():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    for _ in range(20):
        _, reward, _, _, info = env.step(np.zeros(4))
    expected = np.sum(np.abs(info["errors"])) / (2 * np.pi)
    assert reward == pytest.approx(-info["cost"]) and info["cost"] == pytest.approx(expected)


def test_damage_terminates_the_episode():
    env = gym.make(ENV_ID, condition="load1-20hz")
    env.reset(seed=0)
    steps = 0
    terminated = False
    while not terminated and steps < 4000:
        _, _, terminated, _, info = env.step(np.full(4, 1.0))  # full torque one way
        steps += 1
    assert terminated and info["damage"] and steps < 4000
    assert np.max(np.abs(info["errors"])) > np.radians(90)


def test_non_finite_action_raises():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(PlantInputError):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
