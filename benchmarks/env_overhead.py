"""What one batched env step costs, piece by piece: gymnasium alone, TorchRL's GymWrapper (the env path before
issue 14), ``envs/vec_gym.VecGymEnv`` (the env path now), and the Collector with the PPO policy on top.

    python -m benchmarks.env_overhead                         # CartPole-v1, 8 envs, 5 interleaved rounds
    python -m benchmarks.env_overhead --env HalfCheetah-v5 --num-envs 64

Every case steps the same envs with the same actions (a balancing heuristic on CartPole, so episodes run long as
in training; random actions elsewhere) and the cases take turns, round after round, so a busy machine slows all of
them alike; the table gives the median [min-max] over rounds of milliseconds per batched step and the ratio to
gymnasium's own step.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torchrl.collectors import Collector
from torchrl.envs import Compose, GymWrapper, RewardSum, TransformedEnv

from benchmarks.common import fmt_range, loadavg, log, median, source_state, write_results
from envs.gym_envs import gym_id, make_gym_env
from envs.vec_gym import VecGymEnv

FILES = ("envs/vec_gym.py", "envs/gym_envs.py", "benchmarks/env_overhead.py")


def same_step_vec(make_one, num_envs: int) -> gym.vector.SyncVectorEnv:
    return gym.vector.SyncVectorEnv([make_one] * num_envs, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def gymwrapper_env(make_one, num_envs: int, seed: int):
    """The env path before issue 14: TorchRL's GymWrapper over the same SAME_STEP vector env, with RewardSum."""
    env = GymWrapper(same_step_vec(make_one, num_envs), device="cpu")  # comes as a TransformedEnv (TorchRL's VecGymEnvTransform)
    env = env.append_transform(Compose(RewardSum(in_keys=["reward"], out_keys=["episode_reward"])))
    env.set_seed(seed)
    return env


def _actions(space, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if isinstance(space, gym.spaces.Discrete) and obs.shape[-1] == 4:  # CartPole: push towards the falling side
        return (obs[:, 2] + 0.5 * obs[:, 3] > 0).astype(np.int64)
    if isinstance(space, gym.spaces.Discrete):
        return rng.integers(0, space.n, size=obs.shape[0])
    return rng.uniform(space.low, space.high, size=(obs.shape[0],) + space.shape).astype(np.float32)


def _as_tensor_action(space, a: np.ndarray) -> torch.Tensor:
    a = torch.as_tensor(a)
    return torch.nn.functional.one_hot(a, space.n) if isinstance(space, gym.spaces.Discrete) else a


def time_raw(env_id: str, n: int, steps: int, seed: int) -> float:
    vec = same_step_vec(lambda: gym.make(gym_id(env_id)), n)
    rng, space = np.random.default_rng(seed), vec.single_action_space
    obs, _ = vec.reset(seed=seed)
    t = time.perf_counter()
    for _ in range(steps):
        obs, *_ = vec.step(_actions(space, obs, rng))
    return (time.perf_counter() - t) / steps * 1e3


def time_torchrl(env, steps: int, seed: int) -> float:
    """ms per ``step_and_maybe_reset`` of a TorchRL env, as the Collector calls it."""
    space = gym.make(gym_id(_env_id)).action_space
    rng = np.random.default_rng(seed)
    td = env.reset()
    t = time.perf_counter()
    for _ in range(steps):
        td["action"] = _as_tensor_action(space, _actions(space, td["observation"].numpy(), rng))
        _, td = env.step_and_maybe_reset(td)
    return (time.perf_counter() - t) / steps * 1e3


def time_collector(env, steps: int) -> float:
    """ms per batched step of a Collector acting with the PPO recipe's default policy."""
    from recipes import ppo
    from recipes.common.on_policy import make_networks

    actor, _ = make_networks(ppo.Config(env=_env_id), env, critic=True)
    n = env.batch_size[0]
    collector = Collector(env, actor, frames_per_batch=n * 64, total_frames=-1, auto_register_policy_transforms=False)
    it = iter(collector)
    next(it)  # the first batch builds the collector's buffers
    batches = max(1, steps // 64)
    t = time.perf_counter()
    for _ in range(batches):
        next(it)
    out = (time.perf_counter() - t) / (batches * 64) * 1e3
    collector.shutdown()
    return out


_env_id = "CartPole-v1"


def main(argv=None) -> None:
    global _env_id
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="CartPole-v1", help="gymnasium id (default CartPole-v1)")
    p.add_argument("--num-envs", type=int, default=8, help="envs stepped as one batch (default 8, the recipes')")
    p.add_argument("--steps", type=int, default=2000, help="batched steps per case and round (default 2000)")
    p.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    p.add_argument("--out", default="benchmarks/out/env_overhead.json", help="where the raw numbers go")
    args = p.parse_args(argv)
    for name, value in (("--num-envs", args.num_envs), ("--steps", args.steps), ("--rounds", args.rounds)):
        if value < 1:
            p.error(f"{name} must be ≥ 1, got {value}")
    torch.set_num_threads(1)
    _env_id = args.env
    n, steps = args.num_envs, args.steps
    before = gymwrapper_env(lambda: gym.make(gym_id(args.env)), n, 0)
    after = make_gym_env(args.env, num_envs=n, seed=0)
    cases = {
        "gymnasium SyncVectorEnv.step": lambda r: time_raw(args.env, n, steps, r),
        "before: GymWrapper + RewardSum": lambda r: time_torchrl(before, steps, r),
        "now: VecGymEnv + RewardSum (make_gym_env)": lambda r: time_torchrl(after, steps, r),
        "VecGymEnv alone (no TransformedEnv)": lambda r: time_torchrl(after.base_env, steps, r),
        "before: Collector + PPO policy": lambda r: time_collector(before, steps),
        "now: Collector + PPO policy": lambda r: time_collector(after, steps),
    }
    ms = {k: [] for k in cases}
    loads = [loadavg()]
    for r in range(args.rounds):
        for name, fn in cases.items():
            ms[name].append(fn(r))
        log(f"round {r + 1}/{args.rounds}: " + ", ".join(f"{v[-1]:.3f}" for v in ms.values()))
        loads.append(loadavg())
    raw = median(ms["gymnasium SyncVectorEnv.step"])
    print(f"{args.env}, {n} envs, {steps} batched steps × {args.rounds} rounds; load {loads[0]} → {loads[-1]}")
    print("| Case | ms per batched step | × gymnasium's step |\n|---|---|---|")
    for name, v in ms.items():
        print(f"| {name} | {fmt_range(v, '.3f')} | {median(v) / raw:.1f}× |")
    for a, b in (("before: GymWrapper + RewardSum", "now: VecGymEnv + RewardSum (make_gym_env)"),
                 ("before: Collector + PPO policy", "now: Collector + PPO policy")):
        print(f"{b.split(':')[1].strip()} / {a.split(':')[1].strip()}: {median(ms[b]) / median(ms[a]):.2f}×")
    write_results(Path(args.out), dict(env=args.env, num_envs=n, steps=steps, rounds=args.rounds, ms=ms, load=loads,
                                 source=source_state(FILES)))


if __name__ == "__main__":
    main()
