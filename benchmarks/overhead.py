"""Issue 14's overhead cuts, piece by piece, before and now, in one run:

* env step: gymnasium's own ``SyncVectorEnv.step``; TorchRL's ``GymWrapper`` (+ RewardSum), the env path before;
  ``envs/vec_gym.VecGymEnv`` (+ RewardSum), what ``make_gym_env`` builds now; the Collector with the PPO
  policy on top of each; and the recipes' ``CollectorSource``, which runs the Collector's loop on tensors
  (``envs.gym_envs.tensor_transition``);
* policy call: the PPO recipe's ProbabilisticActor on one batch of observations, sampling: called on a
  TensorDict with ``torch.distributions`` argument checks on (before) and off (``configure_process``), and
  its tensor form's ``sample`` on the tensors (modules/tensor_form.py; now: what CollectorSource's fast path
  calls);
* PPO gradient step (loss, backward, gradient clip, Adam) on the recipe's minibatches: TorchRL's ``ClipPPOLoss``
  (before) and ``modules/pg_losses.LeanClipPPOLoss``, its networks called through the TensorDict modules and on
  the minibatch's tensors (now);
* DQN gradient step (discrete envs: loss, backward, Adam) on 64-transition minibatches: TorchRL's ``DQNLoss``
  (before) and ``modules/dqn_loss.LeanDQNLoss`` (now);
* evaluation: one ``collector_source.evaluate`` of 10 episodes with the PPO policy, acting deterministically,
  through TorchRL env steps and the TensorDict policy call (before), and through ``envs.gym_envs.tensor_step``
  with the policy acting through its tensor form (``act``, now); both play the same episodes
  (evaluation k is seeded by k), so ms per evaluation compare like ms per step.

    python -m benchmarks.overhead                         # CartPole-v1, 8 envs, 5 interleaved rounds
    python -m benchmarks.overhead --env HalfCheetah-v5 --num-envs 64

Every env case steps the same envs with the same actions (a balancing heuristic on CartPole, so that episodes
run long as in training; random actions elsewhere). The cases take turns, round after round, so that a busy
machine slows all of them alike; tables give the median [min-max] over rounds in milliseconds.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import OneHotCategorical
from torchrl.objectives import HardUpdate

from benchmarks.common import (command_line, default_out, fmt_range, loadavg, log, median, slug, source_state,
                               write_results)
from envs.gym_envs import gym_id, make_gym_env, vector_env
from envs.gymwrapper_env import gymwrapper_env, same_step_vec
from modules.policies import probabilistic_actor
from modules.tensor_form import tensor_form
from recipes import dqn, ppo
from recipes.common.collector_source import CollectorSource, evaluate, evaluation_why_not
from recipes.common.config import configure_process
from recipes.common.learning import gradient_step
from recipes.common.on_policy import make_networks, make_optimizer

FILES = ("envs/vec_gym.py", "envs/gym_envs.py", "envs/torchrl_private.py", "modules/pg_losses.py",
         "modules/dqn_loss.py", "modules/tensor_form.py", "modules/policies.py", "recipes/common/config.py",
         "recipes/common/collector_source.py", "recipes/common/fast_path.py", "benchmarks/overhead.py",
         "envs/gymwrapper_env.py")


def heuristic_actions(space, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if isinstance(space, gym.spaces.Discrete) and obs.shape[-1] == 4:  # CartPole: push towards the falling side
        return (obs[:, 2] + 0.5 * obs[:, 3] > 0).astype(np.int64)
    if isinstance(space, gym.spaces.Discrete):
        return rng.integers(0, space.n, size=obs.shape[0])
    return rng.uniform(space.low, space.high, size=(obs.shape[0],) + space.shape).astype(np.float32)


def ms_per_call(fn, calls: int) -> float:
    t = time.perf_counter()
    for i in range(calls):
        fn(i)
    return (time.perf_counter() - t) / calls * 1e3


# --- the pieces ------------------------------------------------------------------------------------------
def gymnasium_step(env_id: str, n: int, seed: int):
    vec = same_step_vec(lambda: gym.make(gym_id(env_id)), n)
    rng, space = np.random.default_rng(seed), vec.single_action_space
    state = {"obs": vec.reset(seed=seed)[0]}

    def step(_):
        state["obs"] = vec.step(heuristic_actions(space, state["obs"], rng))[0]
    return step


def torchrl_step(env, env_id: str, seed: int):
    """One ``step_and_maybe_reset``, as the Collector calls it."""
    space, rng = gym.make(gym_id(env_id)).action_space, np.random.default_rng(seed)
    state = {"td": env.reset()}

    def step(_):
        a = torch.as_tensor(heuristic_actions(space, state["td"]["observation"].numpy(), rng))
        state["td"]["action"] = torch.nn.functional.one_hot(a, space.n) if hasattr(space, "n") else a
        state["td"] = env.step_and_maybe_reset(state["td"])[1]
    return step


def collector_step(env, actor):
    """One batched env step of a Collector acting with the PPO recipe's policy (64 steps per batch)."""
    collector = Collector(env, actor, frames_per_batch=env.batch_size[0] * 64, total_frames=-1,
                          auto_register_policy_transforms=False)
    it = iter(collector)
    next(it)  # the first batch builds the collector's buffers

    def step(i):
        if i % 64 == 0:
            next(it)
    return step


