"""Chapter 5: Q-learning, off-policy TD control (Table 5.3).

    python -m recipes.q_learning                        # service dog, γ 0.9, α 0.01, ε 1 → 0.01, 100 runs × 5 budgets
    python -m recipes.q_learning --env FrozenLake-v1 --gamma 0.99 --num-updates 200000 --alpha 0.1

Expected (book Table 5.3): V = max_a Q reaches V* = {6.2, 8.0, 10, 7.2} by 20000 updates. All 500 runs
step together as one tensor computation, where the book's code runs them one at a time
(docs/results/tabular_speed.json).
"""

from __future__ import annotations

from dataclasses import dataclass

from modules.tabular import td
from recipes.common.config import main
from recipes.common.tabular import TDControlConfig, td_control


@dataclass
class Config(TDControlConfig):
    pass


def train(cfg: Config) -> dict:
    # Q(S,A) ← Q(S,A) + α [R + γ max_a Q(S',a) − Q(S,A)]   (modules/tabular/td.py: q_learning)
    return td_control(cfg, "q_learning", lambda mdp, runs: td.q_learning(mdp, cfg.gamma, cfg.alpha, runs), "Q-learning")


if __name__ == "__main__":
    main(Config, train, description=__doc__)
