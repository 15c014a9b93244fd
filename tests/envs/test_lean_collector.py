"""The Collector's loop on plain tensors (CollectorSource's fast path: envs.gym_envs.tensor_transition and the
policy's tensor form) gives
the batches of TorchRL's own loop: the same keys, values, dtypes and names, the same carrier and trajectory ids,
the same observation statistics, the same random draws of the policy, and checkpoints that either loop resumes."""

import pytest
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.envs import StepCounter
from torchrl.modules import EGreedyModule

from envs.gym_envs import find_transform, make_gym_env, tensor_transition
from envs.obs_norm import RunningObsNorm
from envs.torchrl_private import carried_step
from recipes import dqn, ppo
from modules.policies import epsilon_greedy
from recipes.common.collector_source import CollectorSource
from recipes.common.on_policy import make_networks


def ppo_cartpole(num_envs):
    env = make_gym_env("CartPole-v1", num_envs=num_envs, seed=1)
    torch.manual_seed(0)
    return env, make_networks(ppo.Config(), env, critic=True)[0]


def dqn_cartpole(num_envs):
    env = make_gym_env("CartPole-v1", num_envs=num_envs, seed=2)
    torch.manual_seed(0)
    actor = dqn.make_actor(dqn.Config(), env, 2)
    explore = EGreedyModule(env.action_spec, eps_init=0.5, eps_end=0.5)  # the policy draws every step
    return env, epsilon_greedy(actor, explore)  # as recipes/dqn.py's behaviour policy


def pendulum_obs_norm(num_envs):
    """Live observation statistics, float64 observations, actions beyond the bounds (ClipAction), short episodes."""
    env = make_gym_env("InvertedPendulum-v5", num_envs=num_envs, seed=3, obs_norm=True)
    torch.manual_seed(0)
    actor = make_networks(ppo.Config(env="InvertedPendulum-v5"), env, critic=True)[0]
    with torch.no_grad():
        for p in actor.parameters():
            p.mul_(30.0)
    return env, actor


def collector_source(env, policy, *, frames_per_batch, fast, seed=7):
    """A CollectorSource on the path a run's --fast-path auto (fast=True) or off (False) gives it."""
    source = CollectorSource(env, policy, frames_per_batch=frames_per_batch, seed=seed)
    if fast:
        assert source.fast_path_why_not() is None
    source.use_fast_path(fast)
    return source


def sources(make, num_envs, batches, frames_per_batch):
    """Both loops from the same start; their batches, and the sources (for their state)."""
    out = {}
    for fast in (True, False):
        env, policy = make(num_envs)
        torch.manual_seed(5)
        source = collector_source(env, policy, frames_per_batch=frames_per_batch, fast=fast)
        out[fast] = ([source.next() for _ in range(batches)], source, torch.get_rng_state())
    return out


def assert_same(a, b):
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    assert a.batch_size == b.batch_size and a.names == b.names
    for key in a.keys(True, True):
        x, y = a.get(key), b.get(key)
        assert x.dtype == y.dtype and torch.equal(x, y), key


@pytest.mark.parametrize("make,num_envs,frames_per_batch", [
    (ppo_cartpole, 8, 256),
    (dqn_cartpole, 8, 64),
    (dqn_cartpole, 1, 100),  # one env: every episode end resets every env (gymnasium resets again)
    (pendulum_obs_norm, 4, 128),
])
def test_batches_carrier_and_state_equal_the_collectors_own_loop(make, num_envs, frames_per_batch):
    out = sources(make, num_envs, 6, frames_per_batch)
    (fast, src_fast, rng_fast), (slow, src_slow, rng_slow) = out[True], out[False]
    ended = torch.cat([b["next", "done"].flatten() for b in slow])
    assert ended.sum() >= 2  # episodes end (and restart) inside the compared batches
    for a, b in zip(fast, slow):
        assert_same(a, b)
    assert torch.equal(rng_fast, rng_slow)  # the policy drew the same random numbers
    assert src_fast.episode_returns(fast[-1]) == src_slow.episode_returns(slow[-1])
    assert_same(carried_step(src_fast.collector), carried_step(src_slow.collector))  # what a checkpoint holds
    state_fast, state_slow = src_fast.state_dict(), src_slow.state_dict()
    assert state_fast["frames"] == state_slow["frames"]
    assert state_fast["collector"]["frames"] == state_slow["collector"]["frames"]
    assert state_fast["collector"]["iter"] == state_slow["collector"]["iter"]
    assert torch.equal(state_fast["collector"]["traj_pool"]["traj_id"], state_slow["collector"]["traj_pool"]["traj_id"])
    norm_fast, norm_slow = find_transform(src_fast.env, RunningObsNorm), find_transform(src_slow.env, RunningObsNorm)
    if norm_slow is not None:
        for k, v in norm_slow.state_dict().items():
            assert torch.equal(norm_fast.state_dict()[k], v), k


def test_a_checkpoint_resumes_on_either_loop():
    """Saved by one loop, loaded into a fresh source of the other: the batches go on as the saving run's do."""
    reference, resumed = {}, {}
    for fast in (True, False):
        env, policy = ppo_cartpole(4)
        torch.manual_seed(5)
        source = collector_source(env, policy, frames_per_batch=64, fast=fast)
        source.next()
        state, rng = source.state_dict(), torch.get_rng_state()
        reference[fast] = [source.next() for _ in range(3)]
        env2, policy2 = ppo_cartpole(4)
        other = collector_source(env2, policy2, frames_per_batch=64, fast=not fast)
        other.load_state_dict(state)
        torch.set_rng_state(rng)
        resumed[fast] = [other.next() for _ in range(3)]
    for fast in (True, False):
        for a, b in zip(reference[fast], resumed[fast]):
            assert_same(a, b)


def test_envs_and_policies_it_does_not_know_keep_the_collectors_loop():
    """Each reason is one sentence, and a source that is not told to run fast runs the Collector's own loop."""
    assert tensor_transition(make_gym_env("ALE/Pong-v5", num_envs=1, seed=0)) is None  # frame stacks, lives
    env = make_gym_env("CartPole-v1", num_envs=2, seed=0)
    env.append_transform(StepCounter())
    assert tensor_transition(env) is None
    _, actor = ppo_cartpole(2)
    assert "StepCounter" in CollectorSource(env, actor, frames_per_batch=4, seed=0).fast_path_why_not()
    env, actor = ppo_cartpole(2)
    assert CollectorSource(env, actor, frames_per_batch=4, seed=0).fast_path_why_not() is None
    # a user's policy that reads the running return too declares no form: TorchRL's loop, which gives it that key
    reads_more = TensorDictSequential(actor, TensorDictModule(lambda a, g: a, in_keys=["action", "episode_reward"],
                                                              out_keys=["action"]))
    source = CollectorSource(env, reads_more, frames_per_batch=4, seed=0)
    assert "declares no tensor form" in source.fast_path_why_not()
    assert source.next().numel() == 4  # (undecided: the Collector's own loop)
