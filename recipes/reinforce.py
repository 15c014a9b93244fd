"""Chapter 9.3: REINFORCE, the Monte Carlo policy gradient.

    python -m recipes.reinforce                      # CartPole-v1, CPU settings (a few minutes)
    python -m recipes.reinforce --preset book        # the book's settings: 1 env, lr 2e-4, 1M steps

Algorithm (book 9.3), for each complete episode s_0, a_0, r_1, ..., s_T acted by π_θ:
    G_t = Σ_k γ^k r_{t+k+1}                                  (the Monte Carlo return)
    θ ← θ + lr Σ_t γ^t G_t ∇θ log π_θ(a_t|s_t)               (loss −γ^t G_t log π_θ(a_t|s_t))

Every batch updates θ once on all the episodes that ended in it (the book: one update per episode).
"""

from __future__ import annotations

from dataclasses import dataclass

from modules.pg_losses import PolicyGradientLoss, gamma_t, mc_returns
from recipes.common.config import main
from recipes.common.on_policy import PGConfig
from recipes.common.on_policy import train as train_on_policy

BOOK = dict(num_envs=1, lr=2e-4, value_lr=5e-4, hidden=(64, 64), activation="relu", normalize_advantage=False,
            max_grad_norm=None, rollout_len=64, total_frames=1_000_000, eval_every=20_000)


@dataclass
class Config(PGConfig):
    discount_weight: bool = True
    """weight step t by γ^t, as the book's pseudocode (--no-discount-weight: G_t alone, the common practice)"""
    lr: float = 2e-3
    rollout_len: int = 128


def estimate(cfg: Config, data, loss) -> None:
    """A_t = γ^t G_t over whole episodes (no critic)."""
    done = data["next", "done"]
    g = mc_returns(data["next", "reward"], done, cfg.gamma)  # G_t
    data["advantage"] = g * gamma_t(done, cfg.gamma) if cfg.discount_weight else g


def make_loss(cfg: Config, actor, critic):
    return PolicyGradientLoss(actor, entropy_coef=cfg.entropy_coef)


def train(cfg: Config, *, make_loss=make_loss, estimate=estimate) -> dict:
    return train_on_policy(cfg, recipe="reinforce", make_loss=make_loss, estimate=estimate, episodes=True,
                           critic=False, book=lambda c: BOOK)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
