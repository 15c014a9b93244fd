"""Chapter 10: actor-critic for continuous actions, a Gaussian policy on MuJoCo.

    python -m recipes.actor_critic_continuous                          # InvertedPendulum-v5, CPU settings
    python -m recipes.actor_critic_continuous --env HalfCheetah-v5
    python -m recipes.actor_critic_continuous --env Ant-v5 --preset book   # the book's: 4M steps, 1 env

The policy is a Gaussian π_θ(a|s) = N(μ_θ(s), σ²) (modules/policies.py); observations are normalised by running
statistics and clipped to ±10, the evaluation env using the training statistics, frozen. The update is
actor_critic.py's (A2CLoss) with GAE λ 0.95 and an entropy bonus:
    A_t = Σ_k (γλ)^k δ_{t+k},  δ_t = r_{t+1} + γ (1 − terminated) V_w(s_{t+1}) − V_w(s_t)
    loss = −A_t log π_θ(a_t|s_t) + c_V (V_w(s_t) − (A_t + V_w(s_t)))² − c_H H(π_θ(·|s_t))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from recipes.actor_critic import Config as ActorCriticConfig
from recipes.actor_critic import train as train_actor_critic
from recipes.common.config import main

# Book ch 10: Humanoid 8M / Ant 4M steps; one full-batch update per 2048 steps; evaluation samples from π
BOOK = dict(num_envs=1, hidden=(64, 64), activation="tanh", lr=2e-4, value_lr=3e-4, gae_lambda=0.95,
            entropy_coef=0.1, rollout_len=2048, max_grad_norm=None, total_frames=4_000_000, eval_every=100_000,
            eval_sample=True, lr_anneal=False)


@dataclass
class Config(ActorCriticConfig):
    env: str = "InvertedPendulum-v5"
    """gymnasium id with a continuous (Box) action space: InvertedPendulum-v5, HalfCheetah-v5, Hopper-v5,
    Walker2d-v5, Ant-v5, Humanoid-v5"""
    gae_lambda: float = 0.95
    num_envs: int = 8
    rollout_len: int = 32
    lr: float = 3e-4
    value_lr: float = 1e-3
    entropy_coef: float = 0.0
    total_frames: int = 200_000

    PRESETS: ClassVar = {"book": {"continuous": BOOK}}

    def env_family(self) -> str:
        return "continuous"


def train(cfg: Config) -> dict:
    return train_actor_critic(cfg, recipe="actor_critic_continuous", continuous_only=True)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
