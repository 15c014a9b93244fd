"""Chapters 9.5-9.6: advantage actor-critic, with an optional entropy bonus.

    python -m recipes.actor_critic                         # CartPole-v1, CPU settings
    python -m recipes.actor_critic --entropy-coef 0.1      # 9.6: with the entropy bonus
    python -m recipes.actor_critic --preset book           # the book's: 1 env, 64-step updates, 1M steps
    python -m recipes.actor_critic --env ALE/Pong-v5 --preset book   # shared Nature CNN, entropy 0.025, T 128

Algorithm (book 9.5), every T steps of each env acted by π_θ:
    δ_t = r_{t+1} + γ (1 − terminated) V_w(s_{t+1}) − V_w(s_t)       (TD error)
    A_t = Σ_k (γλ)^k δ_{t+k}   (λ = 1: the discounted sum of TD errors to the batch end, bootstrapped there)
    loss = −A_t log π_θ(a_t|s_t) + c_V (V_w(s_t) − (A_t + V_w(s_t)))² − c_H H(π_θ(·|s_t))

TorchRL pieces: A2CLoss for the loss, GAE(λ) for A_t. chapter 10 (actor_critic_continuous.py) is the same
recipe with a Gaussian policy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from torchrl.objectives import A2CLoss
from torchrl.objectives.utils import ValueEstimators

from envs.gym_envs import is_atari
from recipes.common.config import check_unit, main
from recipes.common.on_policy import PGConfig
from recipes.common.on_policy import estimate_advantage as estimate  # A_t by GAE(γ, λ) with the current V
from recipes.common.on_policy import VALUE_LOSS
from recipes.common.on_policy import train as train_on_policy

BOOK_CLASSIC = dict(num_envs=1, lr=2e-4, value_lr=5e-4, hidden=(64, 64), activation="relu", rollout_len=64,
                    entropy_coef=0.0, gae_lambda=1.0, max_grad_norm=None, total_frames=1_000_000, eval_every=20_000,
                    lr_anneal=False)
# Pong: 30M emulator frames = 7.5M agent steps; life loss is terminal for learning (always, on Atari)
BOOK_ATARI = dict(num_envs=1, lr=2.5e-4, entropy_coef=0.025, value_coef=0.5, rollout_len=128, gae_lambda=1.0,
                  max_grad_norm=None, total_frames=7_500_000, eval_every=250_000, checkpoint_every=250_000,
                  lr_anneal=False)


@dataclass
class Config(PGConfig):
    gae_lambda: float = 1.0
    """λ of the advantage estimate Σ (γλ)^k δ_{t+k} (1: the book's discounted sum of TD errors)"""
    num_envs: int = 8
    rollout_len: int = 16
    lr: float = 3e-4  # 1e-3 can fall away from 500 after solving CartPole
    value_lr: float = 1e-3
    entropy_coef: float = 0.01
    total_frames: int = 400_000  # 200k left some seeds short of solved; 400k ends solved

    PRESETS: ClassVar = {"book": {"classic control": BOOK_CLASSIC, "Atari": BOOK_ATARI}}

    def env_family(self) -> str:
        return "Atari" if is_atari(self.env) else "classic control"

    def validate(self) -> None:
        super().validate()
        check_unit(self, "gae_lambda")


def make_loss(cfg: Config, actor, critic) -> A2CLoss:
    loss = A2CLoss(actor, critic, entropy_bonus=cfg.entropy_coef > 0, entropy_coeff=cfg.entropy_coef,
                   critic_coeff=cfg.value_coef, loss_critic_type=VALUE_LOSS[cfg.value_loss])
    loss.make_value_estimator(ValueEstimators.GAE, gamma=cfg.gamma, lmbda=cfg.gae_lambda)
    return loss


def train(cfg: Config, *, recipe: str = "actor_critic", continuous_only: bool = False, make_loss=make_loss,
          estimate=estimate, **components) -> dict:
    """Trains and returns the summary; a variant passes its own ``make_loss(cfg, actor, critic)``,
    ``estimate(cfg, data, loss)`` or any component of on_policy.train (chapter 10 passes continuous_only)."""
    return train_on_policy(cfg, recipe=recipe, make_loss=make_loss, estimate=estimate,
                           continuous_only=continuous_only, **components)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
