"""DQN on CartPole-v1: our TorchRL recipe (recipes/dqn.py) against a plain PyTorch + gymnasium DQN loop.

    cd /work/main && .venv/bin/python -m benchmarks.dqn_speed              # 3 seeds, the recipe's 60k frames (minutes)
    .venv/bin/python -m benchmarks.dqn_speed --seeds 5 --plain-num-envs 8  # 5 seeds, only the 8-env plain row
    .venv/bin/python -m benchmarks.dqn_speed --quick                       # smoke check, tiny budget

Sides, each run once per seed, one after the other (interleaved, in an order that rotates with the seed, so a
change in the machine's load hits every side alike):

* ours: ``recipes.dqn.train(dqn.Config(...))``: a TorchRL ``Collector`` (its loop on tensors,
  ``CollectorSource``) over a ``VecGymEnv``'d gymnasium
  ``SyncVectorEnv``, ``QValueActor`` + ``EGreedyModule``, ``TensorDictReplayBuffer``, ``DQNLoss``,
  ``HardUpdate``, and the shared Trainer (evaluation, checkpoint at 50k frames and at the end, learning-curve
  plot). Its summary gives frames and wall time; the run loop's phase hooks (``learning.listen_phases``) and
  the buffer's extend/sample wrapped (timers only) split that time up and stamp each evaluation.
* plain (N envs): the same algorithm in plain PyTorch + gymnasium, written here: a ``SyncVectorEnv`` of N envs
  with SAME_STEP autoreset (the true s' of a finished episode comes from ``info["final_obs"]``), a NumPy ring
  buffer sampled through torch views, the same MLP, Adam, minibatch, ε schedule, target sync, γ, gradient clip
  and mean-δ² loss, and the same evaluation protocol (every ``eval_every`` frames and at the end, the first
  episode of each of ``eval_episodes`` separate envs, greedy). With N = num_envs (8) the cadence is the recipe's:
  collect ``frames_per_batch`` frames, then ``frames_per_batch / update_every`` updates. With N = 1 it is CleanRL-style:
  one update after every ``update_every`` frames; the number of updates per frame is the same.

Every hyperparameter is read from ``dqn.Config()`` (``--quick`` shrinks only the budget), so the sides cannot
drift apart, and the optimiser is the recipe's own ``dqn.make_optimizer`` (Adam, fused). The micro-benchmarks
of our pieces build them as ``dqn.train`` does (same calls, same arguments); keep them in step with it.

Reported per side (median over seeds): SPS = frames / wall time (evaluation included; also without the
evaluation time), wall time and frames until the mean evaluation return first reaches ``--target`` (475; the
wall time is taken when that evaluation ends), the best evaluation return, and ours/plain ratios (median of
the per-seed ratios). A second table splits the real runs' wall time; a third times the pieces (env step,
policy forward, replay extend and sample, loss, one gradient update) on both sides with micro-benchmarks, plus
a few one-change variants of ours; a last one estimates the cost of 1000 frames from the pieces.
``--pieces-only`` runs just the micro-benchmarks (half a minute).
torch uses one thread. Results: tables on stdout and ``docs/results/dqn_speed.json``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import os
import platform
import random
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from benchmarks.common import (PhaseProbe, command_line, default_out, fmt, fmt_range, fmt_x, load_1min, loadavg, log,
                               median, plain_vec_env, source_state, summarise, time_alternating, time_per_call,
                               true_next_obs, write_results)
from modules.exploration import decay_epsilon
from recipes.common.config import configure_process
from recipes import dqn
from recipes.common import learning

TARGET_RETURN = 475.0
# --quick: only the budget shrinks; every other option keeps its recipe default
QUICK_OVERRIDES = dict(total_frames=1536, learning_starts=512, eval_every=768, epsilon_decay_frames=512)
PIECE_REPEATS, QUICK_PIECE_REPEATS = 5, 2

perf = time.perf_counter


RECIPE_FILES = ("recipes/dqn.py", "recipes/common/learning.py", "envs/gym_envs.py", "modules/networks.py",
                "modules/frame_replay.py")


# =====================================================================================================
# The plain loop: gymnasium SyncVectorEnv + a torch ring buffer + an nn.Sequential, no TorchRL/tensordict
# =====================================================================================================
def plain_q_net(obs_dim: int, num_actions: int, hidden: tuple[int, ...]) -> nn.Sequential:
    """The recipe's MLP (TorchRL's MLP is Linear/ReLU layers with PyTorch's default init)."""
    layers, d = [], obs_dim
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ReLU()]
        d = h
    layers.append(nn.Linear(d, num_actions))
    return nn.Sequential(*layers)


