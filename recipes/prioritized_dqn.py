"""Chapter 8.2: prioritized experience replay (proportional, with the Double DQN target).

    python -m recipes.prioritized_dqn                              # CartPole-v1, CPU settings
    python -m recipes.prioritized_dqn --env ALE/Riverraid-v5 --preset book

Transition i is sampled with P(i) = p_i^α / Σ_k p_k^α, p_i = |δ_i| (+ a small ε); new transitions get the largest
priority seen so far. Each sample's loss is weighted by w_i = (N · P(i))^−β / max_k w_k, with β annealed from
β_0 to 1 over the run. (The book's shipped code casts w to bool, which disables the correction; we do not.)
The only change from recipes/double_dqn.py is the replay buffer plus its priority update after each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchrl.data import TensorDictPrioritizedReplayBuffer

from envs.gym_envs import is_atari
from recipes import double_dqn, dqn
from recipes.common.config import check_int, check_unit, main


@dataclass
class Config(double_dqn.Config):
    alpha: float = 0.6
    """α: how strongly priorities shape sampling (0 = uniform)"""
    beta_start: float = 0.4
    """β_0: importance-sampling correction at the start; β rises linearly to 1 over --beta-frames"""
    beta_frames: int | None = None
    """frames over which β rises from β_0 to 1 (default: --total-frames; give it to --resume a run with more frames)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.beta_frames is None:  # resolved here so that config.json and the checkpoint record it
            self.beta_frames = self.total_frames

    def validate(self) -> None:
        super().validate()
        check_unit(self, "alpha")
        check_unit(self, "beta_start")
        if self.beta_frames is not None:
            check_int(self, "beta_frames")


def make_buffer(cfg: Config, run_dir):
    if is_atari(cfg.env):
        from modules.frame_replay import FrameStackReplay

        return FrameStackReplay(cfg.buffer_size, cfg.num_envs, batch_size=cfg.batch_size, prioritized=True,
                                alpha=cfg.alpha, beta=cfg.beta_start,
                                scratch_dir=run_dir / "replay" if cfg.buffer_storage == "memmap" else None)
    return TensorDictPrioritizedReplayBuffer(alpha=cfg.alpha, beta=cfg.beta_start,
                                             storage=dqn.replay_storage(cfg, run_dir), batch_size=cfg.batch_size,
                                             priority_key="td_error")


def draw_minibatches(buffer, batch_size: int, k: int):
    """One minibatch per update, each drawn after the previous update has changed the priorities."""
    return (buffer.sample(batch_size) for _ in range(k))


def update_priorities(cfg: Config, buffer, sample, frames: int) -> None:
    """p_i ← |δ_i| for the sampled transitions (DQNLoss wrote δ² into "td_error"); anneal β toward 1."""
    sample.set("td_error", sample.get("td_error").sqrt())
    buffer.update_tensordict_priority(sample if sample.device in (None, torch.device("cpu")) else sample.cpu())
    buffer.sampler.beta = cfg.beta_start + min(1.0, frames / cfg.beta_frames) * (1.0 - cfg.beta_start)


def train(cfg: Config, **components) -> dict:
    components = {"make_loss": double_dqn.make_loss, "make_buffer": make_buffer, "draw_minibatches": draw_minibatches,
                  "after_update": update_priorities, **components}
    return dqn.train(cfg, recipe="prioritized_dqn", **components)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
