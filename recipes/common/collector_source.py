"""The gymnasium side of the run loop: a TorchRL Collector as a data source, and the greedy return evaluation.

    source = CollectorSource(env, policy, frames_per_batch=256, seed=cfg.seed)
    evaluate = ReturnEvaluator(actor, eval_env, episodes=10, seed=cfg.seed)
    with Trainer("dqn", cfg, evaluate=evaluate) as tr:
        tr.track(..., source=source)
        for data in tr.batches(source): ...

Everything that knows about gymnasium and the Collector lives here: seeding, fresh episodes after a restart
(forget_last_step), the training episodes' returns, rendering video frames. The run loop (learning.py) only sees the
source protocol: next() → batch, frames(batch), episode_returns(batch), state_dict()/load_state_dict(), close().

Exact resume without cutting episodes: a checkpoint holds the envs mid-episode (every gymnasium env's state and
RNG, envs/gym_envs.get_env_state) and the Collector's carried step (observation, running return, trajectory
ids), so training goes on through checkpoints as if none had been written. An env that cannot be saved is
restarted when the run resumes (from seeds fixed by (seed, frames)), and ``on_restart`` hooks forget the
unfinished episodes that pieces such as an episode assembler hold.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type

from envs.gym_envs import (forget_last_step, get_env_state, set_env_state, tensor_step, tensor_steps_why_not,
                           tensor_transition, vector_env)
from envs.torchrl_private import (carried_step, count_batch, kept_keys, load_trajectory_pool, new_trajectory_ids,
                                  postprocess, set_carried_step, unchecked_td)
from modules.tensor_form import tensor_form


def episode_seed(seed: int, frames: int) -> int:
    """Seed of the training envs' episodes when they (re)start at ``frames``."""
    return seed * 1_000_003 + frames


