"""Chapter 6: one-step semi-gradient Q-learning with a linear Q on tile-coded CartPole states.

    python -m recipes.linear_q                         # CartPole-v1, CPU settings
    python -m recipes.linear_q --preset book           # the book's settings: 1 env, α 0.0025, 1M steps
    python -m recipes.linear_q --env MountainCar-v0    # any env with a bounded (or CartPole's) observation range

Algorithm (book 6.x), with Q(s, a; w) = Σ_{i ∈ tiles(s)} w[i, a] (8 tilings × 16 tiles, modules/tile_coding.py):
    for each step: a ~ ε-greedy(Q(s, ·; w)); observe r, s'
    δ_t = r + γ (1 − terminated) max_a' Q(s', a'; w) − Q(s_t, a_t; w)
    w ← w + α δ_t ∇_w Q(s_t, a_t; w)        (∇_w Q = x(s_t, a_t): each active tile's weight gets α δ_t)

This is recipes/dqn.py with three components swapped: the network (the linear tile-coded Q), the optimiser
(plain SGD) and no replay or target network (--no-replay --no-target-network are the defaults here). DQNLoss's
l2 loss is the batch mean of δ², whose gradient is −(2/B) Σ_b δ_b x_b, so the SGD learning rate is α·B/2:
one step then adds α Σ_b δ_b x_b, the book's per-transition update summed over the B = frames_per_batch
transitions of a batch (all computed with the same w, which is what batching the 8 envs costs).

The CPU defaults differ from the book's in α (0.01, not 0.0025), 8 batched envs with one update per 32
transitions (not one env and an update per step), ε decaying over 20k frames (not 1e5) and 100k frames in all.

Expected: the CPU defaults end their 100k frames with CartPole solved (tests/recipes/test_final_returns.py,
per seed in docs/results/). Book (1M steps, 5 seeds): final training return 468.3 (438.6–492.9).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import torch

from modules.tile_coding import LinearQ, tile_coded_q
from recipes import dqn
from recipes.common.config import check_int, main
from envs.errors import ConfigError


# The book's linear_q_cartpole.py: one env, an update after every step, 50 iterations × 2e4 steps.
BOOK = dict(num_envs=1, frames_per_batch=1, lr=0.0025, gamma=0.99, epsilon_start=1.0, epsilon_end=0.05,
            epsilon_decay_frames=100_000, total_frames=1_000_000, eval_every=20_000, checkpoint_every=100_000,
            lr_anneal=False)


@dataclass
class Config(dqn.Config):
    env: str = "CartPole-v1"
    """gymnasium id with discrete actions: CartPole-v1 (the book's ranges) or a bounded one, e.g. MountainCar-v0"""
    preset: Literal["cpu", "book"] = "cpu"
    """cpu: settings that learn CartPole in a short CPU run; book: the book's settings for every option not
    given"""
    replay: bool = False
    """experience replay D (off: learn online from each batch of transitions, as the book's linear Q-learning)"""
    target_network: bool = False
    """bootstrap from a periodically copied w⁻ (off: from w itself, as the book)"""
    lr: float = 0.01
    """α: step size of w ← w + α δ_t ∇_w Q(s_t, a_t), per transition (the SGD learning rate is α·B/2, B the
    transitions per update; the book: 0.0025)"""
    learning_starts: int = 0
    """frames before the first update (the book learns from the first step)"""
    frames_per_batch: int = 32
    """frames collected between updates; each update uses all of them (a multiple of num_envs)"""
    update_every: int = 1
    """with --replay: environment frames per gradient update"""
    epsilon_start: float = 1.0
    """ε of the behaviour policy at the start"""
    epsilon_end: float = 0.05
    """ε after the decay"""
    epsilon_decay_frames: int = 20_000
    """frames over which ε falls linearly from epsilon_start to epsilon_end"""
    loss: Literal["l2", "huber"] = "l2"
    """l2: the book's update w ← w + α δ_t ∇_w Q (huber clips δ_t to ±1)"""
    max_grad_norm: float | None = None
    """must stay none: the gradients are sparse (and the book does not clip)"""
    num_tilings: int = 8
    """tilings of the tile coder (the book: 8)"""
    num_tiles: int = 16
    """tiles per dimension in each tiling (the book: 16)"""
    total_frames: int = 100_000
    eval_every: int = 10_000

    PRESETS: ClassVar = {"book": {"classic control": BOOK}}

    def preset_values(self) -> dict:
        return BOOK if self.preset == "book" else {}  # whatever the env; the evaluation stays greedy

    def validate(self) -> None:
        super().validate()
        check_int(self, "num_tilings")
        check_int(self, "num_tiles")
        if self.max_grad_norm is not None:
            raise ConfigError("max_grad_norm", self.max_grad_norm,
                              "linear Q-learning takes sparse gradients, which cannot be clipped; leave it none")



# --- the swapped components ----------------------------------------------------------------------
def make_network(cfg: Config, env, num_actions: int) -> LinearQ:
    """Q(s, ·; w) = Σ_{i ∈ tiles(s)} w[i, ·], w = 0 at the start."""
    return tile_coded_q(cfg.env, cfg.num_tilings, cfg.num_tiles, num_actions)


def transitions_per_update(cfg: Config) -> int:
    return cfg.batch_size if cfg.replay else cfg.frames_per_batch


def make_optimizer(cfg: Config, params) -> torch.optim.Optimizer:
    """Plain SGD with lr = α·B/2, so that a step on mean_b δ_b² is w ← w + α Σ_b δ_b ∇_w Q(s_b, a_b)."""
    return torch.optim.SGD(params, lr=cfg.lr * transitions_per_update(cfg) / 2)


def train(cfg: Config, **components) -> dict:
    components = {"make_network": make_network, "make_optimizer": make_optimizer, **components}
    return dqn.train(cfg, recipe="linear_q", **components)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