class RingBuffer:
    """Uniform replay of (s, a, r, s', terminated): preallocated NumPy arrays (cheap row writes) with torch views
    of the same memory (one torch gather per sample)."""

    def __init__(self, capacity: int, obs_dim: int):
        self.capacity, self.pos, self.size = capacity, 0, 0
        self._np = dict(obs=np.zeros((capacity, obs_dim), np.float32),
                        next_obs=np.zeros((capacity, obs_dim), np.float32),
                        action=np.zeros(capacity, np.int64), reward=np.zeros(capacity, np.float32),
                        terminated=np.zeros(capacity, np.float32))
        self._torch = {k: torch.from_numpy(v) for k, v in self._np.items()}

    def add(self, obs, action, reward, next_obs, terminated) -> None:
        """One row per env."""
        n = len(obs)
        idx = slice(self.pos, self.pos + n) if self.pos + n <= self.capacity else \
            np.arange(self.pos, self.pos + n) % self.capacity
        a = self._np
        a["obs"][idx], a["action"][idx], a["reward"][idx] = obs, action, reward
        a["next_obs"][idx], a["terminated"][idx] = next_obs, terminated
        self.pos = (self.pos + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int):
        i = torch.randint(self.size, (batch_size,))
        t = self._torch
        return t["obs"][i], t["action"][i], t["reward"][i], t["next_obs"][i], t["terminated"][i]


class PlainDQN:
    """Q-network, target network, optimiser and the update, on plain tensors."""

    def __init__(self, cfg: dqn.Config, obs_dim: int, num_actions: int):
        self.cfg, self.num_actions = cfg, num_actions
        self.q = plain_q_net(obs_dim, num_actions, cfg.hidden)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.optim = dqn.make_optimizer(cfg, self.q.parameters())  # the recipe's optimiser
        self.updates = 0

    @torch.no_grad()
    def act(self, obs: np.ndarray, eps: float, rng: np.random.Generator) -> np.ndarray:
        """ε-greedy actions for a batch of observations (the greedy action is always computed, as ours does)."""
        a = self.q(torch.as_tensor(obs, dtype=torch.float32)).argmax(1).numpy()
        if eps > 0:
            explore = rng.random(len(a)) < eps
            if explore.any():
                a = np.where(explore, rng.integers(self.num_actions, size=len(a)), a)
        return a

    def loss(self, batch) -> torch.Tensor:
        """mean (y − Q(s, a; θ))², y = r + γ (1 − terminated) max_a' Q(s', a'; θ⁻)."""
        obs, action, reward, next_obs, terminated = batch
        with torch.no_grad():
            target = self.q_target if self.cfg.target_network else self.q
            y = reward + self.cfg.gamma * (1.0 - terminated) * target(next_obs).max(1).values
        q_sa = self.q(obs).gather(1, action.unsqueeze(1)).squeeze(1)
        return (q_sa - y).pow(2).mean()

    def update(self, batch) -> torch.Tensor:
        loss = self.loss(batch)
        self.optim.zero_grad()
        loss.backward()
        if self.cfg.max_grad_norm is not None:
            nn.utils.clip_grad_norm_(self.q.parameters(), self.cfg.max_grad_norm)
        self.optim.step()
        self.updates += 1
        if self.cfg.target_network and self.updates % self.cfg.target_update_every == 0:
            self.q_target.load_state_dict(self.q.state_dict())
        return loss


@torch.no_grad()
def plain_evaluate(agent: PlainDQN, envs: gym.vector.SyncVectorEnv, seed: int) -> list[float]:
    """Return of the first episode of each env, greedy (the recipe's evaluate())."""
    n = envs.num_envs
    obs, _ = envs.reset(seed=seed)
    returns = np.full(n, np.nan)
    running = np.zeros(n)
    finished = np.zeros(n, dtype=bool)
    rng = np.random.default_rng(seed)  # only an ε > 0 evaluation policy draws from it
    while not finished.all():
        action = agent.act(obs, agent.cfg.eval_epsilon, rng)
        obs, reward, terminated, truncated, _ = envs.step(action)
        running += reward
        done = terminated | truncated
        new = done & ~finished
        returns[new] = running[new]
        finished |= done
        running[done] = 0.0
    return returns.tolist()