class CollectorSource:
    """Batches [num_envs, T] from a TorchRL Collector over a ``make_gym_env`` env.

    Fast path (``use_fast_path(True)``, decided by the run, recipes/common/fast_path.py): the Collector's per-step
    loop runs on plain tensors (``_rollout_on_tensors``), the env stepped by ``tensor_transition`` and the policy
    called through the tensor form it declares (modules/tensor_form.py): the same batches, carrier, trajectory
    ids and state_dict. Otherwise, and until decided, the Collector's own loop."""

    def __init__(self, env, policy, *, frames_per_batch: int, seed: int, on_restart=(),
                 device: torch.device | None = None):
        self.env, self.policy, self.seed, self.on_restart = env, policy, seed, list(on_restart)
        self.device = device
        # a policy on a GPU acts there; the env steps on the CPU, and batches come back on the CPU
        devices = {} if device is None or device.type == "cpu" else dict(policy_device=device, env_device="cpu",
                                                                          storing_device="cpu")
        self.collector = Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=-1,
                                   auto_register_policy_transforms=False, **devices)
        self._transition = self._sample = None  # the fast path's env step and policy draw
        self._iter = None
        self._frames = 0
        self.restart(0)

    def fast_path_why_not(self) -> str | None:
        """Why the collection cannot run on tensors (None: it can)."""
        if self.device is not None and self.device.type != "cpu":
            return f"the policy acts on {self.device}, where the Collector moves the data"
        if not hasattr(tensor_form(self.policy), "sample"):
            return (f"the policy ({type(self.policy).__name__}) declares no tensor form to act by "
                    "(modules/tensor_form.py)")
        if self.collector.exploration_type != ExplorationType.RANDOM:
            return f"the Collector explores by {self.collector.exploration_type}, not by sampling"
        return tensor_steps_why_not(self.env)

    def use_fast_path(self, on: bool) -> None:
        self._transition = tensor_transition(self.env) if on else None
        self._sample = tensor_form(self.policy).sample if on else None

    def restart(self, frames: int) -> None:
        """Every env starts a new episode, from seeds fixed by (seed, frames)."""
        self.collector.set_seed(episode_seed(self.seed, frames))
        forget_last_step(self.env)
        self.collector.reset()
        for hook in self.on_restart:
            hook()

    def next(self):
        if self._transition is not None:
            data = self._rollout_on_tensors()
        else:
            if self._iter is None:
                self._iter = iter(self.collector)
            data = next(self._iter)
        self._frames += data.numel()
        return data

    @torch.no_grad()
    def _rollout_on_tensors(self):
        """The Collector's rollout with the env stepped by ``tensor_transition`` and the policy's outputs from its
        tensor form: T times a ~ π(·|s_t) on the carried step, then the env's step and partial reset; done envs
        start new trajectory ids from the Collector's pool. The batch keeps the keys the Collector's buffers keep,
        and the carrier it checkpoints holds what its own loop's holds (tests/envs/test_lean_collector.py)."""
        c = self.collector
        carrier = carried_step(c)
        s, g, ids = carrier["observation"], carrier["episode_reward"], carrier["collector", "traj_ids"]
        batch = ids.shape
        no = torch.zeros(*batch, 1, dtype=torch.bool)  # carried steps are never done: done envs were reset
        root, nxt, traj = {}, {}, []  # key → the T steps' tensors, stacked once at the end
        with set_exploration_type(c.exploration_type):
            for _ in range(c.frames_per_batch):
                td = {"observation": s, "done": no, "terminated": no, "truncated": no, "episode_reward": g,
                      **self._sample(s)}  # what the policy writes into the step: a, log π, ...
                s_next, r, terminated, truncated, s = self._transition(td["action"])
                done = terminated | truncated
                g_next = g + r  # G as RewardSum sums it
                for key, value in td.items():
                    root.setdefault(key, []).append(value)
                for key, value in (("observation", s_next), ("reward", r), ("done", done),
                                   ("terminated", terminated), ("truncated", truncated), ("episode_reward", g_next)):
                    nxt.setdefault(key, []).append(value)
                traj.append(ids)
                g = torch.where(done, 0.0, g_next)
                if done.any():
                    ended = done.reshape(batch)
                    ids = ids.masked_scatter(ended, new_trajectory_ids(c, int(ended.sum())))
        # the carried step, as step_mdp leaves it: the last step's policy outputs beside s, G and the ids
        set_carried_step(c, unchecked_td(
            {**{k: v[-1] for k, v in root.items()}, "observation": s, "done": no, "terminated": no.clone(),
             "truncated": no.clone(), "episode_reward": g,
             "collector": unchecked_td({"traj_ids": ids}, batch)}, batch))
        kept = kept_keys(c)  # what the Collector's preallocated buffers hold: it drops the rest
        kept = root.keys() if kept is None else kept
        t = len(batch)  # [N, T]: time after the envs' dims, named as the Collector names it
        data = TensorDict({**{k: torch.stack(v, t) for k, v in root.items() if k in kept},
                           "collector": {"traj_ids": torch.stack(traj, t)},
                           "next": {k: torch.stack(v, t) for k, v in nxt.items()}},
                          batch_size=(*batch, len(traj))).refine_names(..., "time")
        count_batch(c, data.numel())
        return postprocess(c, data)  # (as the Collector's iterator: private keys dropped)

    @staticmethod
    def frames(data) -> int:
        return data.numel()

    @staticmethod
    def episode_returns(data) -> list[float]:
        """Raw returns of the training episodes that ended in ``data``."""
        done = data["next", "done"].squeeze(-1)
        return data["next", "episode_reward"].squeeze(-1)[done].tolist() if done.any() else []

    def state_dict(self) -> dict:
        collector = dict(self.collector.state_dict())
        collector.pop("policy_state_dict", None)  # the policy is checkpointed with the loss
        return {"frames": self._frames, "collector": collector, "carrier": carried_step(self.collector).clone(),
                "envs": get_env_state(self.env)}

    def load_state_dict(self, state: dict) -> None:
        self._frames = state["frames"]
        self.collector.load_state_dict(state["collector"], strict=False)
        if state["envs"] is None:  # not savable: new episodes, the same ones an earlier resume would have started
            self.restart(self._frames)
            return
        set_env_state(self.env, state["envs"])
        set_carried_step(self.collector, state["carrier"].clone())
        if "traj_pool" in state["collector"]:  # load_state_dict drew ids for a fresh carrier: take them back
            load_trajectory_pool(self.collector, state["collector"]["traj_pool"])
        forget_last_step(self.env)

    def close(self) -> None:
        self.collector.shutdown()


EPISODE_STATS = ("rooms_visited",)  # per-episode counters an env may report (Montezuma's Revenge), read at the end


def evaluation_why_not(policy, env, *, video: bool = False) -> str | None:
    """Why an evaluation of ``policy`` on ``env`` cannot run on tensors (None: it can)."""
    if video:
        return "videos are rendered through TorchRL's env steps (--save-video)"
    if not hasattr(tensor_form(policy), "act"):
        return (f"the evaluation policy ({type(policy).__name__}) declares no tensor form to act by "
                "(modules/tensor_form.py)")
    return tensor_steps_why_not(env, train=False)