def source_step(env, actor):
    """The same through the recipes' CollectorSource on its fast path (the loop on tensors)."""
    source = CollectorSource(env, actor, frames_per_batch=env.batch_size[0] * 64, seed=0)
    why_not = source.fast_path_why_not()
    assert why_not is None, why_not
    source.use_fast_path(True)
    source.next()

    def step(i):
        if i % 64 == 0:
            source.next()
    return step


def policy_call(actor, obs, validate: bool, tensors: bool = False):
    td = obs.select("observation")
    if tensors:  # what CollectorSource's fast path calls: the policy's tensor form
        act, x = tensor_form(actor).sample, td["observation"]

        def call_on_tensors(_):
            torch.distributions.Distribution.set_default_validate_args(validate)
            with torch.no_grad():
                act(x)
        return call_on_tensors

    def call(_):
        torch.distributions.Distribution.set_default_validate_args(validate)
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            actor(td.clone())
        torch.distributions.Distribution.set_default_validate_args(False)
    return call


def ppo_gradient_step(cfg: ppo.Config, env, impl: str, minibatches: list, tensors: bool = True):
    torch.manual_seed(0)
    actor, critic = make_networks(cfg, env, critic=True)
    loss = ppo.make_loss(ppo.Config(env=cfg.env, loss_impl=impl), actor, critic)
    if impl == "lean":  # tensors=False: LeanClipPPOLoss calling π_θ and V_w through the TensorDict modules
        loss.use_fast_path(tensors)
    optim = make_optimizer(cfg, loss, actor, critic)
    params = [p for group in optim.param_groups for p in group["params"]]

    def step(i):
        losses = loss(minibatches[i % len(minibatches)])
        gradient_step(optim, sum(v for k, v in losses.items() if k.startswith("loss_")), params, cfg.max_grad_norm)
    return step


def ppo_minibatches(cfg: ppo.Config, env, actor) -> list:
    """The recipe's minibatches of one collected batch, A_t estimated, every key kept (update_on_batch indexes
    only a LeanClipPPOLoss's minibatch_keys; the gradient-step rows time the loss, not the index)."""
    loss = ppo.make_loss(cfg, actor, make_networks(cfg, env, critic=True)[1])
    collector = Collector(env, actor, frames_per_batch=cfg.frames_per_batch, total_frames=-1,
                          auto_register_policy_transforms=False)
    data = next(iter(collector))
    with torch.no_grad():
        loss.value_estimator(data)
    flat = data.reshape(-1)
    return [flat[torch.randperm(flat.shape[0])[:cfg.minibatch_size or flat.shape[0]]] for _ in range(32)]


