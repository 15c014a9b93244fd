"""modules/tensor_act gives the recipes' policies' deterministic and sampled actions without TensorDicts:
the same actions as the TensorDict call, and evaluations with the same returns."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor, QValueActor

from envs.gym_envs import find_transform, make_gym_env
from envs.obs_norm import RunningObsNorm
from modules.tensor_act import deterministic_act, sampling_act
from recipes import dqn, ppo
from recipes.common.collector_source import evaluate
from recipes.common.on_policy import make_eval_policy, make_networks


def ppo_actor(env_id, **kw):
    env = make_gym_env(env_id, num_envs=4, seed=0, train=False, **kw)
    torch.manual_seed(0)
    return env, make_networks(ppo.Config(env=env_id), env, critic=True)[0]


def dqn_actor(zero=False):
    env = make_gym_env("CartPole-v1", num_envs=4, seed=0, train=False)
    torch.manual_seed(0)
    actor = dqn.make_actor(dqn.Config(), env, 2)
    if zero:  # Q(s, ·) all equal: QValueModule's one-hot marks every tied action
        with torch.no_grad():
            for p in actor.parameters():
                p.zero_()
    return env, actor


@pytest.mark.parametrize("make", [
    lambda: ppo_actor("CartPole-v1"), lambda: ppo_actor("InvertedPendulum-v5"), lambda: ppo_actor("HalfCheetah-v5"),
    lambda: dqn_actor(), lambda: dqn_actor(zero=True)])
def test_actions_equal_the_tensordict_call(make):
    env, actor = make()
    act = deterministic_act(actor)
    assert act is not None
    dim = env.observation_spec["observation"].shape[-1]
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for scale in (0.1, 1.0, 10.0):
            obs = torch.randn(64, dim) * scale
            want = actor(TensorDict({"observation": obs}, batch_size=[64]))["action"]
            got = act(obs)
            assert got.dtype == want.dtype and torch.equal(got, want)


@pytest.mark.parametrize("which", ["ppo", "dqn", "pendulum"])
def test_evaluations_equal_the_tensordict_path(which):
    if which == "ppo":
        env, actor = ppo_actor("CartPole-v1")
    elif which == "dqn":
        env, actor = dqn_actor()
    else:
        env, actor = ppo_actor("InvertedPendulum-v5", obs_norm=True)
        find_transform(env, RunningObsNorm).stats.update(torch.randn(64, 4, dtype=torch.float64) * 0.1)
    fast = evaluate(actor, env, 4, seed=3)
    slow = evaluate(actor, env, 4, seed=3, on_tensors=False)
    assert fast == slow


def test_other_policies_are_called_with_tensordicts():
    env, actor = ppo_actor("CartPole-v1")
    assert deterministic_act(make_eval_policy(ppo.Config(eval_sample=True), actor)) is None  # samples: a function
    net = TensorDictModule(nn.Linear(4, 2), in_keys=["observation"], out_keys=["logits"])
    assert deterministic_act(net) is None
    hooked = ProbabilisticActor(TensorDictModule(nn.Linear(4, 2), in_keys=["observation"], out_keys=["logits"]),
                                in_keys=["logits"], distribution_class=torch.distributions.Categorical,
                                spec=env.action_spec, safe=True)  # projects onto the spec: a forward hook
    assert deterministic_act(hooked) is None
    other_key = QValueActor(nn.Linear(4, 2), in_keys=["pixels"], spec=env.action_spec)
    assert deterministic_act(other_key) is None
    no_deterministic_sample = ProbabilisticActor(  # TorchRL falls back to the mode for torch's Categorical
        TensorDictModule(nn.Linear(4, 2), in_keys=["observation"], out_keys=["logits"]), in_keys=["logits"],
        distribution_class=torch.distributions.Categorical, spec=env.action_spec)
    assert deterministic_act(no_deterministic_sample) is None


@pytest.mark.parametrize("env_id", ["CartPole-v1", "HalfCheetah-v5"])
def test_sampled_actions_and_draws_equal_the_tensordict_call(env_id):
    """sampling_act writes what the actor writes under RANDOM exploration, from the same draws of the global RNG."""
    env, actor = ppo_actor(env_id)
    act = sampling_act(actor)
    assert act is not None
    obs = torch.randn(64, env.observation_spec["observation"].shape[-1])
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        torch.manual_seed(1)
        want = actor(TensorDict({"observation": obs}, batch_size=[64]))
        after_want = torch.get_rng_state()
        torch.manual_seed(1)
        got = act(obs)
        assert torch.equal(torch.get_rng_state(), after_want)
    assert list(got) == [k for k in want.keys() if k != "observation"]
    for k, v in got.items():
        assert v.dtype == want[k].dtype and torch.equal(v, want[k]), k
    assert not torch.equal(got["action"], act(obs)["action"])  # a new draw each call


def test_policies_with_their_own_generator_or_without_log_prob_sample_with_tensordicts():
    env, actor = ppo_actor("CartPole-v1")
    module = TensorDictModule(nn.Linear(4, 2), in_keys=["observation"], out_keys=["logits"])
    no_log_prob = ProbabilisticActor(module, in_keys=["logits"], distribution_class=torch.distributions.Categorical,
                                     spec=env.action_spec)
    assert sampling_act(no_log_prob) is None
    actor.module[1]._generator = torch.Generator().manual_seed(0)
    assert sampling_act(actor) is None
