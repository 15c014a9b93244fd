"""PPO on CartPole-v1 and HalfCheetah-v5: our TorchRL recipe (recipes/ppo.py) against a plain PyTorch + gymnasium
PPO loop with the same hyperparameters.

    .venv/bin/python -m benchmarks.ppo_speed                    # CartPole 3 seeds; HalfCheetah 1 seed × 100k
    .venv/bin/python -m benchmarks.ppo_speed --envs cartpole --seeds 5            # CartPole only, 5 seeds
    .venv/bin/python -m benchmarks.ppo_speed --envs halfcheetah --halfcheetah-frames 200192   # (not 200000: --help)
    .venv/bin/python -m benchmarks.ppo_speed --quick             # smoke check, 2 batches per run

Sides, each run once per seed, one after the other (interleaved, the order rotating with the seed, so a change in
the machine's load hits both alike):

* ours: ``recipes.ppo.train(ppo.Config(...))``: a TorchRL ``Collector`` (its loop on tensors,
  ``CollectorSource``) over a ``VecGymEnv``'d gymnasium
  ``SyncVectorEnv`` (envs/gym_envs.py: ``RewardSum``; MuJoCo: ``DoubleToFloat``, ``RunningObsNorm`` (clip ±10),
  ``ClipAction`` on the way into the env), ``ProbabilisticActor`` / ``ValueOperator`` MLPs
  (modules/policies.py), TorchRL's ``GAE`` and ``ClipPPOLoss``, and the shared on-policy loop and Trainer
  (recipes/common/on_policy.py, learning.py: evaluation, a checkpoint every 50k frames and at the end, the
  learning-curve plot). Its summary gives frames and wall time; the run loop's phase hooks
  (``learning.listen_phases``), ``SyncVectorEnv.step`` wrapped and ``ppo.estimate`` passed wrapped (timers only)
  split that time and stamp each evaluation.
* plain: the same algorithm in plain PyTorch + gymnasium, written here: a ``SyncVectorEnv`` of ``num_envs`` envs
  with SAME_STEP autoreset (the true s' of a finished episode from ``info["final_obs"]``: a terminated step does
  not bootstrap, a truncated one does); the same networks (separate tanh MLPs, PyTorch's default init,
  orthogonal gain-0.01 policy output layer; a categorical over logits, or a Gaussian with a learned
  state-independent log σ = 0 at the start, the action clipped to the Box only when sent to the env); rollouts
  of ``rollout_len`` steps; GAE(γ, λ) under no_grad once per batch; advantages normalised over the batch
  (``on_policy.normalize``); ``epochs`` passes of random minibatches (the last partial one dropped); loss =
  clipped surrogate + ``value_coef``·MSE + entropy bonus; the recipe's optimiser (``on_policy.make_optimizer``:
  Adam, fused, π and V param groups); grad-norm clip over all parameters; ε from ``ppo.clip_epsilon`` at the
  frames before each batch. MuJoCo observation normalisation is envs/obs_norm.py's, written again here on
  the same running mean/var (envs/running_stats.py, float64) over each step's true next observations and the
  first observations of the envs that reset, then clip ±10; with the MuJoCo CPU settings, rewards are divided by
  the running std of each env's discounted return (updated with the batch's returns first), and the learning rates
  decay linearly to 0. The evaluation protocol is the recipe's: every ``eval_every`` frames and at the end, the
  first episode of each of ``eval_episodes`` separate envs, deterministic (argmax / Gaussian mean), observations
  normalised by the training statistics, frozen.
  Not reproduced: ours restarts the training episodes after each checkpoint (for exact resume), and writes
  checkpoints and a plot (their time is in ours' wall time and shown in the split).

Every hyperparameter comes from ``ppo.Config()`` (HalfCheetah: ``ppo.Config(env="HalfCheetah-v5")`` with
``ppo.CPU_MUJOCO`` applied by ``ppo.Config`` at construction), so the sides cannot drift
apart; only the budget (``total_frames``, and ``eval_every`` for --quick) is set here.

Reported per side (median [min–max] over seeds): SPS = frames / wall time (evaluation included; also without
it), wall time, frames and wall time until the mean evaluation return first reaches ``--target`` (CartPole; the
wall time is taken when that evaluation ends), the best and final evaluation return, and ours/plain ratios
(median of the per-seed ratios). HalfCheetah: SPS, wall time, the return of each evaluation, the final
evaluation and training returns. A second table splits each side's wall time: collection (of which
gymnasium's ``SyncVectorEnv.step``), GAE, gradient updates, evaluation, checkpoint + plot (ours), the rest.
torch uses one thread. Results: tables on stdout and ``docs/results/ppo_speed_<envs>.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import random
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from benchmarks.common import (PhaseProbe, command_line, default_out, fmt, fmt_range, fmt_x, load_1min, loadavg, log,
                               median, plain_vec_env, source_state, summarise, true_next_obs, write_results)
from envs.running_stats import RunningMeanStd
from recipes.common.config import configure_process
from recipes import ppo
from recipes.common import learning, on_policy

ENVS = {"cartpole": "CartPole-v1", "halfcheetah": "HalfCheetah-v5"}
TARGET_RETURN = 475.0  # CartPole-v1
HALFCHEETAH_FRAMES = 100_000
SIDES = ("ours", "plain")
LABELS = {"ours": "ours (TorchRL recipe)", "plain": "plain PyTorch + gymnasium"}
RECIPE_FILES = ("recipes/ppo.py", "recipes/common/on_policy.py", "recipes/common/learning.py", "envs/gym_envs.py",
                "modules/policies.py")
TIMER_KEYS = ("collect", "env_step", "gae", "update", "eval", "checkpoint_plot", "other")

perf = time.perf_counter


# =====================================================================================================
# The configuration: the recipe's, as ppo.train resolves it
# =====================================================================================================
def recipe_config(env_id: str, **budget) -> ppo.Config:
    """``ppo.Config(env=env_id, **budget)``: the recipe's settings (its CPU MuJoCo preset on HalfCheetah) with
    ``budget`` (total_frames, eval_every) given, so kept whatever its value."""
    cfg = ppo.Config(env=env_id, **budget)
    cfg.validate()
    return cfg


# =====================================================================================================
# The plain loop: gymnasium SyncVectorEnv + nn.Sequential MLPs + torch.distributions, no TorchRL/tensordict
# =====================================================================================================
ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


def plain_mlp(in_features: int, hidden: tuple[int, ...], activation: str, out_features: int | None) -> nn.Sequential:
    """The MLP modules/policies.py builds: Linear/activation layers, orthogonal weights (gain √2 on hidden
    layers, 1 on an output layer), zero biases; ``out_features=None``: a torso (every layer activated)."""
    layers, d = [], in_features
    for h in hidden:
        layers += [orthogonal(nn.Linear(d, h), math.sqrt(2)), ACTIVATIONS[activation]()]
        d = h
    if out_features is not None:
        layers.append(orthogonal(nn.Linear(d, out_features), 1.0))
    return nn.Sequential(*layers)


def orthogonal(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)
    return layer


class PlainActor(nn.Module):
    """π_θ(a|s): torso + an output layer (orthogonal init, gain 0.01, zero bias) giving categorical logits, or
    the Gaussian mean μ(s) with a learned state-independent log σ (init −0.5)."""

    def __init__(self, obs_dim: int, action_dim: int, continuous: bool, hidden: tuple[int, ...], activation: str):
        super().__init__()
        self.continuous = continuous
        self.torso = plain_mlp(obs_dim, hidden, activation, None)
        self.head = nn.Linear(hidden[-1], action_dim)
        nn.init.orthogonal_(self.head.weight, gain=0.01)
        nn.init.zeros_(self.head.bias)
        if continuous:
            self.log_std = nn.Parameter(torch.full((action_dim,), -0.5))

    def dist(self, obs: torch.Tensor) -> torch.distributions.Distribution:
        out = self.head(self.torso(obs))
        if self.continuous:
            return torch.distributions.Normal(out, self.log_std.exp().expand_as(out), validate_args=False)
        return torch.distributions.Categorical(logits=out, validate_args=False)

    def log_prob(self, dist, action: torch.Tensor) -> torch.Tensor:
        lp = dist.log_prob(action)
        return lp.sum(-1) if self.continuous else lp

    def entropy(self, dist) -> torch.Tensor:
        h = dist.entropy()
        return h.sum(-1) if self.continuous else h

    @torch.no_grad()
    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        out = self.head(self.torso(obs))
        return out if self.continuous else out.argmax(-1)


class RunningObsNorm:
    """Running mean/var over every observation (each counted once; envs/running_stats.py's RunningMeanStd, as
    envs/obs_norm.py), then (x − mean) / sqrt(var + 1e-8) clipped to ±clip: what envs/obs_norm.py computes."""

    def __init__(self, dim: int, clip: float = 10.0):
        self.stats, self.clip = RunningMeanStd((dim,)), clip

    def update(self, x: torch.Tensor) -> None:
        self.stats.update(x)

    def loc_scale(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self.stats.mean.float(), (self.stats.var + 1e-8).sqrt().float()

    def __call__(self, x: torch.Tensor, loc_scale=None) -> torch.Tensor:
        loc, scale = loc_scale if loc_scale is not None else self.loc_scale()
        return ((x - loc) / scale).clamp(-self.clip, self.clip)


def as_obs(x: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(x, dtype=torch.float32)  # MuJoCo observations are float64 (ours: DoubleToFloat)


class TimedStep:
    """``envs.step`` with a timer (what the split table calls gymnasium's step)."""

    def __init__(self, envs, timers: dict, key: str):
        self.envs, self.timers, self.key = envs, timers, key

    def __call__(self, action):
        t = perf()
        out = self.envs.step(action)
        self.timers[self.key] += perf() - t
        return out


@torch.no_grad()
def plain_evaluate(actor: PlainActor, envs, seed: int, norm: RunningObsNorm | None, bounds,
                   timers: dict) -> list[float]:
    """Return of the first episode of each env, deterministic, observation statistics frozen (recipe's evaluate)."""
    n = envs.num_envs
    frozen = norm.loc_scale() if norm is not None else None
    obs, _ = envs.reset(seed=seed)
    returns = np.full(n, np.nan)
    running = np.zeros(n)
    finished = np.zeros(n, dtype=bool)
    step = TimedStep(envs, timers, "eval_env_step")
    while not finished.all():
        x = as_obs(obs)
        a = actor.deterministic(norm(x, frozen) if norm is not None else x)
        if bounds is not None:
            a = a.clamp(*bounds)
        obs, reward, terminated, truncated, _ = step(a.numpy())
        running += reward
        done = terminated | truncated
        new = done & ~finished
        returns[new] = running[new]
        finished |= done
        running[done] = 0.0
    return returns.tolist()


def gae(cfg: ppo.Config, reward, value, next_value, terminated, done) -> torch.Tensor:
    """A_t over a [T, N] rollout (time first):
    δ_t = r_t + γ (1 − terminated_t) V(s'_t) − V(s_t),  A_t = δ_t + γλ (1 − done_t) A_{t+1}."""
    T = reward.shape[0]
    adv = torch.zeros_like(reward)
    delta = reward + cfg.gamma * (1.0 - terminated) * next_value - value
    carry = (cfg.gamma * cfg.gae_lambda) * (1.0 - done)
    last = torch.zeros_like(reward[0])
    for t in range(T - 1, -1, -1):
        last = delta[t] + carry[t] * last
        adv[t] = last
    return adv


def plain_train(cfg: ppo.Config, target_return: float | None) -> dict:
    """The plain PPO loop; returns the same summary fields as ours plus timers and evaluation timestamps."""
    if cfg.shared:
        raise ValueError("the plain loop implements separate π and V networks (the recipe's default, shared=False)")
    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    envs = plain_vec_env(cfg.env, cfg.num_envs)
    eval_envs = plain_vec_env(cfg.env, cfg.eval_episodes)
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    space = envs.single_action_space
    continuous = isinstance(space, gym.spaces.Box)
    action_dim = int(space.shape[0]) if continuous else int(space.n)
    bounds = (torch.as_tensor(space.low, dtype=torch.float32), torch.as_tensor(space.high, dtype=torch.float32)) \
        if continuous else None
    actor = PlainActor(obs_dim, action_dim, continuous, cfg.hidden, cfg.activation)
    critic = plain_mlp(obs_dim, cfg.hidden, cfg.activation, 1)
    optim = on_policy.make_optimizer(cfg, None, actor, critic)  # the recipe's optimiser: fused Adam, π and V groups
    params = [p for group in optim.param_groups for p in group["params"]]
    norm = RunningObsNorm(obs_dim) if on_policy.uses_obs_norm(cfg) else None
    base_lrs = [group["lr"] for group in optim.param_groups]
    scale_rewards = cfg.reward_norm
    g, g_buf = torch.zeros(cfg.num_envs), torch.zeros(cfg.rollout_len, cfg.num_envs)
    g_stats = RunningMeanStd()  # of the running returns, for the reward scale
    N, T = cfg.num_envs, cfg.rollout_len
    B = N * T
    obs_buf = torch.zeros(T, N, obs_dim)
    next_buf = torch.zeros(T, N, obs_dim)
    act_buf = torch.zeros(T, N, action_dim) if continuous else torch.zeros(T, N, dtype=torch.long)
    logp_buf, rew_buf, term_buf, done_buf = (torch.zeros(T, N) for _ in range(4))
    timers = dict(collect=0.0, env_step=0.0, gae=0.0, update=0.0, eval=0.0, eval_env_step=0.0)
    step = TimedStep(envs, timers, "env_step")
    history, stamps, train_returns = [], [], []
    frames, updates, next_eval = 0, 0, cfg.eval_every
    episode_return = np.zeros(N)
    t0 = perf()
    raw, _ = envs.reset(seed=cfg.seed * 1_000_003)
    obs = as_obs(raw)
    if norm is not None:
        norm.update(obs)
        obs = norm(obs)
    while frames < cfg.total_frames:
        # ---- collect T steps of each env with π_θ ----
        t = perf()
        finished_returns = []
        with torch.no_grad():
            for i in range(T):
                dist = actor.dist(obs)
                action = dist.sample()
                obs_buf[i], act_buf[i], logp_buf[i] = obs, action, actor.log_prob(dist, action)
                a_env = action.clamp(*bounds) if continuous else action
                raw, reward, terminated, truncated, info = step(a_env.numpy())
                done = terminated | truncated
                nxt = as_obs(true_next_obs(raw, info))
                if norm is not None:
                    norm.update(nxt)
                    nxt = norm(nxt)
                next_buf[i] = nxt
                rew_buf[i] = torch.from_numpy(np.asarray(reward, dtype=np.float32))
                term_buf[i] = torch.from_numpy(terminated.astype(np.float32))
                done_buf[i] = torch.from_numpy(done.astype(np.float32))
                episode_return += reward
                if scale_rewards:  # running discounted return of each env, for the reward scale
                    g = cfg.gamma * g + rew_buf[i]
                    g_buf[i] = g
                    g = g * (1.0 - done_buf[i])
                if done.any():
                    finished_returns += episode_return[done].tolist()
                    episode_return[done] = 0.0
                    reset_obs = as_obs(raw)
                    mask = torch.from_numpy(done)
                    if norm is not None:  # only the first observations of the envs that reset
                        norm.update(reset_obs[mask])
                        reset_obs = norm(reset_obs)
                    obs = nxt.clone()
                    obs[mask] = reset_obs[mask]
                else:
                    obs = nxt
        if scale_rewards:  # r / std(G), the statistics updated with this batch's returns first
            g_stats.update(g_buf)
            rew_buf /= float((g_stats.var + 1e-8).sqrt())
        timers["collect"] += perf() - t
        # ---- A_t by GAE under θ_old, normalised over the batch ----
        t = perf()
        with torch.no_grad():
            value = critic(obs_buf).squeeze(-1)
            next_value = critic(next_buf).squeeze(-1)
            adv = gae(cfg, rew_buf, value, next_value, term_buf, done_buf)
            target = adv + value
        timers["gae"] += perf() - t
        t = perf()
        with torch.no_grad():
            if cfg.normalize_advantage:
                adv = on_policy.normalize(adv)
        eps = ppo.clip_epsilon(cfg, frames)
        if cfg.lr_anneal:
            for group, lr in zip(optim.param_groups, base_lrs):
                group["lr"] = lr * max(0.0, 1.0 - frames / cfg.total_frames)
        b_obs, b_act, b_logp = obs_buf.reshape(B, obs_dim), act_buf.reshape(B, *act_buf.shape[2:]), logp_buf.reshape(B)
        b_adv, b_target = adv.reshape(B), target.reshape(B)
        size = cfg.minibatch_size if cfg.minibatch_size is not None and cfg.minibatch_size < B else B
        for epoch in range(cfg.epochs):
            if epoch > 0 and cfg.recompute_advantage:  # A_t again with the updated V
                with torch.no_grad():
                    value = critic(obs_buf).squeeze(-1)
                    adv = gae(cfg, rew_buf, value, critic(next_buf).squeeze(-1), term_buf, done_buf)
                    target = adv + value
                    if cfg.normalize_advantage:
                        adv = on_policy.normalize(adv)
                b_adv, b_target = adv.reshape(B), target.reshape(B)
            perm = torch.randperm(B)
            for start in range(0, B - size + 1, size):  # the last partial minibatch is dropped
                idx = perm[start:start + size]
                mb_obs, mb_adv = b_obs[idx], b_adv[idx]
                dist = actor.dist(mb_obs)
                ratio = (actor.log_prob(dist, b_act[idx]) - b_logp[idx]).exp()
                surrogate = torch.min(ratio * mb_adv, ratio.clamp(1.0 - eps, 1.0 + eps) * mb_adv)
                loss = -surrogate.mean()
                loss = loss + cfg.value_coef * (critic(mb_obs).squeeze(-1) - b_target[idx]).pow(2).mean()
                if cfg.entropy_coef > 0:
                    loss = loss - cfg.entropy_coef * actor.entropy(dist).mean()
                optim.zero_grad()
                loss.backward()
                if cfg.max_grad_norm is not None:
                    nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
                optim.step()
                updates += 1
        loss.item()  # what ours logs once per batch
        timers["update"] += perf() - t
        frames += B
        train_returns += [(frames, r) for r in finished_returns]
        if frames >= next_eval or frames >= cfg.total_frames:
            t = perf()
            k = len(history)
            mean = float(np.mean(plain_evaluate(actor, eval_envs, cfg.seed * 1_000_003 + 7_919 * (k + 1), norm,
                                                bounds, timers)))
            timers["eval"] += perf() - t
            history.append((frames, mean))
            stamps.append(dict(frames=frames, ret=mean, wall_s=perf() - t0, eval_s=timers["eval"]))
            next_eval += cfg.eval_every * max(1, math.ceil((frames - next_eval + 1) / cfg.eval_every))
    wall = perf() - t0
    envs.close()
    eval_envs.close()
    del timers["eval_env_step"]
    timers["checkpoint_plot"] = 0.0
    timers["other"] = max(0.0, wall - sum(timers[k] for k in ("collect", "gae", "update", "eval")))
    last = [r for f, r in train_returns if f > frames - cfg.eval_every]
    return summarise(frames, wall, history, stamps, timers, updates, target_return,
                     final_train_return=sum(last) / len(last) if last else None)


# =====================================================================================================
# Ours: recipes.ppo.train, timed by the run loop's phase hooks, ppo.estimate and SyncVectorEnv.step
# =====================================================================================================
@contextmanager
def timed_gym_steps(probe: PhaseProbe, timers: dict):
    """gymnasium's ``SyncVectorEnv.step`` timed outside evaluations (what the split calls gymnasium's step)."""
    V = gym.vector.SyncVectorEnv
    orig_step = V.step

    def step(self, actions):
        t = perf()
        out = orig_step(self, actions)
        if probe.current != "evaluate":
            timers["env_step"] += perf() - t
        return out

    V.step = step
    try:
        yield
    finally:
        V.step = orig_step


def timed_estimate(timers: dict):
    """``ppo.estimate`` (GAE under θ_old) with a timer; ``ppo.train`` takes it as its ``estimate``."""

    def estimate(cfg, data, loss):
        t = perf()
        out = ppo.estimate(cfg, data, loss)
        timers["gae"] += perf() - t
        return out

    return estimate


def ours_train(cfg: ppo.Config, target_return: float | None) -> dict:
    probe, extra = PhaseProbe(), dict(gae=0.0, env_step=0.0)
    with tempfile.TemporaryDirectory(prefix="ppo_speed_") as tmp:
        run_cfg = dataclasses.replace(cfg, run_dir=str(Path(tmp) / "run"), logger="none", quiet=True,
                                      stop_return=None)
        with learning.listen_phases(probe), timed_gym_steps(probe, extra):
            summary = ppo.train(run_cfg, estimate=timed_estimate(extra))
    if summary["frames"] < cfg.total_frames:
        raise RuntimeError(f"ours stopped at {summary['frames']} frames of {cfg.total_frames}")
    wall = float(summary["wall_time_s"])
    timers = dict(collect=probe.get("collect"), env_step=extra["env_step"], gae=extra["gae"],
                  update=probe.get("update") - extra["gae"], eval=probe.get("evaluate"),
                  checkpoint_plot=probe.get("checkpoint") + probe.get("plot"))
    timers["other"] = max(0.0, wall - sum(timers[k] for k in ("collect", "gae", "update", "eval", "checkpoint_plot")))
    out = summarise(summary["frames"], wall, [tuple(x) for x in summary["eval_history"]], probe.stamps, timers,
                    summary["updates"], target_return, final_train_return=summary.get("final_train_return"))
    out["recipe_sps"] = summary["sps"]
    return out


# =====================================================================================================
# Main
# =====================================================================================================
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.ppo_speed", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", default="cartpole,halfcheetah", metavar="LIST",
                   help="comma-separated envs to run, of: cartpole (CartPole-v1), halfcheetah (HalfCheetah-v5); "
                        "default both")
    p.add_argument("--seeds", type=int, default=3, metavar="N",
                   help="CartPole: seeds first-seed..first-seed+N-1 (default 3; --quick: 1)")
    p.add_argument("--halfcheetah-seeds", type=int, default=1, metavar="N",
                   help="HalfCheetah: number of seeds, from --first-seed (default 1)")
    p.add_argument("--first-seed", type=int, default=0, metavar="S", help="first seed of both envs (default 0)")
    p.add_argument("--cartpole-frames", type=int, default=None, metavar="N",
                   help=f"CartPole training frames per run (default: the recipe's {ppo.Config().total_frames})")
    p.add_argument("--halfcheetah-frames", type=int, default=HALFCHEETAH_FRAMES, metavar="N",
                   help=f"HalfCheetah training frames per run (default {HALFCHEETAH_FRAMES}; the recipe's CPU "
                        f"preset trains {ppo.CPU_MUJOCO['total_frames']}); a run ends at the first whole batch "
                        f"({ppo.CPU_MUJOCO['num_envs'] * ppo.CPU_MUJOCO['rollout_len']} frames) at or past it)")
    p.add_argument("--target", type=float, default=TARGET_RETURN,
                   help=f"CartPole evaluation return for the time-to-target columns (default {TARGET_RETURN:g})")
    p.add_argument("--quick", action="store_true",
                   help="smoke check: both envs, 1 seed, 2 batches per run (CartPole 512 frames, evaluating "
                        "every batch; HalfCheetah 4096 frames, one evaluation at the end), < 60 s; the numbers "
                        "mean nothing")
    p.add_argument("--out", type=Path, default=None,
                   help="JSON file to write (default docs/results/ppo_speed_<envs>.json, e.g. ppo_speed_cartpole.json; "
                        "--quick: benchmarks/out/)")
    args = p.parse_args(argv)
    given = argv if argv is not None else sys.argv[1:]
    args.envs = [e.strip() for e in args.envs.split(",") if e.strip()]
    unknown = [e for e in args.envs if e not in ENVS]
    if unknown or not args.envs:
        p.error(f"--envs: unknown {unknown or args.envs}; choose from {', '.join(ENVS)}")
    if args.quick and "--seeds" not in given:
        args.seeds = 1
    if args.out is None:
        args.out = default_out(f"ppo_speed_{'_'.join(args.envs)}.json", args.quick)
    for name in ("seeds", "halfcheetah_seeds"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    for name in ("cartpole_frames", "halfcheetah_frames"):
        v = getattr(args, name)
        if v is not None and v < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1, got {v}")
    try:
        configs(args)
    except ValueError as e:
        p.error(str(e))
    return args


def configs(args) -> dict[str, ppo.Config]:
    out = {}
    for key in args.envs:
        env_id = ENVS[key]
        base = ppo.Config(env=env_id)
        if args.quick:
            fpb = base.frames_per_batch
            budget = dict(total_frames=2 * fpb, eval_every=fpb if key == "cartpole" else 2 * fpb)
        elif key == "cartpole":
            budget = dict(total_frames=args.cartpole_frames) if args.cartpole_frames is not None else {}
        else:
            budget = dict(total_frames=args.halfcheetah_frames)
        out[key] = recipe_config(env_id, **budget)
    return out


def per_seed_ratio(ours: list, plain: list, key: str) -> tuple[float | None, int]:
    r = [o[key] / p[key] for o, p in zip(ours, plain) if o[key] is not None and p[key] is not None and p[key] > 0]
    return median(r), len(r)


def aggregate(runs: dict) -> tuple[dict, dict]:
    agg = {}
    for side in SIDES:
        rs = runs[side]
        agg[side] = {k: median([r[k] for r in rs]) for k in (
            "sps", "sps_excl_eval", "wall_s", "frames_to_target", "wall_s_to_target", "train_s_to_target",
            "best_eval_return", "final_eval_return", "final_train_return")}
        agg[side]["reached_target"] = sum(r["frames_to_target"] is not None for r in rs)
        agg[side]["timers"] = {k: median([r["timers"][k] for r in rs]) for k in TIMER_KEYS}
    ratios = {}
    for key in ("sps", "sps_excl_eval", "wall_s", "frames_to_target", "wall_s_to_target", "train_s_to_target"):
        ratios[key], n = per_seed_ratio(runs["ours"], runs["plain"], key)
        if key == "wall_s_to_target":
            ratios["seeds_both_reached"] = n
    return agg, ratios


def print_tables(key: str, cfg: ppo.Config, runs: dict, ratios: dict, args) -> None:
    seeds = len(runs["ours"])
    quick = ", --quick budget" if args.quick else ""
    print()
    print(f"### PPO on {cfg.env}: ours vs plain PyTorch + gymnasium ({runs['ours'][0]['frames']} frames, {seeds} "
          f"seed{'s' if seeds > 1 else ''}, median [min–max]{quick})")
    print()
    if key == "cartpole":
        tg = f"{args.target:g}"
        print(f"| implementation | SPS | SPS excl. eval | wall s | frames to {tg} | s to {tg} | best eval return "
              f"| final eval return |")
        print("|---|---|---|---|---|---|---|---|")
        for side in SIDES:
            rs = runs[side]
            col = lambda k, spec=".0f": fmt_range([r[k] for r in rs], spec)  # noqa: E731
            print(f"| {LABELS[side]} | {col('sps')} | {col('sps_excl_eval')} | {col('wall_s', '.1f')} "
                  f"| {col('frames_to_target')} | {col('wall_s_to_target', '.1f')} | {col('best_eval_return', '.1f')} "
                  f"| {col('final_eval_return', '.1f')} |")
        n = ratios["seeds_both_reached"]
        print(f"| ratio ours / plain | {fmt_x(ratios['sps'])} | {fmt_x(ratios['sps_excl_eval'])} "
              f"| {fmt_x(ratios['wall_s'])} | {fmt_x(ratios['frames_to_target'])} "
              f"| {fmt_x(ratios['wall_s_to_target'])} ({n} seed{'s' if n != 1 else ''}) | | |")
    else:
        print("| implementation | SPS | SPS excl. eval | wall s | final eval return | final train return "
              "| eval return at frames |")
        print("|---|---|---|---|---|---|---|")
        for side in SIDES:
            rs = runs[side]
            col = lambda k, spec=".0f": fmt_range([r[k] for r in rs], spec)  # noqa: E731
            hist = "; ".join(", ".join(f"{f}: {fmt(v, '.1f')}" for f, v in r["eval_history"]) for r in rs)
            print(f"| {LABELS[side]} | {col('sps')} | {col('sps_excl_eval')} | {col('wall_s', '.1f')} "
                  f"| {col('final_eval_return', '.1f')} | {col('final_train_return', '.1f')} | {hist} |")
        print(f"| ratio ours / plain | {fmt_x(ratios['sps'])} | {fmt_x(ratios['sps_excl_eval'])} "
              f"| {fmt_x(ratios['wall_s'])} | | | |")
    print()
    print(f"Where the wall time goes on {cfg.env} (s, median over seeds; ours: the run loop's phase "
          "timers, ppo.estimate and SyncVectorEnv.step):")
    print()
    names = dict(collect="collect (env + policy + framework)", env_step="↳ of which gymnasium step",
                 gae="GAE", update="updates (minibatches, loss, backward, clip, Adam)", eval="evaluation",
                 checkpoint_plot="checkpoint + plot", other="other")
    print("| implementation | " + " | ".join(names[k] for k in TIMER_KEYS) + " | wall |")
    print("|---|" + "---|" * (len(TIMER_KEYS) + 1))
    for side in SIDES:
        t = {k: median([r["timers"][k] for r in runs[side]]) for k in TIMER_KEYS}
        print(f"| {LABELS[side]} | " + " | ".join(fmt(t[k], '.1f') for k in TIMER_KEYS) +
              f" | {fmt(median([r['wall_s'] for r in runs[side]]), '.1f')} |")


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    configure_process()  # one torch thread, headless MuJoCo, quiet TorchRL logs (as the CLI entry)
    cfgs = configs(args)
    seeds = {k: list(range(args.first_seed, args.first_seed + (args.seeds if k == "cartpole" else
                                                                 args.halfcheetah_seeds))) for k in cfgs}
    load_start = loadavg()
    source = source_state(RECIPE_FILES)
    log(f"ppo_speed: recipe at {source['commit']}, modified: {source['modified']}; loadavg at start {load_start}")
    t_start = perf()
    runs = {k: {s: [] for s in SIDES} for k in cfgs}
    for key, base in cfgs.items():
        target = args.target if key == "cartpole" else None
        log(f"ppo_speed: {base.env}, {base.total_frames} frames ({base.frames_per_batch} per batch), "
            f"eval every {base.eval_every}, seeds {seeds[key]}")
        for i, seed in enumerate(seeds[key]):
            cfg = dataclasses.replace(base, seed=seed)
            order = SIDES[i % 2:] + SIDES[:i % 2]  # rotate who goes first
            for side in order:
                l0 = load_1min()
                r = ours_train(cfg, target) if side == "ours" else plain_train(cfg, target)
                r.update(seed=seed, load_1min_before=l0, load_1min_after=load_1min())
                runs[key][side].append(r)
                log(f"  seed {seed} {side:5s}: {r['frames']} frames in {r['wall_s']:6.1f} s = {r['sps']:6.0f} SPS "
                    f"({r['sps_excl_eval']:.0f} excl. eval), final eval {fmt(r['final_eval_return'], '.1f')}"
                    + (f", {target:g} at {fmt(r['frames_to_target'])} frames / {fmt(r['wall_s_to_target'], '.1f')} s"
                       if target is not None else ""))
    load_end = loadavg()
    total_s = perf() - t_start

    summary, ratios = {}, {}
    for key, cfg in cfgs.items():
        summary[key], ratios[key] = aggregate(runs[key])
        print_tables(key, cfg, runs[key], ratios[key], args)
    print()
    print(f"loadavg at start {load_start}, at end {load_end} ({os.cpu_count()} CPUs); {total_s:.0f} s in all")

    out = dict(
        settings=dict(configs={k: dataclasses.asdict(c) for k, c in cfgs.items()}, seeds=seeds, source=source,
                      target=args.target, quick=args.quick,
                      loadavg_start=load_start, loadavg_end=load_end, total_s=total_s,
                      torch_threads=torch.get_num_threads(), torch=torch.__version__, gymnasium=gym.__version__,
                      python=platform.python_version(), machine=platform.machine(), cpus=os.cpu_count()),
        labels=LABELS, runs=runs, summary=summary, ratios=ratios)
    write_results(args.out, out, command_line("benchmarks.ppo_speed", argv))
    return out


if __name__ == "__main__":
    main()
