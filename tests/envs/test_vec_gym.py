"""envs/vec_gym.VecGymEnv gives the transitions TorchRL's GymWrapper gives, with the same seeds and actions."""

import gymnasium as gym
import pytest
import torch
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from envs.gym_envs import env_transforms, forget_last_step, make_gym_env
from envs.gymwrapper_env import gymwrapper_env, same_step_vec
from envs.vec_gym import VecGymEnv

KEYS = ("observation", "reward", "done", "terminated", "truncated", "episode_reward")


def vec_gym_env(make_one, n: int, seed: int):
    base = VecGymEnv(same_step_vec(make_one, n))
    env = TransformedEnv(base, Compose(*env_transforms(base, atari=False)))
    env.set_seed(seed)
    return env


def random_action(env, g: torch.Generator) -> torch.Tensor:
    spec = env.action_spec
    if spec.domain == "discrete":
        return torch.nn.functional.one_hot(torch.randint(0, spec.shape[-1], spec.shape[:-1], generator=g),
                                           spec.shape[-1])
    return torch.rand(spec.shape, generator=g) * 2 - 1


@pytest.mark.parametrize("env_id, limit", [("CartPole-v1", 5), ("CartPole-v1", 500), ("InvertedPendulum-v5", 20)])
def test_same_transitions_as_gymwrapper(env_id, limit):
    """limit 5: every env is cut at the same step, so the reset after it is a full one; 500: ragged episodes."""
    def make_one():
        return gym.make(env_id, max_episode_steps=limit)

    old, new = gymwrapper_env(make_one, 4, 3), vec_gym_env(make_one, 4, 3)
    g = torch.Generator().manual_seed(1)
    td_old, td_new = old.reset(), new.reset()
    torch.testing.assert_close(td_old["observation"], td_new["observation"], rtol=0, atol=0)
    dones = 0
    for t in range(200):
        a = random_action(new, g)
        td_old["action"], td_new["action"] = a, a.clone()
        td_old, root_old = old.step_and_maybe_reset(td_old)
        td_new, root_new = new.step_and_maybe_reset(td_new)
        for k in KEYS:
            assert torch.equal(td_old["next", k], td_new["next", k]), (t, k)
        for k in ("observation", "done", "episode_reward"):
            assert torch.equal(root_old[k], root_new[k]), (t, k, "after the reset")
        dones += int(td_new["next", "done"].sum())
        td_old, td_new = root_old, root_new
    assert dones > 4  # episodes ended (and the reset envs were compared)


def test_specs_and_full_reset_after_forget():
    env = make_gym_env("CartPole-v1", num_envs=3, seed=0)
    check_env_specs(env)
    td = env.reset()
    for _ in range(40):  # until some env has ended
        td["action"] = torch.nn.functional.one_hot(torch.zeros(3, dtype=torch.long), 2)
        td, root = env.step_and_maybe_reset(td)
        if td["next", "done"].any():
            break
        td = root
    assert td["next", "done"].any()
    forget_last_step(env)  # a partial reset now restarts every env, as a resumed run's first reset must
    reset = td.empty()
    reset["_reset"] = torch.ones(3, 1, dtype=torch.bool)
    first = env.reset(reset)
    assert (first["episode_reward"] == 0).all() and not first["done"].any()


def test_atari_info_keys():
    env = make_gym_env("ALE/Pong-v5", num_envs=2, seed=0)
    check_env_specs(env)
    td = env.rollout(3, break_when_any_done=False)
    assert td["next", "life_lost"].shape == (2, 3, 1) and td["next", "life_lost"].dtype == torch.bool
    assert td["pixels"].shape == (2, 3, 4, 84, 84)
    assert "lives" not in td["next"].keys()  # only the info entries asked for


def test_refuses_next_step_autoreset():
    vec = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")] * 2)
    with pytest.raises(ValueError, match="SAME_STEP"):
        VecGymEnv(vec)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "InvertedPendulum-v5"])
def test_building_an_env_makes_the_random_draws_gymwrapper_made(env_id):
    """So every seed gives, bit for bit, the run it gave with GymWrapper (the seed-by-seed final returns of
    tests/recipes/test_final_returns.py)."""
    from torchrl.envs import GymWrapper

    torch.manual_seed(0)
    GymWrapper(same_step_vec(lambda: gym.make(env_id), 3), device="cpu")
    before = torch.rand(4)
    torch.manual_seed(0)
    make_gym_env(env_id, num_envs=3, seed=7)
    assert torch.equal(torch.rand(4), before)