@torch.no_grad()
def evaluate(policy, env, episodes: int, *, seed: int, video: list | None = None,
             stats: dict | None = None, device: torch.device | None = None, fast: bool = True) -> list[float]:
    """Returns of the first episode of each of ``env``'s ``episodes`` envs, acting deterministically.

    ``env`` is reseeded, so an evaluation depends only on the policy and ``seed``; the global RNG is left
    untouched (an ε > 0 evaluation policy and the env's seeding draw from a forked stream), so how
    often a run evaluates never changes its training. ``video`` collects env 0's frames; ``stats`` gets the
    episodes' final values of the EPISODE_STATS the env reports. ``device``: where the policy's parameters are
    (its input goes there, the action comes back to the CPU env). ``fast`` (default): where
    ``evaluation_why_not`` finds nothing against it, the env steps and the policy's actions run on tensors
    (its tensor form): the same episodes; False: always TorchRL's env steps and TensorDict calls.
    """
    fast = fast and evaluation_why_not(policy, env, video=video is not None) is None
    returns = torch.full((episodes,), float("nan"))
    finished = torch.zeros(episodes, dtype=torch.bool)
    # Inside the fork: TorchRL's set_seed and reset draw from the global RNG, which training owns.
    with torch.random.fork_rng(), set_exploration_type(ExplorationType.DETERMINISTIC):
        torch.manual_seed(seed)
        env.set_seed(seed)
        forget_last_step(env)
        td = env.reset()
        if fast:  # the same episodes without TensorDicts (env steps and policy calls: most of an evaluation)
            return _evaluate_on_tensors(on_device_act(tensor_form(policy).act, device), tensor_step(env),
                                        td["observation"], returns, finished)
        if device is not None and device.type != "cpu":
            policy = on_device(policy, device)
        while not finished.all():
            if video is not None and not finished[0]:
                video.append(vector_env(env).envs[0].render())
            td, td_next = env.step_and_maybe_reset(policy(td))
            done = td["next", "done"].reshape(episodes) & ~finished
            returns[done] = td["next", "episode_reward"].reshape(episodes)[done]
            for key in EPISODE_STATS if stats is not None else ():
                if key in td["next"].keys():
                    stats.setdefault(key, torch.full((episodes,), float("nan")))[done] = (
                        td["next", key].reshape(episodes)[done].float())
            finished |= done
            td = td_next
    return returns.tolist()


def _evaluate_on_tensors(act, step, obs, returns, finished) -> list[float]:
    """evaluate()'s loop over ``tensor_step`` and the policy's ``act`` on tensors: G = Σ r summed as RewardSum
    sums it (float32, from 0 after a done)."""
    n = len(returns)
    g = torch.zeros(n, 1)
    while not finished.all():
        obs, reward, done = step(act(obs))
        g = g + reward
        new = done.reshape(n) & ~finished
        returns[new] = g.reshape(n)[new]
        finished |= new
        g = g.masked_fill(done, 0.0)
    return returns.tolist()


def on_device_act(act, device: torch.device | None):
    """``act`` (observation → action) for a policy on ``device``: the observation goes there, the action back."""
    if device is None or device.type == "cpu":
        return act
    return lambda obs: act(obs.to(device)).to("cpu")


def on_device(policy, device: torch.device):
    """``policy`` acting on CPU env steps: the step goes to ``device``, the action comes back to the CPU."""
    def act(td):
        return policy(td.to(device)).to("cpu")
    return act


class ReturnEvaluator:
    """The run loop's ``evaluate``: mean, min and max return of ``episodes`` deterministic episodes.

    Evaluation k is seeded by (seed, k), so evaluations differ from each other but a resumed run repeats them.
    ``before()`` runs first (e.g. to give the evaluation env the training observation statistics)."""

    def __init__(self, policy, env, *, episodes: int, seed: int, video: bool = False, before=None,
                 device: torch.device | None = None):
        self.policy, self.env, self.episodes, self.seed = policy, env, episodes, seed
        self.video, self.before, self.device = video, before, device
        self.fast = False  # until the run decides (use_fast_path)

    def fast_path_why_not(self) -> str | None:
        return evaluation_why_not(self.policy, self.env, video=self.video)

    def use_fast_path(self, on: bool) -> None:
        self.fast = on

    def __call__(self, k: int) -> dict:
        if self.before is not None:
            self.before()
        frames, stats = [] if self.video else None, {}
        returns = evaluate(self.policy, self.env, self.episodes, seed=self.seed * 1_000_003 + 7_919 * (k + 1),
                           video=frames, stats=stats, device=self.device, fast=self.fast)
        out = {"return": float(np.mean(returns)), "return_min": min(returns), "return_max": max(returns)}
        out.update({key: float(v.mean()) for key, v in stats.items()})  # e.g. rooms visited per episode
        if frames:
            out["video"] = frames
        return out
