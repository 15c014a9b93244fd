"""TorchRL's own GymWrapper over a gymnasium vector env: the env path before issue 14, the reference that
envs/vec_gym.VecGymEnv is checked against (tests/envs/test_vec_gym.py) and timed against (benchmarks/overhead.py).

    old = gymwrapper_env(lambda: gym.make("CartPole-v1"), 4, 3)     # vs make_gym_env("CartPole-v1", num_envs=4, seed=3)
"""

from __future__ import annotations

import gymnasium as gym
from torchrl.envs import Compose, GymWrapper

from envs.gym_envs import env_transforms


def same_step_vec(make_one, num_envs: int) -> gym.vector.SyncVectorEnv:
    """``num_envs`` copies of ``make_one()`` in a SyncVectorEnv that resets a finished env in the same step."""
    return gym.vector.SyncVectorEnv([make_one] * num_envs, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def gymwrapper_env(make_one, num_envs: int, seed: int):
    """The env path before issue 14: TorchRL's GymWrapper over the same SAME_STEP vector env, with make_gym_env's
    transforms (envs.gym_envs.env_transforms, without observation normalisation)."""
    env = GymWrapper(same_step_vec(make_one, num_envs), device="cpu")  # a TransformedEnv (VecGymEnvTransform)
    env = env.append_transform(Compose(*env_transforms(env, atari=False)))
    env.set_seed(seed)
    return env