def dqn_gradient_step(env_id: str, env, impl: str, minibatches: list):
    cfg = dqn.Config(env=env_id, loss_impl=impl)
    torch.manual_seed(0)
    actor = dqn.make_actor(cfg, env, int(env.action_spec.space.n))
    loss = dqn.make_loss(cfg, actor)
    loss.make_value_estimator(gamma=cfg.gamma)
    HardUpdate(loss, value_network_update_interval=cfg.target_update_every - 1)
    optim = dqn.make_optimizer(cfg, loss.parameters())
    params = list(loss.parameters())

    def step(i):
        gradient_step(optim, loss(minibatches[i % len(minibatches)])["loss"], params, cfg.max_grad_norm)
    return step


def dqn_minibatches(env) -> list:
    """32 minibatches of 64 transitions collected with random actions (what DQNLoss reads from the replay)."""
    collector = Collector(env, None, frames_per_batch=2048, total_frames=-1, auto_register_policy_transforms=False)
    flat = next(iter(collector)).reshape(-1)
    return [flat[torch.randperm(flat.shape[0])[:64]].clone() for _ in range(32)]


class Balancing(nn.Module):
    """The PPO recipe's π network with the balancing heuristic's push added to its logits: the network's cost
    stays in, and episodes run as long as a trained policy's (an untrained one drops the pole in ~20 steps)."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        push = (obs[:, 2] + 0.5 * obs[:, 3] > 0).long()
        return self.net(obs) + 1e3 * nn.functional.one_hot(push, 2)


def evaluation(env, actor, tensors: bool):
    """One evaluation of env's episodes (seeded by the call's index): through tensor_step with the policy's tensor
    form, or (tensors=False) TorchRL's env steps and the TensorDict policy call. On CartPole the policy is the
    recipe's, built as the recipe builds it, its network wrapped in ``Balancing``."""
    space = vector_env(env).single_action_space
    if isinstance(space, gym.spaces.Discrete) and env.observation_spec["observation"].shape[-1] == 4:
        actor = probabilistic_actor(env, Balancing(tensor_form(actor).net), "observation", ["logits"],
                                    OneHotCategorical)
    assert not tensors or evaluation_why_not(actor, env) is None, "the policy would not act on tensors"

    def call(i):
        evaluate(actor, env, env.batch_size[0], seed=i, fast=tensors)
    return call


