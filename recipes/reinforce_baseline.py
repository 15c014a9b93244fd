"""Chapter 9.4: REINFORCE with a learned state-value baseline b(s) = V_w(s).

    python -m recipes.reinforce_baseline                 # CartPole-v1, CPU settings (a few minutes)
    python -m recipes.reinforce_baseline --preset book   # the book's: 1 env, π lr 2e-4, V lr 5e-4, 1M steps

Algorithm (book 9.4), for each complete episode acted by π_θ:
    δ_t = G_t − V_w(s_t)                                     (the advantage of a_t over the baseline)
    w ← w + lr_w δ_t ∇w V_w(s_t)                             (V fits the Monte Carlo return)
    θ ← θ + lr_θ γ^t δ_t ∇θ log π_θ(a_t|s_t)

The baseline lowers the variance of the gradient without biasing it. Same loop as reinforce.py; TorchRL's
ReinforceLoss gives −log π · δ and the value loss (V_w − G_t)².
"""

from __future__ import annotations

from dataclasses import dataclass

from torchrl.objectives import ReinforceLoss

from modules.pg_losses import gamma_t
from modules.returns import discounted_returns
from recipes.common.config import main
from recipes.common.on_policy import MonteCarloPGConfig
from recipes.common.on_policy import VALUE_LOSS
from recipes.common.on_policy import train as train_on_policy


@dataclass
class Config(MonteCarloPGConfig):
    # unweighted steps (G_t, not γ^t G_t) solve CartPole on seeds where the γ^t-weighted ones end short of it.
    # The book preset keeps the book's weighting.
    discount_weight: bool = False


def estimate(cfg: Config, data, loss) -> None:
    """value_target = G_t; A_t = γ^t (G_t − V_w(s_t))."""
    done = data["next", "done"]
    g = discounted_returns(data["next", "reward"], cfg.gamma, done=done, time_dim=-2)
    data["value_target"] = g
    delta = g - loss.critic_network(data.clone(False))["state_value"]
    data["advantage"] = delta * gamma_t(done, cfg.gamma) if cfg.discount_weight else delta


def make_loss(cfg: Config, actor, critic):
    return ReinforceLoss(actor, critic, loss_critic_type=VALUE_LOSS[cfg.value_loss])


def train(cfg: Config, *, make_loss=make_loss, estimate=estimate) -> dict:
    return train_on_policy(cfg, recipe="reinforce_baseline", make_loss=make_loss, estimate=estimate,
                           episodes=True)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