def plain_train(cfg: dqn.Config, num_envs: int, target_return: float) -> dict:
    """The plain DQN loop; returns the same summary fields as ours plus timers and evaluation timestamps."""
    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    envs = plain_vec_env(cfg.env, num_envs)
    eval_envs = plain_vec_env(cfg.env, cfg.eval_episodes)
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    num_actions = int(envs.single_action_space.n)
    agent = PlainDQN(cfg, obs_dim, num_actions)
    if not cfg.replay:
        raise ValueError("the plain loop implements DQN with experience replay (cfg.replay)")
    buffer = RingBuffer(cfg.buffer_size, obs_dim)
    # frames per phase: collect them, then (frames / update_every) updates. 1 env: CleanRL-style, an update
    # every update_every frames; N envs: the recipe's frames_per_batch
    phase = cfg.update_every if num_envs == 1 else cfg.frames_per_batch
    if phase % num_envs or phase % cfg.update_every:
        raise ValueError(f"frames per phase {phase} must be a multiple of num_envs {num_envs} and update_every")
    timers = dict(collect=0.0, extend=0.0, sample=0.0, update=0.0, eval=0.0)
    history, stamps = [], []
    eps, eps_delta = cfg.epsilon_start, (cfg.epsilon_start - cfg.epsilon_end) / cfg.epsilon_decay_frames
    frames, next_eval, k = 0, cfg.eval_every, 0
    t0 = perf()
    obs, _ = envs.reset(seed=cfg.seed * 1_000_003)
    while frames < cfg.total_frames:
        t = perf()
        rows = []
        for _ in range(phase // num_envs):
            action = agent.act(obs, eps, rng)
            next_obs, reward, terminated, truncated, info = envs.step(action)
            rows.append((obs, action, reward, true_next_obs(next_obs, info), terminated))
            obs = next_obs
        t1 = perf()
        timers["collect"] += t1 - t
        for row in rows:
            buffer.add(*row)
        timers["extend"] += perf() - t1
        frames += phase
        if buffer.size >= cfg.learning_starts:
            t = perf()
            eps = max(cfg.epsilon_end, eps - phase * eps_delta)
            ts = 0.0
            for _ in range(phase // cfg.update_every):
                t2 = perf()
                batch = buffer.sample(cfg.batch_size)
                ts += perf() - t2
                loss = agent.update(batch)
            loss.item()  # what ours logs once per batch
            timers["sample"] += ts
            timers["update"] += perf() - t - ts
        if frames >= next_eval or frames >= cfg.total_frames:
            t = perf()
            k += 1
            mean = float(np.mean(plain_evaluate(agent, eval_envs, cfg.seed * 1_000_003 + 7_919 * k)))
            timers["eval"] += perf() - t
            history.append((frames, mean))
            stamps.append(dict(frames=frames, ret=mean, wall_s=perf() - t0, eval_s=timers["eval"]))
            next_eval += cfg.eval_every * max(1, math.ceil((frames - next_eval + 1) / cfg.eval_every))
    wall = perf() - t0
    envs.close()
    eval_envs.close()
    return summarise(frames, wall, history, stamps, timers, agent.updates, target_return)


# =====================================================================================================
# Ours: recipes.dqn.train, timed by the run loop's phase hooks and buffer timers
# =====================================================================================================
def timed_make_buffer(timers: dict) -> Callable:
    """dqn.make_buffer, with timers around extend and sample."""

    def make(cfg, run_dir):
        buffer = dqn.make_buffer(cfg, run_dir)
        for name in ("extend", "sample"):
            method = getattr(buffer, name)

            def timed(*args, _method=method, _name=name, **kwargs):
                t = perf()
                out = _method(*args, **kwargs)
                timers[_name] += perf() - t
                return out

            setattr(buffer, name, timed)
        return buffer

    return make


def ours_train(cfg: dqn.Config, target_return: float) -> dict:
    probe, buffer_timers = PhaseProbe(), dict(extend=0.0, sample=0.0)
    with tempfile.TemporaryDirectory(prefix="dqn_speed_") as tmp:
        run_cfg = dataclasses.replace(cfg, run_dir=str(Path(tmp) / "run"), logger="none", quiet=True)
        with learning.listen_phases(probe):
            summary = dqn.train(run_cfg, make_buffer=timed_make_buffer(buffer_timers))
    wall = float(summary["wall_time_s"])
    timers = dict(collect=probe.get("collect"), extend=buffer_timers["extend"], sample=buffer_timers["sample"],
                  update=probe.get("update") - buffer_timers["extend"] - buffer_timers["sample"],
                  eval=probe.get("evaluate"), checkpoint_plot=probe.get("checkpoint") + probe.get("plot"))
    out = summarise(summary["frames"], wall, [tuple(x) for x in summary["eval_history"]], probe.stamps, timers,
                    summary["updates"], target_return)
    out["recipe_sps"] = summary["sps"]
    return out


# =====================================================================================================
# The pieces: micro-benchmarks of each side's parts, built like the recipe builds them
# =====================================================================================================
def recipe_keys(data, obs_key: str):
    """A collector batch reduced to what dqn.train stores in D (its ``KEEP`` keys and the observations)."""
    keep = getattr(dqn, "KEEP", None)
    if keep is None:  # an older recipe stored everything but the collector's bookkeeping
        return data.exclude("collector")
    return data.select(*keep, obs_key, ("next", obs_key), strict=False)


def pieces_ours(cfg: dqn.Config, repeats: int, scale: float) -> dict:
    """Our components, made as dqn.train makes them; seconds per call."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type
    from torchrl.modules import EGreedyModule
    from torchrl.objectives import HardUpdate

    from envs.gym_envs import make_gym_env
    from modules.policies import epsilon_greedy, q_value_actor
    from recipes.common.collector_source import CollectorSource

    torch.manual_seed(0)
    env = make_gym_env(cfg.env, num_envs=cfg.num_envs, seed=0)
    num_actions = env.action_spec.shape[-1]
    q_net = dqn.make_network(cfg, env, num_actions)
    actor = q_value_actor(q_net, env.action_spec)
    explore = EGreedyModule(env.action_spec, eps_init=float(cfg.epsilon_start), eps_end=cfg.epsilon_end,
                            annealing_num_steps=cfg.epsilon_decay_frames)
    policy = epsilon_greedy(actor, explore)
    loss_module = dqn.make_loss(cfg, actor)
    loss_module.make_value_estimator(gamma=cfg.gamma)
    # as dqn.train: TorchRL's HardUpdate copies every interval + 1 steps
    target_sync = HardUpdate(loss_module, value_network_update_interval=cfg.target_update_every - 1)
    optim = dqn.make_optimizer(cfg, loss_module.parameters())
    buffer = dqn.make_buffer(cfg, None)
    n = lambda k: max(1, int(k * scale))  # noqa: E731
    res = {}

    td = env.reset()
    action = env.action_spec.rand()

    def env_step():
        nonlocal td
        td.set("action", action)
        _, td = env.step_and_maybe_reset(td)

    res["env_step_per_frame"] = time_per_call(env_step, n(200), repeats) / cfg.num_envs
    obs_td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        res["policy_forward"] = time_per_call(lambda: policy(obs_td.clone(False)), n(300), repeats)
    collector = CollectorSource(env, policy, frames_per_batch=cfg.frames_per_batch, seed=0)  # as dqn.train's
    collector.use_fast_path(collector.fast_path_why_not() is None)  # (as --fast-path auto decides)
    batch = recipe_keys(collector.next(), "observation")
    res["collect_per_frame"] = time_per_call(collector.next, n(6), repeats) / cfg.frames_per_batch
    flat = batch.reshape(-1)
    while len(buffer) < max(cfg.learning_starts, 2 * cfg.batch_size):
        buffer.extend(flat)
    res["replay_extend_batch"] = time_per_call(lambda: buffer.extend(flat), n(20), repeats)
    res["replay_sample"] = time_per_call(lambda: buffer.sample(cfg.batch_size), n(300), repeats)
    res["replay_sample_phase"] = time_per_call(
        lambda: list(dqn.draw_minibatches(buffer, cfg.batch_size, cfg.frames_per_batch // cfg.update_every)), n(20),
        repeats) / (cfg.frames_per_batch // cfg.update_every)  # one draw per update phase, as dqn.train does
    sample = buffer.sample(cfg.batch_size)
    res["loss_forward"] = time_per_call(lambda: loss_module(sample), n(200), repeats)

    def update():
        s = buffer.sample(cfg.batch_size)
        loss = loss_module(s)["loss"]
        optim.zero_grad()
        loss.backward()
        if cfg.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(loss_module.parameters(), cfg.max_grad_norm)
        optim.step()
        target_sync.step()

    res["epsilon_step_batch"] = time_per_call(lambda: decay_epsilon(explore, cfg.frames_per_batch), n(50), repeats)

    # ---- the same pieces with one thing swapped (what a change would save) ----
    unfused = torch.optim.Adam(loss_module.parameters(), lr=cfg.lr)  # PyTorch's default on CPU (for-loop Adam)

    def update_unfused():
        s = buffer.sample(cfg.batch_size)
        loss = loss_module(s)["loss"]
        unfused.zero_grad()
        loss.backward()
        if cfg.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(loss_module.parameters(), cfg.max_grad_norm)
        unfused.step()
        target_sync.step()

    target_q = copy.deepcopy(q_net).requires_grad_(False)  # θ⁻ as a plain module, copied every C updates

    def tensor_update(opt):
        s = buffer.sample(cfg.batch_size)
        nxt = s["next"]
        with torch.no_grad():
            y = nxt["reward"].squeeze(-1) + cfg.gamma * (~nxt["terminated"].squeeze(-1)).float() * \
                target_q(nxt["observation"]).max(-1).values
        q_sa = q_net(s["observation"]).gather(-1, s["action"].argmax(-1, keepdim=True)).squeeze(-1)
        loss = (q_sa - y).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        if cfg.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(q_net.parameters(), cfg.max_grad_norm)
        opt.step()

    # timed in alternation, so a change in the machine's load hits all three alike
    res.update(time_alternating(dict(update=update, update_unfused_adam=update_unfused,
                                     update_tensor_loss=lambda: tensor_update(optim)), n(150), repeats))
    res["epsilon_closed_form_batch"] = time_per_call(
        lambda: explore.eps.fill_(max(cfg.epsilon_end, float(explore.eps) - 1e-4)), n(100), repeats)
    big = make_gym_env(cfg.env, num_envs=4 * cfg.num_envs, seed=0)
    big_collector = CollectorSource(big, epsilon_greedy(
        q_value_actor(q_net, big.action_spec),
        EGreedyModule(big.action_spec, eps_init=0.5, eps_end=0.5)), frames_per_batch=cfg.frames_per_batch, seed=0)
    big_collector.use_fast_path(big_collector.fast_path_why_not() is None)
    big_collector.next()
    res["collect_per_frame_4x_envs"] = time_per_call(big_collector.next, n(6), repeats) / cfg.frames_per_batch
    big_collector.close()
    big.close()
    collector.close()
    env.close()
    return res


def pieces_plain(cfg: dqn.Config, num_envs: int, repeats: int, scale: float) -> dict:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    envs = plain_vec_env(cfg.env, num_envs)
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    agent = PlainDQN(cfg, obs_dim, int(envs.single_action_space.n))
    buffer = RingBuffer(cfg.buffer_size, obs_dim)
    n = lambda k: max(1, int(k * scale))  # noqa: E731
    res = {}
    obs, _ = envs.reset(seed=0)
    actions = envs.action_space.sample()
    res["env_step_per_frame"] = time_per_call(lambda: envs.step(actions), n(1600 // num_envs), repeats) / num_envs
    res["policy_forward"] = time_per_call(lambda: agent.act(obs, 0.5, rng), n(1000), repeats)
    state = dict(obs=obs)
    rows = []

    def collect_step():
        action = agent.act(state["obs"], 0.5, rng)
        next_obs, reward, terminated, truncated, info = envs.step(action)
        rows.append((state["obs"], action, reward, true_next_obs(next_obs, info), terminated))
        state["obs"] = next_obs

    res["collect_per_frame"] = time_per_call(collect_step, n(1600 // num_envs), repeats) / num_envs
    per_batch = rows[-(cfg.frames_per_batch // num_envs):]

    def extend():
        for row in per_batch:
            buffer.add(*row)

    while buffer.size < max(cfg.learning_starts, 2 * cfg.batch_size):
        extend()
    res["replay_extend_batch"] = time_per_call(extend, n(20), repeats)
    res["replay_sample"] = time_per_call(lambda: buffer.sample(cfg.batch_size), n(1000), repeats)
    batch = buffer.sample(cfg.batch_size)
    res["loss_forward"] = time_per_call(lambda: agent.loss(batch), n(300), repeats)
    res["epsilon_step_batch"] = time_per_call(lambda: max(cfg.epsilon_end, 0.5 - 1e-3), n(1000), repeats)
    unfused = PlainDQN(cfg, obs_dim, int(envs.single_action_space.n))
    unfused.optim = torch.optim.Adam(unfused.q.parameters(), lr=cfg.lr)  # PyTorch's default on CPU
    res.update(time_alternating(dict(update=lambda: agent.update(buffer.sample(cfg.batch_size)),
                                     update_unfused_adam=lambda: unfused.update(buffer.sample(cfg.batch_size))),
                                n(200), repeats))
    envs.close()
    return res


PIECES = [  # key, label, unit
    ("env_step_per_frame", "env step, per frame (random actions)", "µs"),
    ("policy_forward", "policy forward, ε-greedy, per call (one obs per env)", "µs"),
    ("collect_per_frame", "collect, per frame (env + policy + bookkeeping)", "µs"),
    ("replay_extend_batch", "replay extend, per frames_per_batch frames", "µs"),
    ("replay_sample", "replay sample, one minibatch", "µs"),
    ("loss_forward", "loss forward (TD target + δ²)", "µs"),
    ("update", "one gradient update (sample + loss + backward + clip + Adam + target sync)", "µs"),
    ("epsilon_step_batch", "ε decay, per batch", "µs"),
]


SUGGESTIONS = [  # the same pieces with one change each (report: how to avoid the overhead)
    ("update_unfused_adam", "↳ update with PyTorch's default (unfused) Adam, for reference"),
    ("update_tensor_loss", "↳ update with a tensor-level TD loss on TorchRL's sample (no DQNLoss)"),
    ("epsilon_closed_form_batch", "↳ ε decay in closed form (eps.fill_), per batch"),
    ("collect_per_frame_4x_envs", "↳ collect per frame with 4× the envs (same frames_per_batch)"),
]


def per_1000_frames(p: dict, cfg: dqn.Config) -> dict:
    """Estimated ms per 1000 frames at the recipe's cadence, from the pieces."""
    collect = 1000 * p["collect_per_frame"]
    extend = 1000 / cfg.frames_per_batch * p["replay_extend_batch"]
    update = 1000 / cfg.update_every * p["update"]
    return dict(collect_ms=1e3 * collect, extend_ms=1e3 * extend, update_ms=1e3 * update,
                total_ms=1e3 * (collect + extend + update))


# =====================================================================================================
# Main
# =====================================================================================================
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.dqn_speed", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=3, metavar="N", help="seeds 0..N-1 (default 3)")
    p.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--plain-num-envs", type=int, nargs="+", default=None, metavar="N",
                   help="envs of each plain row; 1 is CleanRL-style (default: the recipe's num_envs, then 1)")
    p.add_argument("--total-frames", type=int, default=None,
                   help=f"training frames per run (default: the recipe's {dqn.Config().total_frames})")
    p.add_argument("--target", type=float, default=TARGET_RETURN,
                   help=f"evaluation return for the time-to-target columns (default {TARGET_RETURN:g})")
    p.add_argument("--no-pieces", action="store_true", help="skip the micro-benchmarks of the pieces")
    p.add_argument("--pieces-only", action="store_true", help="only the micro-benchmarks (no training runs)")
    p.add_argument("--quick", action="store_true",
                   help="smoke check: 1 seed, 1536 frames, short micro-benchmarks, < 30 s; the numbers mean nothing")
    p.add_argument("--out", type=Path, default=None,
                   help="JSON file to write (default docs/results/dqn_speed.json; --quick: benchmarks/out/)")
    args = p.parse_args(argv)
    given = argv if argv is not None else sys.argv[1:]
    if args.quick and "--seeds" not in given:
        args.seeds = 1
    if args.out is None:
        args.out = default_out("dqn_speed.json", args.quick)
    if args.pieces_only and args.no_pieces:
        p.error("--pieces-only and --no-pieces leave nothing to run")
    if args.seeds < 1:
        p.error(f"--seeds must be at least 1, got {args.seeds}")
    if args.plain_num_envs is None:
        base = dqn.Config().num_envs
        args.plain_num_envs = [base, 1] if base != 1 else [1]
    for n in args.plain_num_envs:
        if n < 1 or (n > 1 and dqn.Config().frames_per_batch % n):
            p.error(f"--plain-num-envs {n}: must be 1 or divide frames_per_batch {dqn.Config().frames_per_batch}")
    return args


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    configure_process()  # one torch thread, headless MuJoCo, quiet TorchRL logs (as the CLI entry)
    overrides = dict(QUICK_OVERRIDES) if args.quick else {}
    if args.total_frames is not None:
        overrides["total_frames"] = args.total_frames
    base_cfg = dataclasses.replace(dqn.Config(), **overrides)
    base_cfg.validate()
    seeds = [] if args.pieces_only else list(range(args.first_seed, args.first_seed + args.seeds))
    sides = ["ours"] + [f"plain{n}" for n in args.plain_num_envs]
    labels = {"ours": f"ours (TorchRL recipe, {base_cfg.num_envs} envs)"}
    for n in args.plain_num_envs:
        labels[f"plain{n}"] = f"plain PyTorch + gymnasium, {n} env" + ("s" if n > 1 else ", CleanRL-style")
    load_start = loadavg()
    source = source_state(RECIPE_FILES)
    log(f"dqn_speed: recipe at {source['commit']}, modified: {source['modified']}")
    log(f"dqn_speed: {base_cfg.env}, {base_cfg.total_frames} frames, seeds {seeds}, sides {sides}; "
        f"loadavg at start {load_start}")
    t_start = perf()
    runs: dict[str, list[dict]] = {s: [] for s in sides}
    for i, seed in enumerate(seeds):
        cfg = dataclasses.replace(base_cfg, seed=seed)
        order = sides[i % len(sides):] + sides[:i % len(sides)]  # rotate who goes first
        for side in order:
            l0 = load_1min()
            r = ours_train(cfg, args.target) if side == "ours" else plain_train(cfg, int(side[5:]), args.target)
            r.update(seed=seed, load_1min_before=l0, load_1min_after=load_1min())
            runs[side].append(r)
            log(f"  seed {seed} {side:8s}: {r['frames']} frames in {r['wall_s']:6.1f} s = {r['sps']:6.0f} SPS "
                f"({r['sps_excl_eval']:.0f} excl. eval), best eval {fmt(r['best_eval_return'], '.1f')}, "
                f"{args.target:g} at {fmt(r['frames_to_target'])} frames / {fmt(r['wall_s_to_target'], '.1f')} s")

    pieces = {}
    if not args.no_pieces:
        log("  pieces (micro-benchmarks)...")
        reps = QUICK_PIECE_REPEATS if args.quick else PIECE_REPEATS
        scale = 0.1 if args.quick else 1.0
        pieces["ours"] = pieces_ours(base_cfg, reps, scale)
        for n in args.plain_num_envs:
            pieces[f"plain{n}"] = pieces_plain(base_cfg, n, reps, scale)
    load_end = loadavg()
    total_s = perf() - t_start

    agg, ratios = {}, {}
    if seeds:  # not with --pieces-only
        # ---- per-side aggregates and ratios ----
        agg = {}
        for side in sides:
            rs = runs[side]
            agg[side] = dict(
                label=labels[side], sps=median([r["sps"] for r in rs]),
                sps_excl_eval=median([r["sps_excl_eval"] for r in rs]),
                wall_s=median([r["wall_s"] for r in rs]), frames_to_target=median([r["frames_to_target"] for r in rs]),
                wall_s_to_target=median([r["wall_s_to_target"] for r in rs]),
                train_s_to_target=median([r["train_s_to_target"] for r in rs]),
                reached_target=sum(r["frames_to_target"] is not None for r in rs),
                best_eval_return=median([r["best_eval_return"] for r in rs]),
                timers={k: median([r["timers"][k] for r in rs]) for k in rs[0]["timers"]})
        ratios = {}
        for side in sides[1:]:
            def per_seed(key):
                return [o[key] / p[key] for o, p in zip(runs["ours"], runs[side])
                        if o[key] is not None and p[key] is not None and p[key] > 0]
            ratios[side] = dict(sps=median(per_seed("sps")), sps_excl_eval=median(per_seed("sps_excl_eval")),
                                wall_s_to_target=median(per_seed("wall_s_to_target")),
                                train_s_to_target=median(per_seed("train_s_to_target")),
                                frames_to_target=median(per_seed("frames_to_target")),
                                seeds_both_reached=len(per_seed("wall_s_to_target")))

        # ---- tables ----
        n_seeds = len(seeds)
        print()
        print(f"### DQN on {base_cfg.env}: ours vs plain PyTorch + gymnasium ({base_cfg.total_frames} frames, "
              f"{n_seeds} seed{'s' if n_seeds > 1 else ''}, median [min–max]"
              f"{', --quick budget' if args.quick else ''})")
        print()
        print(f"| implementation | SPS | SPS excl. eval | wall s | frames to {args.target:g} | s to {args.target:g} "
              f"| best eval return |")
        print("|---|---|---|---|---|---|---|")
        for side in sides:
            rs = runs[side]
            print(f"| {labels[side]} | {fmt_range([r['sps'] for r in rs])} "
                  f"| {fmt_range([r['sps_excl_eval'] for r in rs])} "
                  f"| {fmt_range([r['wall_s'] for r in rs], '.1f')} | {fmt_range([r['frames_to_target'] for r in rs])} "
                  f"| {fmt_range([r['wall_s_to_target'] for r in rs], '.1f')} "
                  f"| {fmt_range([r['best_eval_return'] for r in rs], '.1f')} |")
        for side in sides[1:]:
            q = ratios[side]
            print(f"| ratio ours / {labels[side]} | {fmt_x(q['sps'])} | {fmt_x(q['sps_excl_eval'])} | | "
                  f"{fmt_x(q['frames_to_target'])} | {fmt_x(q['wall_s_to_target'])} "
                  f"({q['seeds_both_reached']} seed{'s' if q['seeds_both_reached'] != 1 else ''}) | |")
        print()
        print("Where the wall time of the runs goes (s, median over seeds; ours: the run loop's phase timers, buffer "
              "methods):")
        print()
        keys = ["collect", "extend", "sample", "update", "eval", "checkpoint_plot"]
        names = dict(collect="collect (env + policy + collector)", extend="replay extend", sample="replay sample",
                     update="gradient updates (loss, backward, Adam, target sync, ε)", eval="evaluation",
                     checkpoint_plot="checkpoint + plot")
        print("| implementation | " + " | ".join(names[k] for k in keys) + " | wall |")
        print("|---|" + "---|" * (len(keys) + 1))
        for side in sides:
            t = agg[side]["timers"]
            print(f"| {labels[side]} | " + " | ".join(fmt(t.get(k), '.1f', '0') for k in keys) +
                  f" | {fmt(agg[side]['wall_s'], '.1f')} |")
    if pieces:
        print()
        print("Pieces (micro-benchmarks, µs per call, median of repeats):")
        print()
        print("| piece | " + " | ".join(labels[s] for s in sides) + " | ours / first plain |")
        print("|---|" + "---|" * (len(sides) + 1))
        for key, label, _ in PIECES:
            vals = [pieces[s].get(key) for s in sides]
            ratio = vals[0] / vals[1] if len(vals) > 1 and vals[1] else None
            print(f"| {label} | " + " | ".join(fmt(v * 1e6 if v is not None else None, '.1f') for v in vals) +
                  f" | {fmt_x(ratio, '.1f')} |")
        for key, label in SUGGESTIONS:
            vals = [pieces[s].get(key) for s in sides]
            print(f"| {label} | " + " | ".join(fmt(v * 1e6 if v is not None else None, '.1f', '') for v in vals) +
                  " | |")
        est = {s: per_1000_frames(pieces[s], base_cfg) for s in sides}
        print()
        print("Estimated ms per 1000 frames at the recipe's cadence (from the pieces; "
              f"{1000 // base_cfg.update_every} updates):")
        print()
        print("| implementation | collect | replay extend | updates | total | → SPS |")
        print("|---|---|---|---|---|---|")
        for s in sides:
            e = est[s]
            print(f"| {labels[s]} | {e['collect_ms']:.0f} | {e['extend_ms']:.0f} | {e['update_ms']:.0f} | "
                  f"{e['total_ms']:.0f} | {1e6 / e['total_ms']:.0f} |")
    print()
    print(f"loadavg at start {load_start}, at end {load_end} ({os.cpu_count()} CPUs); {total_s:.0f} s in all")

    out = dict(
        settings=dict(config={k: v for k, v in dataclasses.asdict(base_cfg).items()}, seeds=seeds, source=source,
                      plain_num_envs=args.plain_num_envs, target=args.target, quick=args.quick,
                      loadavg_start=load_start, loadavg_end=load_end, total_s=total_s,
                      torch_threads=torch.get_num_threads(), torch=torch.__version__, gymnasium=gym.__version__,
                      python=platform.python_version(), machine=platform.machine(), cpus=os.cpu_count()),
        labels=labels, runs=runs, summary=agg, ratios=ratios, pieces=pieces,
        per_1000_frames={s: per_1000_frames(pieces[s], base_cfg) for s in pieces})
    write_results(args.out, out, command_line("benchmarks.dqn_speed", argv))
    return out


if __name__ == "__main__":
    main()
