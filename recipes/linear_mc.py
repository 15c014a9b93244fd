"""Chapter 6: every-visit Monte Carlo control with a linear action-value function Q(s, a; w) = wᵀx(s, a).

    python -m recipes.linear_mc                          # CartPole-v1, tile coding, CPU settings (about 1 minute)
    python -m recipes.linear_mc --preset book            # the book's CartPole settings: 1 env, α 0.0025, 1M steps
    python -m recipes.linear_mc --env service-dog        # the book's dog MDP, one-hot(s) ⊕ one-hot(a), 10 runs

Algorithm (book 6.x):
    repeat: generate an episode S_0, A_0, R_1, …, S_T with the ε-greedy policy of Q(·, ·; w)
            for t = 0 … T−1 (every visit):  G_t = R_{t+1} + γ G_{t+1}
                w ← w + α (G_t − Q(S_t, A_t; w)) ∇_w Q(S_t, A_t; w)        (∇_w Q = x(S_t, A_t))

Features x(s, a):
    CartPole-v1 (or another env with a bounded observation): the book's tile coding, 8 tilings × 16 tiles,
        one weight per (tile, action) — the same LinearQ as recipes/linear_q.py (modules/tile_coding.py:
        tile_coded_q). Episodes come from a TorchRL Collector over 8 batched envs; each env's steps wait in an
        EpisodeBatcher (modules/episodes.py) until its episode ends, then G_t = discounted_returns(R) and the
        update runs over that episode.
    service-dog (or student, casino, max-bias): one-hot(s) ⊕ one-hot(a), the book's features, so
        Q(s, a) = w_s + w_a cannot represent Q* exactly; --features state-action uses one-hot(s, a) instead
        (linear in a tabular code, so it is tabular every-visit MC with a constant step size). The runs are
        batched; budgets are prefixes of one run of max(num_episodes) episodes (the same distribution as
        separate runs, since ε decays per step and not per budget). Finite MDPs take the book's dog settings
        γ 0.9, α 0.01, ε 1 → 0.05 over 5000 steps for every option not given.

The update is sequential over t, as in the book: with tile coding, consecutive states share most tiles, and
summing an episode's 500 updates computed from one w would move a shared weight up to 500·α·δ at once.

Expected: CartPole, CPU defaults (α 0.01 decayed to 0 over the run, truncated episodes bootstrapped), 200k
frames: the final evaluation solves CartPole (≥ 475; tests/recipes/test_final_returns.py, per seed in
docs/results/). Book (α 0.0025 constant, 1M steps, 5 seeds): final training return 437.4 (395.7–465.2).
Service dog, 10 runs, V(s) = max_a Q(s, a) beside V* = 6.2, 8.0, 10, 7.2: after 10000 episodes a little below
V*, since ε stays 0.05, as the book's procedure re-run ends (tests/recipes/test_linear_recipes.py).
w_s + w_a cannot fit every action's value, but V needs only each state's greedy action, and each state has its
own w_s. The book's 100-episode row (3.74, 6.56, 9.34, 4.08) is higher than ours because its agent carries on
across its 10 "runs" and 3 budgets, so that row averages agents after 100 … 1000 episodes; our runs are
independent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal

import torch
import tyro
from torchrl.modules import EGreedyModule

from envs.book_mdps import BOOK_MDPS
from envs.factory import check_mdp
from envs.gym_envs import make_gym_env, require_discrete
from modules.episodes import EpisodeBatcher, split_episodes
from modules.exploration import decay_epsilon, linear_epsilon
from modules.returns import discounted_returns
from modules.policies import epsilon_greedy as epsilon_greedy_policy
from modules.policies import q_value_actor
from modules.tabular.policies import epsilon_greedy
from modules.tile_coding import tile_coded_q
from recipes.common.config import check_int, check_positive, check_unit, main
from envs.errors import ConfigError
from recipes.common.collector_source import CollectorSource, ReturnEvaluator
from recipes.common.device import Device
from recipes.common.fast_path import FastPathOption
from recipes.common.learning import LearningConfig, Trainer, linear_decay
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import reference_values, report_budgets


# linear_mc_service_dog_mdp.py and linear_mc_cartpole.py (50 iterations × 2e4 steps, one env).
FINITE = dict(gamma=0.9, lr=0.01, epsilon_decay_frames=5_000)
BOOK_CARTPOLE = dict(num_envs=1, frames_per_batch=1, lr=0.0025, epsilon_decay_frames=100_000, total_frames=1_000_000,
                     eval_every=20_000, checkpoint_every=100_000, lr_anneal=False,
                     bootstrap_truncated=False)


@dataclass
class Config(FastPathOption, LearningConfig):
    env: str = "CartPole-v1"
    """CartPole-v1 (tile coding; or another gymnasium env with a bounded observation), or a finite MDP with
    one-hot features: service-dog, student, casino, max-bias"""
    preset: Literal["cpu", "book"] = "cpu"
    """cpu: settings that learn CartPole in minutes; book: the book's CartPole settings for every option not
    given (finite MDPs always use the book's dog settings)"""
    gamma: float = 0.99
    """discount factor γ (finite MDPs: 0.9)"""
    lr: float = 0.01
    """α: step size of w ← w + α (G_t − Q(S_t, A_t)) x(S_t, A_t) (the book's CartPole: 0.0025; finite MDPs:
    0.01)"""
    lr_anneal: bool = True
    """CartPole: decay α linearly to 0 over total_frames, so the final w is a settled one (the book: constant)"""
    bootstrap_truncated: bool = True
    """CartPole: an episode cut by the time limit (500 steps) is not an ending: its G_t gets the tail
    γ^{T−t} max_a Q(S_T, a; w) (the book: G_t stops at the cut, so a good policy's last states learn a return
    near 0 as if the pole had fallen)"""
    epsilon_start: float = 1.0
    """ε of the behaviour policy at the start"""
    epsilon_end: float = 0.05
    """ε after the decay"""
    epsilon_decay_frames: int = 50_000
    """agent steps over which ε falls linearly from epsilon_start to epsilon_end (finite MDPs: 5000)"""
    frames_per_batch: int = 64
    """CartPole: frames collected between updates (a multiple of num_envs); episodes that ended in them are learned"""
    num_tilings: int = 8
    """CartPole: tilings of the tile coder (the book: 8)"""
    num_tiles: int = 16
    """CartPole: tiles per dimension in each tiling (the book: 16)"""
    features: Literal["book", "state-action"] = "book"
    """finite MDPs: book = one-hot(s) ⊕ one-hot(a); state-action = one-hot(s, a) (tabular)"""
    num_episodes: tuple[int, ...] = (100, 1_000, 10_000)
    """finite MDPs: budgets, episodes per run; one table row each"""
    num_runs: int = 10
    """finite MDPs: independent runs averaged in the table (the book: 10)"""
    max_episode_steps: int = 1000
    """finite MDPs: episodes still running after this many steps are cut"""
    total_frames: int = 200_000
    eval_every: int = 10_000
    device: Annotated[Device, tyro.conf.Suppress] = "cpu"  # w is updated in place, on the CPU

    PRESETS: ClassVar = {"cpu": {"finite MDP": FINITE}, "book": {"finite MDP": FINITE, "gymnasium": BOOK_CARTPOLE}}

    def env_family(self) -> str:
        return "finite MDP" if self.env in BOOK_MDPS else "gymnasium"

    def validate(self) -> None:
        super().validate()
        self.check_fast_path()
        check_unit(self, "gamma")
        check_unit(self, "epsilon_start")
        check_unit(self, "epsilon_end")
        check_positive(self, "lr")
        for name in ("epsilon_decay_frames", "frames_per_batch", "num_tilings", "num_tiles", "num_episodes",
                     "num_runs", "max_episode_steps"):
            check_int(self, name)
        if self.epsilon_end > self.epsilon_start:
            raise ConfigError("epsilon_end", self.epsilon_end, f"must be <= --epsilon-start {self.epsilon_start}")
        if self.frames_per_batch % self.num_envs:
            raise ConfigError("frames_per_batch", self.frames_per_batch,
                              f"must be a multiple of --num-envs {self.num_envs}")


def train(cfg: Config) -> dict:
    return train_finite(cfg) if cfg.env in BOOK_MDPS else train_gym(cfg)


# --- CartPole: tile coding, episodes from a Collector ---------------------------------------------
def train_gym(cfg: Config) -> dict:
    cfg.validate()
    if cfg.features != "book":
        raise ConfigError("features", cfg.features, f"is for finite MDPs; {cfg.env} uses tile coding")
    num_actions = require_discrete(cfg.env, "linear_mc")
    seed_everything(cfg.seed)
    env = make_gym_env(cfg.env, num_envs=cfg.num_envs, seed=cfg.seed)
    eval_env = make_gym_env(cfg.env, num_envs=cfg.eval_episodes, seed=cfg.seed + 1, train=False, render=cfg.save_video)
    q_net = tile_coded_q(cfg.env, cfg.num_tilings, cfg.num_tiles, num_actions)  # Σ_{i ∈ tiles(s)} w[i, ·], w = 0
    actor = q_value_actor(q_net, env.action_spec)  # a = argmax_a Q(s, a; w)
    explore = EGreedyModule(env.action_spec, eps_init=cfg.epsilon_start, eps_end=cfg.epsilon_end,
                            annealing_num_steps=cfg.epsilon_decay_frames)
    policy = epsilon_greedy_policy(actor, explore)  # behaviour policy: ε-greedy in Q
    w = q_net.w.data  # w[tile, action]
    batcher = EpisodeBatcher()  # each env's unfinished episode, until it ends

    evaluate = ReturnEvaluator(actor, eval_env, episodes=cfg.eval_episodes, seed=cfg.seed, video=cfg.save_video)
    with Trainer("linear_mc", cfg, evaluate=evaluate) as tr:
        # an env restarted at a resume (one that cannot be saved) drops its unfinished episode
        source = CollectorSource(env, policy, frames_per_batch=cfg.frames_per_batch, seed=cfg.seed,
                                 on_restart=[batcher.clear])
        tr.track(q=q_net, explore=explore, episodes=batcher, source=source)
        tr.choose_paths(collection=source, evaluation=evaluate)  # --fast-path, once

        def V_cut(s: torch.Tensor) -> torch.Tensor:  # max_a Q(s, a; w), the value of a state cut by the time limit
            return w[q_net.coder(s)].sum(0).max()

        for data in tr.batches(source):
            decay_epsilon(explore, data.numel())
            finished = batcher.add(data)  # the episodes that ended in this batch, back to back, or None
            alpha = linear_decay(cfg.lr, tr.frames, cfg.total_frames) if cfg.lr_anneal else cfg.lr
            for ep in split_episodes(finished) if finished is not None else ():
                G = episode_returns(ep, cfg.gamma, V_cut if cfg.bootstrap_truncated else None)  # G_t, t = 0 … T−1
                a = ep["action"].argmax(-1) if ep["action"].dim() > 1 else ep["action"]  # one-hot → index
                tiles = q_net.coder(ep["observation"])  # [T, K] the active tiles of each S_t
                # ---- the update: w ← w + α (G_t − Q(S_t, A_t; w)) x(S_t, A_t), for t = 0 … T−1 in order ---
                for t in range(len(G)):
                    q = w[tiles[t], a[t]].sum()  # Q(S_t, A_t; w) = Σ of the K active weights
                    w[tiles[t], a[t]] += alpha * (G[t] - q)
                tr.updates += len(G)
            tr.log({"train/epsilon": explore.eps.item()})
        return tr.finish()


def episode_returns(ep, gamma: float, V_cut=None) -> torch.Tensor:
    """G_t, t = 0 … T−1, of one episode [T]. An episode cut by the time limit (truncated, not terminated) has not
    ended: with ``V_cut`` its returns carry the tail, G_{T−1} = R_T + γ V_cut(S_T); without, G stops at the cut."""
    R = ep["next", "reward"].reshape(-1).clone()  # R_1 … R_T
    cut = ep["next", "truncated"][-1].item() and not ep["next", "terminated"][-1].item()
    if cut and V_cut is not None:
        R[-1] += gamma * V_cut(ep["next", "observation"][-1])
    return discounted_returns(R, gamma)


# --- finite MDPs: one-hot features, batched over runs ----------------------------------------------
def feature_index(features: str, S: int, A: int):
    """(s, a) → indices of the active (= 1) entries of x(s, a), [..., k]."""
    if features == "book":
        return lambda s, a: torch.stack([s, S + a], -1), S + A  # one-hot(s) ⊕ one-hot(a)
    return lambda s, a: (s * A + a).unsqueeze(-1), S * A  # one-hot(s, a)


def train_finite(cfg: Config) -> dict:
    cfg.validate()
    env = BOOK_MDPS[cfg.env]()
    check_mdp(env, mrp=False)
    g = seed_everything(cfg.seed)
    S, A, R = env.num_states, env.num_actions, cfg.num_runs
    x_index, num_features = feature_index(cfg.features, S, A)
    all_pairs = x_index(torch.arange(S).unsqueeze(1).expand(S, A), torch.arange(A).expand(S, A))  # [S, A, k]
    w = torch.zeros(R, num_features, dtype=torch.float64)  # one w per run, 0 at the start
    steps = torch.zeros(R)  # agent steps so far, for ε's schedule
    runs = torch.arange(R)

    def Q_table() -> torch.Tensor:  # Q(s, a; w) for every pair, [R, S, A]
        return w[:, all_pairs].sum(-1)

    def act(s: torch.Tensor) -> torch.Tensor:  # ε-greedy in Q(s, ·; w), one action per run
        nonlocal t_episode
        eps = linear_epsilon((steps + t_episode) / cfg.epsilon_decay_frames, cfg.epsilon_start, cfg.epsilon_end)
        t_episode += 1  # ε decays per agent step, as the book's schedule
        return epsilon_greedy(Q_table()[runs, s], env.legal[s], eps, g)

    budgets, out = set(cfg.num_episodes), {}
    with Run("linear_mc", cfg, env=cfg.env) as run, run.progress(max(budgets), "episodes") as bar:
        for i in range(1, max(budgets) + 1):
            t_episode = 0
            ep = env.episodes(act, R, cfg.max_episode_steps, g)  # one episode per run
            G = discounted_returns(ep.rewards, cfg.gamma, ep.mask)  # G_t for every step, [R, T]
            # ---- the update: w ← w + α (G_t − Q(S_t, A_t; w)) x(S_t, A_t), for t = 0 … T−1 in order -------
            for t in range(ep.states.shape[1]):
                idx = x_index(ep.states[:, t], ep.actions[:, t])  # [R, k]
                q = w.gather(1, idx).sum(1)
                delta = torch.where(ep.mask[:, t], G[:, t] - q, 0.0)  # 0 for runs whose episode has ended
                w.scatter_add_(1, idx, (cfg.lr * delta).unsqueeze(1).expand_as(idx))
            steps += ep.mask.sum(1)
            bar.update(1)
            if i in budgets:
                out[i] = Q_table().mean(0)  # the book averages over runs; V(s) = max_a Q(s, a)
        run.print(f"linear MC control ({cfg.features} features), V(s) = max_a Q(s, a), {env.name}, γ = {cfg.gamma}, "
                  f"mean of {R} runs:")
        summary = report_budgets(run, env, out, label="episodes", reference=reference_values(env, cfg.gamma))
        return run.finish(**summary)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
