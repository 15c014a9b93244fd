"""Chapter 11: proximal policy optimisation (PPO) with the clipped surrogate objective.

    python -m recipes.ppo                                   # CartPole-v1, CPU settings (about a minute)
    python -m recipes.ppo --env HalfCheetah-v5              # MuJoCo: Gaussian policy, observation normalisation
    python -m recipes.ppo --preset book                     # the book's CartPole settings (1 env, 1M steps)
    python -m recipes.ppo --env Ant-v5 --preset book        # the book's continuous settings (4M steps)
    python -m recipes.ppo --env ALE/Pong-v5 --preset book   # the book's Atari settings (shared Nature CNN)

Algorithm (book 11), every T steps of each env acted by π_θ_old:
    A_t = GAE(γ, λ), normalised over the batch;  value target = A_t + V(s_t)
    for K epochs, for each minibatch:
        ρ_t = π_θ(a_t|s_t) / π_θ_old(a_t|s_t)
        L^CLIP = −mean min(ρ_t A_t, clip(ρ_t, 1 − ε, 1 + ε) A_t)
        loss = L^CLIP + c_V (V(s_t) − target)² − c_H H(π_θ(·|s_t))
    ε decays linearly from clip_epsilon to clip_epsilon_end over the run (the book: 0.12 → 0.02)

Discrete, continuous and Atari action spaces come from the env's specs (modules/policies.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.utils import ValueEstimators

from envs.gym_envs import is_atari, is_mujoco
from modules.pg_losses import LeanClipPPOLoss
from recipes.common.config import check_unit, main
from recipes.common.on_policy import PGConfig, update_on_batch
from recipes.common.on_policy import estimate_advantage as estimate  # A_t by GAE(γ, λ) with the current V
from recipes.common.on_policy import VALUE_LOSS
from recipes.common.on_policy import train as train_on_policy

BOOK_CLASSIC = dict(num_envs=1, shared=True, hidden=(64, 64, 64), activation="relu", lr=2.5e-4, entropy_coef=0.01,
                    rollout_len=64, minibatch_size=64, epochs=4, gae_lambda=0.95, clip_epsilon=0.12,
                    clip_epsilon_end=0.02, total_frames=1_000_000, eval_every=20_000, lr_anneal=False)
BOOK_ATARI = dict(num_envs=1, lr=2.5e-4, entropy_coef=0.0025, rollout_len=128, minibatch_size=64, epochs=4,
                  gae_lambda=0.95, clip_epsilon=0.12, clip_epsilon_end=0.02, total_frames=7_500_000,
                  eval_every=250_000, checkpoint_every=250_000, lr_anneal=False)
BOOK_CONTINUOUS = dict(num_envs=1, shared=False, hidden=(64, 64), activation="tanh", lr=2e-4, value_lr=3e-4,
                       entropy_coef=0.1, rollout_len=2048, minibatch_size=1024, epochs=4, gae_lambda=0.95,
                       clip_epsilon=0.12, clip_epsilon_end=0.02, total_frames=4_000_000, eval_every=100_000,
                       eval_sample=True, lr_anneal=False)
# CPU settings for MuJoCo: 64 envs × 32 steps = 2048 frames per batch, 10 epochs of 64-frame minibatches with A_t
# re-estimated before each, rewards scaled by the return's std, lr annealed, no advantage standardisation
# (what they reach on HalfCheetah-v5 is in docs/results/); 64 envs also amortise TorchRL's per-step cost
CLASSIC = ("CartPole", "Acrobot", "MountainCar", "LunarLander")  # the book's discrete tasks; others: continuous
CPU_MUJOCO = dict(num_envs=64, rollout_len=32, minibatch_size=64, epochs=10, lr=3e-4, value_lr=3e-4,
                  entropy_coef=0.0, value_coef=0.25, clip_epsilon=0.2, clip_epsilon_end=0.2, reward_norm=True,
                  lr_anneal=True, recompute_advantage=True, normalize_advantage=False, total_frames=1_000_000,
                  eval_every=50_000)


@dataclass
class Config(PGConfig):
    preset: Literal["cpu", "book"] = "cpu"
    """cpu: CPU settings (on MuJoCo tasks: 64 envs × 32 steps, 10 epochs of 64-frame minibatches, A_t recomputed per
    epoch, lr 3e-4 annealed, ε 0.2, rewards scaled by the return's std, 1M steps); book: the book's settings for
    the env (classic, Atari or continuous); each for every option not given"""
    clip_epsilon: float = 0.2
    """ε of the clipped objective at the start"""
    clip_epsilon_end: float = 0.05
    """ε at the end of the run (linear decay; set equal to --clip-epsilon for a constant ε)"""
    gae_lambda: float = 0.95
    """λ of GAE"""
    loss_impl: Literal["lean", "torchrl"] = "lean"
    """lean: modules/pg_losses.LeanClipPPOLoss, TorchRL's ClipPPOLoss without its per-minibatch diagnostics (ESS,
    ratio statistics): the same losses and gradients, less work per gradient step; torchrl: ClipPPOLoss as is"""
    epochs: int = 4
    num_envs: int = 8
    rollout_len: int = 32
    minibatch_size: int | None = 64
    lr: float = 3e-4  # 1e-3 can collapse after solving CartPole
    value_lr: float = 1e-3
    entropy_coef: float = 0.01
    total_frames: int = 100_000  # CartPole is solved from the first evaluations (MuJoCo: 1M, CPU_MUJOCO)

    PRESETS: ClassVar = {"cpu": {"MuJoCo": CPU_MUJOCO},
                         "book": {"classic control": BOOK_CLASSIC, "Atari": BOOK_ATARI, "continuous": BOOK_CONTINUOUS}}

    def env_family(self) -> str:
        if is_atari(self.env):
            return "Atari"
        if self.preset == "cpu":
            return "MuJoCo" if is_mujoco(self.env) else "classic control"
        return "classic control" if self.env.startswith(CLASSIC) else "continuous"

    def validate(self) -> None:
        super().validate()
        check_unit(self, "gae_lambda")
        check_unit(self, "clip_epsilon", open_low=True)
        check_unit(self, "clip_epsilon_end")


def clip_epsilon(cfg: Config, frames: int) -> float:
    """ε after ``frames`` frames: linear from clip_epsilon to clip_epsilon_end over total_frames."""
    progress = min(frames / cfg.total_frames, 1.0)
    return cfg.clip_epsilon + progress * (cfg.clip_epsilon_end - cfg.clip_epsilon)


def make_loss(cfg: Config, actor, critic) -> ClipPPOLoss:
    loss_cls = LeanClipPPOLoss if cfg.loss_impl == "lean" else ClipPPOLoss
    loss = loss_cls(actor, critic, clip_epsilon=cfg.clip_epsilon, entropy_bonus=cfg.entropy_coef > 0,
                    entropy_coeff=cfg.entropy_coef, critic_coeff=cfg.value_coef,
                    loss_critic_type=VALUE_LOSS[cfg.value_loss])
    loss.make_value_estimator(ValueEstimators.GAE, gamma=cfg.gamma, lmbda=cfg.gae_lambda)
    return loss


def set_clip(cfg: Config, loss: ClipPPOLoss, frames: int) -> None:
    loss.clip_epsilon.fill_(clip_epsilon(cfg, frames))


def update(cfg: Config, data, loss: ClipPPOLoss, optim, frames: int, *, check=None, shard=None) -> dict:
    """PPO's update on one batch [N, T] (e.g. one a learner received from actors): ε set for ``frames``, then
    K epochs of minibatch steps with A_t estimated by GAE (re-estimated per epoch with --recompute-advantage);
    ``shard=(rank, k)``: learner ``rank`` of k data-parallel ones (recipes/distributed_ppo.py)."""
    set_clip(cfg, loss, frames)
    return update_on_batch(cfg, data, loss, optim, estimate=estimate, check=check, shard=shard)


def train(cfg: Config, *, make_loss=make_loss, estimate=estimate, before_update=set_clip, **components) -> dict:
    """Trains and returns the summary; a variant may swap the loss, the advantage estimate, the clip-ε schedule
    ``before_update(cfg, loss, frames)`` or any component of on_policy.train."""
    return train_on_policy(cfg, recipe="ppo", make_loss=make_loss, estimate=estimate, before_update=before_update,
                           **components)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