# --- the run -----------------------------------------------------------------------------------------------
def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="CartPole-v1", help="gymnasium id (default CartPole-v1)")
    p.add_argument("--num-envs", type=int, default=8, help="envs stepped as one batch (default 8, the PPO recipe's "
                   "on CartPole; its MuJoCo preset has 64)")
    p.add_argument("--calls", type=int, default=1000, help="calls per case and round (default 1000)")
    p.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    p.add_argument("--out", default=None, help="where the raw numbers go (default docs/results/overhead_<env>.json, "
                   "e.g. overhead_cartpole.json)")
    args = p.parse_args(argv)
    for name, value in (("--num-envs", args.num_envs), ("--calls", args.calls), ("--rounds", args.rounds)):
        if value < 1:
            p.error(f"{name} must be ≥ 1, got {value}")
    configure_process()
    n, calls, env_id = args.num_envs, args.calls, args.env
    cfg = ppo.Config(env=env_id, num_envs=n)
    before_env = gymwrapper_env(lambda: gym.make(gym_id(env_id)), n, 0)
    now_env = make_gym_env(env_id, num_envs=n, seed=0)
    torch.manual_seed(0)
    actor, _ = make_networks(cfg, now_env, critic=True)
    minibatches = ppo_minibatches(cfg, make_gym_env(env_id, num_envs=n, seed=1), actor)
    obs = now_env.reset()
    discrete = not hasattr(now_env.action_spec.space, "low")
    groups = {
        "env step": {
            "gymnasium SyncVectorEnv.step": gymnasium_step(env_id, n, 0),
            "before: GymWrapper + transforms": torchrl_step(before_env, env_id, 0),
            "now: VecGymEnv + transforms (make_gym_env)": torchrl_step(now_env, env_id, 0),
            "before: Collector + PPO policy over GymWrapper": collector_step(before_env, actor),
            "(the Collector's own loop + PPO policy over VecGymEnv)": collector_step(now_env, actor),
            "now: CollectorSource's loop on tensors + PPO policy (VecGymEnv)": source_step(
                make_gym_env(env_id, num_envs=n, seed=0), actor),
        },
        "policy call (sampling)": {
            "before: TensorDict call, argument checks on": policy_call(actor, obs, True),
            "(TensorDict call, argument checks off)": policy_call(actor, obs, False),
            "now: the tensor form's sample, argument checks off": policy_call(actor, obs, False, tensors=True),
        },
        f"PPO gradient step ({minibatches[0].numel()}-frame minibatch)": {
            "before: ClipPPOLoss": ppo_gradient_step(cfg, now_env, "torchrl", minibatches),
            "(LeanClipPPOLoss, networks called through the TensorDict modules)": ppo_gradient_step(
                cfg, now_env, "lean", minibatches, tensors=False),
            "now: LeanClipPPOLoss, networks called on tensors": ppo_gradient_step(cfg, now_env, "lean", minibatches),
        },
    }
    eval_env = lambda: make_gym_env(env_id, num_envs=10, seed=3, train=False)  # noqa: E731
    evals = {"before: TorchRL env steps": evaluation(eval_env(), actor, False),
             "now: tensor_step + the tensor form's act": evaluation(eval_env(), actor, True)}
    groups["evaluation (10 episodes, ms per evaluation)"] = evals
    if discrete:
        replay = dqn_minibatches(make_gym_env(env_id, num_envs=n, seed=2))
        groups["DQN gradient step (64-transition minibatch)"] = {
            "before: DQNLoss": dqn_gradient_step(env_id, now_env, "torchrl", replay),
            "now: LeanDQNLoss": dqn_gradient_step(env_id, now_env, "lean", replay),
        }
    ms = {g: {k: [] for k in cases} for g, cases in groups.items()}
    loads = [loadavg()]
    for r in range(args.rounds):
        for g, cases in groups.items():
            for name, fn in cases.items():
                ms[g][name].append(ms_per_call(fn, max(1, calls // 100) if g.startswith("evaluation")
                                          else calls // 2 if "gradient" in g else calls))
        loads.append(loadavg())
        log(f"round {r + 1}/{args.rounds} done, load {loads[-1]}")
    print(f"{env_id}, {n} envs, {args.rounds} interleaved rounds; load {loads[0]} → {loads[-1]}")
    for g, cases in ms.items():
        first = median(next(iter(cases.values())))
        print(f"\n| {g} | ms per call | × first row |\n|---|---|---|")
        for name, v in cases.items():
            print(f"| {name} | {fmt_range(v, '.3f')} | {median(v) / first:.2f}× |")
        befores, nows = [k for k in cases if k.startswith("before")], [k for k in cases if k.startswith("now")]
        for b, now in zip(befores, nows):  # (the cases are listed in before/now pairs)
            print(f"{now} / {b}: {median(cases[now]) / median(cases[b]):.2f}×")
        names = list(cases)
        for prev, now in zip(names, names[1:]):  # a "(...)" row just before a "now" row: that step alone
            if prev.startswith("(") and now.startswith("now"):
                print(f"{now} / {prev}: {median(cases[now]) / median(cases[prev]):.2f}×")
    out = dict(env=env_id, num_envs=n, calls=calls, rounds=args.rounds, ms=ms, load=loads, source=source_state(FILES))
    path = Path(args.out) if args.out else default_out(f"overhead_{slug(env_id)}.json")
    write_results(path, out, command_line("benchmarks.overhead", argv))
    return out


if __name__ == "__main__":
    main()
