"""Evaluation on plain tensors (envs.gym_envs.tensor_step and the policy's tensor form) gives the returns of
TorchRL's env steps and TensorDict calls: the same episodes, the same random draws of the policy, the same float32
sums."""

import pytest
import torch
from torchrl.envs import StepCounter

from envs.gym_envs import find_transform, make_gym_env, tensor_step
from envs.obs_norm import RunningObsNorm
from recipes import dqn, ppo
from modules.tensor_form import ActForm, attach, tensor_form
from recipes.common.collector_source import evaluate, evaluation_why_not
from recipes.common.on_policy import make_eval_policy, make_networks


def both_paths(policy, env, episodes, seed):
    """The returns of both paths, after checking that they saw the same observations and took the same actions
    (the fast path through the policy's form, the other through its TensorDict call)."""
    assert evaluation_why_not(policy, env) is None  # else both would run TorchRL's path
    seen = {True: [], False: []}
    form = tensor_form(policy)

    def recorded(td):
        out = policy(td)
        seen[False].append((td["observation"].clone(), out["action"].clone()))
        return out

    def recorded_form(obs):
        action = form.act(obs)
        seen[True].append((obs.clone(), action.clone()))
        return action

    recording = attach(recorded, ActForm(recorded_form))
    fast = evaluate(recording, env, episodes, seed=seed)
    slow = evaluate(recording, env, episodes, seed=seed, fast=False)  # TorchRL's path
    assert len(seen[True]) == len(seen[False]) > 1
    for (o1, a1), (o2, a2) in zip(seen[True], seen[False]):
        assert torch.equal(o1, o2) and torch.equal(a1, a2)
    return fast, slow


@pytest.mark.parametrize("eval_sample", [False, True])
def test_ppo_evaluation_on_tensors_equals_the_tensordict_path(eval_sample):
    cfg = ppo.Config(eval_sample=eval_sample)
    env = make_gym_env("CartPole-v1", num_envs=6, seed=1, train=False)
    torch.manual_seed(0)
    actor, _ = make_networks(cfg, env, critic=True)
    fast, slow = both_paths(make_eval_policy(cfg, actor), env, 6, 11)
    assert fast == slow and len(set(fast)) > 1  # sampled actions: the same draws on both paths


def test_dqn_epsilon_greedy_evaluation_on_tensors_equals_the_tensordict_path():
    cfg = dqn.Config(eval_epsilon=0.3)
    env = make_gym_env("CartPole-v1", num_envs=5, seed=2, train=False)
    torch.manual_seed(0)
    actor = dqn.make_actor(cfg, env, 2)
    fast, slow = both_paths(dqn.make_eval_policy(cfg, actor, env), env, 5, 3)
    assert fast == slow


def test_continuous_evaluation_with_frozen_obs_norm_and_clipped_actions():
    cfg = ppo.Config(env="InvertedPendulum-v5")
    env = make_gym_env("InvertedPendulum-v5", num_envs=4, seed=3, train=False, obs_norm=True)
    norm = find_transform(env, RunningObsNorm)
    norm.stats.update(torch.randn(64, 4, dtype=torch.float64) * 0.1)  # statistics that change the observations
    torch.manual_seed(0)
    actor, _ = make_networks(cfg, env, critic=True)
    with torch.no_grad():
        for p in actor.parameters():
            p.mul_(30.0)  # actions beyond the bounds, so ClipAction matters
    fast, slow = both_paths(actor, env, 4, 5)
    assert fast == slow


def test_envs_with_other_transforms_or_info_keep_the_tensordict_path():
    assert tensor_step(make_gym_env("ALE/Pong-v5", num_envs=1, seed=0, train=False)) is None
    assert tensor_step(make_gym_env("CartPole-v1", num_envs=2, seed=0, train=True, obs_norm=True)) is None  # live
    env = make_gym_env("CartPole-v1", num_envs=2, seed=0, train=False)
    env.append_transform(StepCounter())  # one it does not know
    assert tensor_step(env) is None
