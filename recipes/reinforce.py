"""Chapter 9.3: REINFORCE, the Monte Carlo policy gradient.

    python -m recipes.reinforce                      # CartPole-v1, CPU settings (a few minutes)
    python -m recipes.reinforce --preset book        # the book's settings: 1 env, lr 2e-4, 1M steps

Algorithm (book 9.3), for each complete episode s_0, a_0, r_1, ..., s_T acted by π_θ:
    G_t = Σ_k γ^k r_{t+k+1}                                  (the Monte Carlo return)
    θ ← θ + lr Σ_t γ^t G_t ∇θ log π_θ(a_t|s_t)               (loss −γ^t G_t log π_θ(a_t|s_t))

Every batch updates θ once on all the episodes that ended in it (the book: one update per episode).
"""

from __future__ import annotations

from modules.pg_losses import PolicyGradientLoss, gamma_t
from modules.returns import discounted_returns
from recipes.common.config import main
from recipes.common.on_policy import MonteCarloPGConfig as Config
from recipes.common.on_policy import train as train_on_policy


def estimate(cfg: Config, data, loss) -> None:
    """A_t = γ^t G_t over whole episodes (no critic)."""
    done = data["next", "done"]
    g = discounted_returns(data["next", "reward"], cfg.gamma, done=done, time_dim=-2)  # G_t
    data["advantage"] = g * gamma_t(done, cfg.gamma) if cfg.discount_weight else g


def make_loss(cfg: Config, actor, critic):
    return PolicyGradientLoss(actor, entropy_coef=cfg.entropy_coef)


def train(cfg: Config, *, make_loss=make_loss, estimate=estimate) -> dict:
    return train_on_policy(cfg, recipe="reinforce", make_loss=make_loss, estimate=estimate, episodes=True,
                           critic=False)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
