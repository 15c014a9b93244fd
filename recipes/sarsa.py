"""Chapter 5: SARSA, on-policy TD control (Table 5.2).

    python -m recipes.sarsa                             # service dog, γ 0.9, α 0.01, ε 1 → 0.01, 100 runs × 5 budgets
    python -m recipes.sarsa --env CliffWalking-v1 --gamma 1 --alpha 0.5 --num-updates 20000

Expected (book, 50000 updates): room1 6.12, room2 7.96, room3 10, outside 6.36 (on-policy: below V* while
ε > 0).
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
    # Q(S,A) ← Q(S,A) + α [R + γ Q(S',A') − Q(S,A)], A' ε-greedy   (modules/tabular/td.py: sarsa)
    return td_control(cfg, "sarsa", lambda mdp, runs: td.sarsa(mdp, cfg.gamma, cfg.alpha, runs), "SARSA")


if __name__ == "__main__":
    main(Config, train, description=__doc__)
