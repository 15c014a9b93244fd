"""DeepSea follows bsuite's definition: N steps down, a fixed random action mapping per cell, 0.01/N per right,
+1 for a right in the last column; its TorchRL view and the recipes' --env deep-sea --size N."""

import gymnasium as gym
import numpy as np
import pytest
from torchrl.envs.utils import check_env_specs

from envs.deep_sea import DeepSea, optimal_actions
from envs.errors import ConfigError
from envs.gym_envs import make_gym_env
from recipes import ppo


def play(env, policy):
    """Plays one episode with ``policy(env) -> action``; returns (return, cells visited, steps, terminated)."""
    obs, _ = env.reset(seed=0)
    total, cells, steps = 0.0, [np.flatnonzero(obs)[0]], 0
    for _ in range(10 * env.size):
        obs, r, terminated, truncated, _ = env.step(policy(env))
        total, steps = total + r, steps + 1
        cells.append(np.flatnonzero(obs)[0])
        if terminated or truncated:
            break
    return total, cells, steps, terminated


@pytest.mark.parametrize("size", [2, 5, 16])
def test_going_right_every_step_is_the_only_rewarded_path(size):
    env = DeepSea(size)
    total, cells, steps, terminated = play(env, lambda e: optimal_actions(e)[e.row])
    assert steps == size and terminated
    assert total == pytest.approx(1.0 - 0.01)  # +1 at the bottom right, minus N rights × 0.01 / N
    assert [divmod(c, size) for c in cells] == [(i, i) for i in range(size)] + [(size - 1, size - 1)]
    total, cells, _, _ = play(env, lambda e: 1 - e.action_mapping[e.row, e.column])  # always left: free, nothing

    assert total == 0.0 and all(c % size == 0 for c in cells)


def test_right_costs_and_walls():
    env = DeepSea(4)
    env.reset()
    right = env.action_mapping[0, 0]
    _, r, *_ = env.step(right)
    assert r == pytest.approx(-0.01 / 4) and (env.row, env.column) == (1, 1)
    _, r, *_ = env.step(1 - env.action_mapping[1, 1])
    assert r == 0.0 and env.column == 0
    _, r, *_ = env.step(1 - env.action_mapping[2, 0])  # left at the wall stays in column 0
    assert r == 0.0 and env.column == 0


def test_mapping_is_fixed_per_task_and_random_per_cell():
    a, b = DeepSea(20), DeepSea(20)
    assert (a.action_mapping == b.action_mapping).all()  # the same task for every run seed
    assert 0.3 < a.action_mapping.mean() < 0.7  # both meanings occur
    assert not (DeepSea(20, mapping_seed=1).action_mapping == a.action_mapping).all()
    with pytest.raises(ValueError, match="size"):
        DeepSea(1)


def test_registered_and_batched_in_torchrl():
    assert gym.make("DeepSea-v0", size=6).observation_space.shape == (36,)
    env = make_gym_env("deep-sea", num_envs=3, seed=0, env_kwargs={"size": 6})
    check_env_specs(env)
    td = env.rollout(6, break_when_any_done=False)
    assert td["next", "done"][:, -1].all() and not td["next", "done"][:, :-1].any()  # every episode lasts N steps
    assert (td["observation"].sum(-1) == 1).all()


def test_size_option():
    assert ppo.Config(env="deep-sea", size=7).size == 7
    with pytest.raises(ConfigError, match="size"):
        ppo.Config(size=7).validate()  # CartPole takes no size
    with pytest.raises(ConfigError, match="size"):
        ppo.Config(env="deep-sea", size=1).validate()
