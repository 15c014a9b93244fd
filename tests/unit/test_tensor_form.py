"""The tensor forms the recipes' networks declare (modules/tensor_form.py, built in modules/policies.py) give
the same actions, draws and values as the TorchRL modules' TensorDict calls, and evaluations the same returns."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import OneHotCategorical, ProbabilisticActor, QValueActor

from envs.gym_envs import find_transform, make_gym_env
from envs.obs_norm import RunningObsNorm
from modules.policies import sampling_policy
from modules.tensor_form import PolicyForm, tensor_form
from recipes import dqn, ppo
from recipes.common.collector_source import evaluate, evaluation_why_not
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
    act = tensor_form(actor).act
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
    assert evaluation_why_not(actor, env) is None
    slow = evaluate(actor, env, 4, seed=3, fast=False)
    assert fast == slow


def test_policies_without_a_form_take_torchrls_path():
    """A TorchRL module a user builds declares nothing: the evaluation says so and calls it with TensorDicts."""
    env, actor = ppo_actor("CartPole-v1")
    assert tensor_form(make_eval_policy(ppo.Config(eval_sample=True), actor)) is not None  # (the recipe's own)
    net = TensorDictModule(nn.Linear(4, 2), in_keys=["observation"], out_keys=["logits"])
    user = ProbabilisticActor(net, in_keys=["logits"], distribution_class=OneHotCategorical,
                              spec=env.action_spec, safe=True)
    assert tensor_form(user) is None
    assert "declares no tensor form" in evaluation_why_not(user, env)
    assert evaluate(user, env, 4, seed=3) == evaluate(user, env, 4, seed=3, fast=False)
    other_key = QValueActor(nn.Linear(4, 2), in_keys=["pixels"], spec=env.action_spec)
    assert tensor_form(other_key) is None


def test_a_sampling_evaluation_policy_draws_what_the_tensordict_call_draws():
    env, actor = ppo_actor("CartPole-v1")
    policy = sampling_policy(actor)
    obs = torch.randn(64, 4)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        torch.manual_seed(5)
        want = policy(TensorDict({"observation": obs}, batch_size=[64]))["action"]
        torch.manual_seed(5)
        got = tensor_form(policy).act(obs)
    assert torch.equal(got, want)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "HalfCheetah-v5"])
def test_sampled_actions_and_draws_equal_the_tensordict_call(env_id):
    """PolicyForm.sample writes what the actor writes under RANDOM exploration, from the same draws of the global
    RNG."""
    env, actor = ppo_actor(env_id)
    assert isinstance(tensor_form(actor), PolicyForm)
    act = tensor_form(actor).sample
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


def test_forms_survive_a_deep_copy_and_follow_the_copys_weights():
    """A loss or a Ray actor holds copies of the networks: the copy's form calls the copy's network."""
    import copy

    _, actor = ppo_actor("CartPole-v1")
    twin = copy.deepcopy(actor)
    with torch.no_grad():
        for p in twin.parameters():
            p.add_(1.0)
    obs = torch.randn(8, 4)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        want = twin(TensorDict({"observation": obs}, batch_size=[8]))["logits"]
    assert torch.equal(tensor_form(twin).params(obs)[0], want)
    assert not torch.equal(tensor_form(actor).params(obs)[0], want)


def test_the_shared_torso_form_is_torso_then_head():
    env = make_gym_env("CartPole-v1", num_envs=2, seed=0)
    torch.manual_seed(0)
    actor, critic = make_networks(ppo.Config(shared=True), env, critic=True)
    obs = torch.randn(16, 4)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = critic(actor(TensorDict({"observation": obs}, batch_size=[16])))
        assert torch.equal(tensor_form(actor).params(obs)[0], td["logits"])
        assert torch.equal(tensor_form(critic)(obs), td["state_value"])
        assert torch.equal(tensor_form(actor).act(obs), td["action"])
